"""The selected handle's transform fields: typed values and drags in world or local axes."""
import numpy as np
import pytest
from editor_helpers import fork_file

from irbf_core import IRBFError, IRBFParams
from irbf_editor import EditorModel


@pytest.fixture()
def model(tmp_path):
    m = EditorModel(params=IRBFParams(n_centers=60), cache=tmp_path / "cache", background=False)
    m.open_mesh(fork_file(tmp_path))
    V = m.V
    m.add_handle(V[np.argmin(V[:, 2])], 0.2, anchor=True)
    m.add_handle(V[np.argmax(V[:, 2] - 10 * V[:, 0])], 0.08)
    return m


def test_typed_values_move_the_handle_where_they_say(model):
    k = 1
    c = model.handles[k].center
    model.set_handle_fields(k, [0.0, 0.3, 0.0], [0.0, 0.0, 90.0], [1.0, 1.0, 1.0])
    t, r, s = model.handle_fields(k)
    assert np.allclose(t, [0, 0.3, 0]) and np.allclose(r, [0, 0, 90]) and np.allclose(s, 1)
    model.settle()
    h = model.handles[k]
    target = (model.V[h.vertices] - c) @ np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1.0]]).T + c + [0, 0.3, 0]
    assert np.abs(model.posed[h.vertices] - target).max() < 0.01
    model.undo()
    assert np.allclose(model.handles[k].transform, np.eye(4))
    with pytest.raises(IRBFError):
        model.set_handle_fields(k, [0, 0, 0], [0, 0, 0], [0, 1, 1])


def test_drags_in_world_and_local_axes(model):
    k = 1
    model.set_handle_fields(k, [0, 0, 0], [0, 0, 90], [1, 1, 1])
    model.begin_drag()  # one undo step for the whole drag
    for _ in range(10):
        model.nudge_handle(k, "translate", [0.01, 0, 0], space="local", record=False)
    t, _, _ = model.handle_fields(k)
    assert np.allclose(t, [0, 0.1, 0])  # local x is world y after the 90 degree turn
    model.set_display(gizmo_space="world")
    model.nudge_handle(k, "translate", [0.1, 0, 0])
    assert np.allclose(model.handle_fields(k)[0], [0.1, 0.1, 0])
    model.nudge_handle(k, "scale", [0.5, 0, 0])
    assert np.allclose(model.handle_fields(k)[2], [1.5, 1, 1])
    depth = len(model.undo_stack)
    model.undo()
    model.undo()
    model.undo()  # the drag of ten nudges is one step
    assert np.allclose(model.handle_fields(k)[0], [0, 0, 0]) and len(model.undo_stack) == depth - 3
