"""The stats panel's step times: the current one and the worst of the last second."""
from irbf_editor.frametimes import FrameTimes


def test_worst_of_the_last_second():
    now = [0.0]
    ft = FrameTimes(window=1.0, clock=lambda: now[0])
    assert ft.worst() == 0.0
    for t, ms in [(0.0, 5.0), (0.3, 40.0), (0.6, 7.0), (0.9, 6.0)]:
        now[0] = t
        ft.record(ms)
    assert ft.last == 6.0 and ft.worst() == 40.0
    now[0] = 1.35  # the 40 ms frame is now more than a second old
    assert ft.worst() == 7.0
    now[0] = 5.0
    assert ft.worst() == 0.0
