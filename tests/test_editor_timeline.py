"""Keys, scrubbing, playback and export of the editor's animation."""
import numpy as np
import pytest
from editor_helpers import fork_file

from irbf_core import IRBFError, IRBFParams, load_mesh, read_glb_animation
from irbf_core.transforms import transform_from_fields
from irbf_editor import EditorModel, timeline
from irbf_editor.document import documents_equal


@pytest.fixture()
def model(tmp_path):
    m = EditorModel(params=IRBFParams(n_centers=60), cache=tmp_path / "cache", background=False)
    m.open_mesh(fork_file(tmp_path, subdivisions=2))
    m.set_save_folder(tmp_path)
    V = m.V
    m.add_handle(V[np.argmin(V[:, 2])], 0.2, anchor=True)
    m.add_handle(V[np.argmax(V[:, 2] - 10 * V[:, 0])], 0.15)
    return m


def key_two_poses(m):
    c = m.handles[1].center
    m.add_key(0.0)
    T = transform_from_fields([0.0, 0.4, 0.0], [60, 0, 0], [1, 1, 1], c)
    m.set_time(1.0)
    m.set_handle_transform(1, T, record=True)
    m.add_key()
    return T


def test_keys_interpolate_with_slerp_about_the_pivot(model):
    T = key_two_poses(model)
    assert [k.time for k in model.doc.keys] == [0.0, 1.0]
    model.set_time(0.5)
    t, r, s = model.handle_fields(1)
    assert np.allclose(t, [0, 0.2, 0]) and np.allclose(r, [30, 0, 0]) and np.allclose(s, 1)
    model.set_time(3.0)
    assert np.allclose(model.handles[1].transform, T)  # held after the last key
    model.jump_key(-1)
    assert model.doc.time == 1.0
    model.jump_key(-1)
    assert model.doc.time == 0.0 and np.allclose(model.handles[1].transform, np.eye(4))
    model.step_frame(+1)
    assert np.isclose(model.doc.time, 1 / 30)


def test_scrub_is_one_undo_step_and_keys_are_undone(model):
    key_two_poses(model)
    before = model.doc.copy()
    model.begin_drag()
    for t in np.linspace(0.0, 1.0, 12):
        model.set_time(t, record=False)
    model.undo()
    assert documents_equal(model.doc, before)
    model.delete_key()  # the key at the current time (1.0)
    assert len(model.doc.keys) == 1
    model.undo()
    assert len(model.doc.keys) == 2
    with pytest.raises(IRBFError):
        model.delete_key(7)


def test_playback_loops_and_solves_every_frame(model):
    key_two_poses(model)
    model.set_time(0.0)
    now = [100.0]
    model.clock = lambda: now[0]
    model.play()
    seen = []
    for _ in range(5):
        now[0] += 0.125  # a frame 1/8 s later (exact in binary)
        model.step()
        seen.append(model.doc.time)
    assert seen == [0.125, 0.25, 0.375, 0.5, 0.625]
    for _ in range(4):
        now[0] += 0.125
        model.step()
    assert model.doc.time == 0.125  # looped after 1.0
    now[0] += 5.0  # a stalled frame moves on by at most a quarter second
    model.step()
    assert model.doc.time == 0.375
    tip = model.handles[1]
    target = model.V[tip.vertices] @ tip.transform[:3, :3].T + tip.transform[:3, 3]
    model.stop()
    model.settle()
    assert np.abs(model.posed[tip.vertices] - target).max() < 0.02
    with pytest.raises(IRBFError, match="two"):
        model.doc.keys.pop()
        model.play()


def test_exported_glb_frames_match_the_pose_at_the_keys(model, tmp_path):
    T = key_two_poses(model)
    model.set_fps(10)
    assert model.export_animation("walk.glb") == "saved"
    F, rest, frames, times, _ = read_glb_animation(tmp_path / "walk.glb")
    assert frames.shape[0] == 11 and np.allclose(times, np.arange(11) / 10)
    model.set_time(1.0)
    model.settle(300)
    diag = np.linalg.norm(np.ptp(model.V, axis=0))
    assert np.abs(frames[10] - model.posed_vertices()).max() < 1e-3 * diag
    # an existing file is not overwritten without confirmation
    assert model.export_animation("walk.glb") == "needs confirmation"
    model.cancel_save()
    assert model.export_animation("seq_%03d.obj") == "saved"
    U, _ = load_mesh(tmp_path / "seq_010.obj")
    assert np.abs(U - frames[10]).max() < 1e-5
    assert [r.kind for r in model.save_log] == ["animation", "animation"]
    assert timeline.animation(model.doc).transforms.shape == (2, 2, 4, 4)
    del T
