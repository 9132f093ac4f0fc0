"""End to end in a real window: Xvfb, the editor process, xdotool's mouse. Skips unless the
Debian packages xvfb, xdotool and imagemagick are installed (.ci/run installs them)."""
import os
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import ROOT

TOOLS = ("Xvfb", "xdotool", "import")
pytestmark = pytest.mark.skipif(any(shutil.which(t) is None for t in TOOLS),
                                reason="needs Xvfb, xdotool and imagemagick")


def grab(display, path):
    subprocess.run(["import", "-display", display, "-window", "root", str(path)], check=True,
                   timeout=30)
    from PIL import Image

    return np.asarray(Image.open(path).convert("RGB"), dtype=np.int16)


def xdo(display, *args):
    subprocess.run(["xdotool", *map(str, args)], check=True, timeout=30,
                   env={**os.environ, "DISPLAY": display})


def start_xvfb(log_path):
    """Xvfb on a free display number; returns (display, process) once the server accepts clients.

    ``-displayfd`` makes the server choose a free number and write it once it is ready, so a
    loaded machine or a display left over by another run cannot make the editor start too early.
    ``-noreset``: without it the server regenerates when its last client leaves, which here is
    the readiness probe, just as the editor connects. The server's own log goes to ``log_path``.
    """
    read_fd, write_fd = os.pipe()
    with open(log_path, "w") as log:
        xvfb = subprocess.Popen(["Xvfb", "-displayfd", str(write_fd), "-noreset", "-nolisten",
                                 "tcp", "-screen", "0", "1280x800x24"],
                                stdout=log, stderr=subprocess.STDOUT, pass_fds=(write_fd,))
    os.close(write_fd)
    with os.fdopen(read_fd) as pipe:
        number = pipe.readline().strip()  # blocks until the server is up (or has exited)
    if not number:
        xvfb.kill()
        pytest.fail("Xvfb did not start:\n" + open(log_path).read()[-2000:])
    display = f":{number}"
    # The editor starts only once the server answers a client.
    deadline = time.time() + 30
    while subprocess.run(["xdotool", "getdisplaygeometry"], env={**os.environ, "DISPLAY": display},
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode != 0:
        if time.time() > deadline or xvfb.poll() is not None:
            stop(xvfb)
            pytest.fail(f"Xvfb on {display} accepts no clients:\n" + open(log_path).read()[-2000:])
        time.sleep(0.2)
    return display, xvfb


def stop(xvfb):
    """Terminate Xvfb and wait: a server still shutting down removes its socket, which the
    next test's server, given the same free number, may already have made."""
    xvfb.terminate()
    try:
        xvfb.wait(timeout=20)
    except subprocess.TimeoutExpired:
        xvfb.kill()
        xvfb.wait()


def server_state(display, xvfb, log_path):
    """What the X server was doing, for a failure message."""
    number = display.lstrip(":")
    alive = "running" if xvfb.poll() is None else f"exited ({xvfb.returncode})"
    socket = os.path.exists(f"/tmp/.X11-unix/X{number}")
    return (f"Xvfb {display}: {alive}; socket file {'present' if socket else 'missing'}; log:\n"
            + open(log_path).read()[-2000:])


def start_editor(tmp_path, *args):
    """Xvfb and the editor on the fork demo; yields (display, app, tmp) once it is ready."""
    xvfb_log = tmp_path / "xvfb.log"
    display, xvfb = start_xvfb(xvfb_log)
    log = open(tmp_path / "editor.log", "w")
    env = {**os.environ, "DISPLAY": display, "IRBF_CACHE_DIR": str(tmp_path / "cache"),
           "IRBF_CONFIG_DIR": str(tmp_path / "config")}
    app = subprocess.Popen([sys.executable, "-m", "irbf_editor", "--demo", "fork", *args],
                           cwd=tmp_path, env={**env, "PYTHONPATH": str(ROOT)}, stdout=log,
                           stderr=subprocess.STDOUT)
    deadline = time.time() + 60
    while time.time() < deadline and "ready:" not in (tmp_path / "editor.log").read_text():
        if app.poll() is not None:
            break
        time.sleep(0.5)
    time.sleep(2.0)
    if app.poll() is not None:
        state = server_state(display, xvfb, xvfb_log)
        stop(xvfb)
        log.close()
        pytest.fail(f"the editor exited ({app.returncode}):\n"
                    + (tmp_path / "editor.log").read_text()[-3000:] + "\n" + state)
    try:
        yield display, app, tmp_path
    finally:
        app.terminate()
        app.wait(timeout=20)
        stop(xvfb)
        log.close()


@pytest.fixture()
def editor(tmp_path):
    yield from start_editor(tmp_path)


def shape_point(display, tmp, name="0.png"):
    """A point on the fork's upper part, in the space the panel leaves."""
    from irbf_editor.window import initial_window_size, layout

    W, H = initial_window_size((1280, 800))
    lay = layout(W, H)
    deadline = time.time() + 30  # a slow (or loaded) machine may not have drawn it yet
    while True:
        before = grab(display, tmp / name)
        x_lo = lay.viewport[0] + 5
        ys, xs = np.nonzero(np.abs(before - before[5, W - 5]).sum(axis=2) > 60)
        middle = (xs > x_lo) & (xs < W - 5) & (ys < lay.viewport[3])
        if middle.sum() > 500 or time.time() > deadline:
            break
        time.sleep(1.0)
    assert middle.sum() > 500, "the shape is not in the free part of the window"
    return before, int(np.median(xs[middle])), int(np.percentile(ys[middle], 20))


def test_click_adds_a_handle_and_the_gizmo_drags_the_mesh(editor):
    display, app, tmp = editor
    text = (tmp / "editor.log").read_text()
    assert app.poll() is None and "ready:" in text, text
    # The window follows the screen (1280x800) and the fork stands upright in the space the
    # panel leaves: shift+click on a prong's upper part.
    before, x0, y0 = shape_point(display, tmp)
    xdo(display, "mousemove", x0, y0)
    xdo(display, "keydown", "shift", "click", 1, "keyup", "shift")
    time.sleep(1.5)
    clicked = grab(display, tmp / "1.png")
    assert "added handle 1" in (tmp / "editor.log").read_text()
    # Drag the gizmo's red (x) arrow to the right.
    xdo(display, "mousemove", x0 + 45, y0, "mousedown", 1)
    for dx in range(50, 200, 10):
        xdo(display, "mousemove", x0 + dx, y0)
        time.sleep(0.05)
    xdo(display, "mouseup", 1)
    time.sleep(2.0)
    dragged = grab(display, tmp / "2.png")
    text = (tmp / "editor.log").read_text()
    assert "drag started" in text and "drag ended" in text, text
    assert np.mean(np.abs(dragged - clicked).sum(axis=2) > 60) > 0.002
    assert app.poll() is None  # still running
    # Killed as a logout or a closed terminal kills it: it closes as its window's close
    # button does, the drag autosaved and the background processes stopped.
    app.terminate()
    assert app.wait(timeout=60) == 0
    text = (tmp / "editor.log").read_text()
    saved = list((tmp / "cache" / "autosave").glob("*.json"))
    assert "closing: SIGTERM" in text and len(saved) == 1, text[-3000:]
    import json

    assert len(json.loads(saved[0].read_text())["handles"]) == 1
    assert "leaked semaphore" not in text and "Traceback" not in text


@pytest.fixture()
def slow_editor(tmp_path):
    yield from start_editor(tmp_path, "--max-fps", "1", "--no-warm")


def test_quick_taps_at_one_frame_per_second_are_not_lost(slow_editor):
    display, app, tmp = slow_editor
    _, x0, y0 = shape_point(display, tmp)
    # Three shift+clicks and three Ctrl+Z taps, each far shorter than a frame.
    for dx, dy in ((0, 0), (-30, 280), (30, 280)):
        xdo(display, "mousemove", x0 + dx, y0 + dy)
        xdo(display, "keydown", "shift", "click", 1, "keyup", "shift")
        time.sleep(0.3)
    for _ in range(3):
        xdo(display, "key", "--delay", "1", "ctrl+z")
    deadline = time.time() + 40
    while time.time() < deadline and (tmp / "editor.log").read_text().count("undone") < 3:
        time.sleep(0.5)
    text = (tmp / "editor.log").read_text()
    # three handles added, and each undo says which one it took back
    assert text.count("INFO added handle") == 3 and text.count("undone: added handle") == 3, text[-3000:]
    assert "nothing to undo" not in text
    # no .polyscope.ini or imgui.ini left in the working folder
    assert not (tmp / ".polyscope.ini").exists() and not (tmp / "imgui.ini").exists()


def open_field_point(display, tmp):
    """The middle of the File panel's path field (the panel's first text field, below the
    File header): the band of the field's background colour."""
    from irbf_editor.window import initial_window_size, layout

    W, H = initial_window_size((1280, 800))
    lay = layout(W, H)
    image = grab(display, tmp / "field.png")
    x = max(lay.viewport[0] // 3, 20)  # inside the panel, left of the viewport
    column = image[:, x]
    field = np.all(np.abs(column - np.array([81, 81, 84])) <= 6, axis=1)
    header = np.all(np.abs(column - np.array([62, 120, 96])) <= 8, axis=1)
    first_header = int(np.argmax(header))
    rows = np.flatnonzero(field & (np.arange(column.shape[0]) > first_header))
    assert header.any() and rows.size >= 10, "no path field below the File header"
    band = rows[: np.argmax(np.diff(np.r_[rows, rows[-1] + 10]) > 1) + 1]
    return x + 60, int(band.mean())


def test_a_path_typed_into_the_open_field_opens_on_enter(editor):
    # The field holds the open mesh's path: a click selects it all, so typing replaces it,
    # and Enter opens what was typed, as the Open button does.
    import trimesh

    display, app, tmp = editor
    trimesh.creation.capsule(height=1.0, radius=0.3, count=(12, 12)).export(tmp / "capsule.obj")
    x, y = open_field_point(display, tmp)
    # ImGui sees the hover a frame after the pointer moves, and the press a frame later.
    xdo(display, "mousemove", x, y)
    time.sleep(0.5)
    xdo(display, "mousemove", x + 1, y)
    time.sleep(0.5)
    xdo(display, "mousedown", 1)
    time.sleep(0.3)
    xdo(display, "mouseup", 1)
    time.sleep(1.0)
    xdo(display, "type", "--delay", "60", "capsule.obj")
    xdo(display, "key", "Return")
    deadline = time.time() + 60
    while time.time() < deadline and "opened capsule.obj" not in (tmp / "editor.log").read_text():
        time.sleep(0.5)
    text = (tmp / "editor.log").read_text()
    assert "opened capsule.obj" in text, text[-3000:]
    assert "no such file" not in text and app.poll() is None
