"""The editor's commands, without a window: what the mouse triggers, tested directly."""
import json

import numpy as np
import pytest

from irbf_core import IRBFError, load_mesh, save_mesh
from irbf_core.shapes import tuning_fork
from irbf_editor import EditorModel


@pytest.fixture(scope="module")
def fork_file(tmp_path_factory):
    V, F = tuning_fork(subdivisions=3)
    path = tmp_path_factory.mktemp("mesh") / "fork.obj"
    save_mesh(path, V, F)
    return path


@pytest.fixture()
def model(fork_file, tmp_path):
    m = EditorModel(cache=tmp_path / "cache", background=False)
    m.open_mesh(fork_file)
    return m


def tip_and_base(m):
    V = m.V
    return V[np.argmin(V[:, 2])], V[np.argmax(V[:, 2] - 10 * V[:, 0])]  # base, left tip


def pose(m, lift=0.3):
    base, tip = tip_and_base(m)
    m.add_handle(base, 0.2, anchor=True)
    k = m.add_handle(tip, 0.08)
    T = np.eye(4)
    T[1, 3] = lift
    m.begin_drag()
    m.set_handle_transform(k, T)
    m.settle()
    return k


def test_drag_moves_the_handle_and_keeps_the_anchor(model):
    k = pose(model)
    h, anchor = model.handles[k], model.handles[0]
    assert np.allclose(model.posed[h.vertices] - model.V[h.vertices], [0, 0.3, 0], atol=0.01)
    assert np.abs(model.posed[anchor.vertices] - model.V[anchor.vertices]).max() < 0.01
    model.update_stats()
    assert model.stats["constraint_error"] < 0.005 and model.stats["solve_ms"] > 0


def test_pinning_a_moved_handle_holds_it_where_it_is(model):
    # P on a dragged handle: its vertices stay where the drag put them, and the pose with
    # them; freeing it changes nothing either, and its gizmo drags it on from there.
    k = pose(model)
    moved = model.posed.copy()
    model.set_anchor(k, True)
    model.settle()
    assert model.handles[k].anchor
    assert np.abs(model.posed - moved).max() < 1e-4
    model.set_anchor(k, False)
    model.settle()
    assert np.abs(model.posed - moved).max() < 1e-4
    model.undo()
    model.undo()
    model.settle()
    assert np.abs(model.posed - moved).max() < 1e-4 and not model.handles[k].anchor


def test_a_new_mesh_starts_with_empty_stats(model, fork_file):
    # The Stats panel showed the last mesh's energy, constraint error and step times next to
    # the new mesh's vertex count.
    pose(model)
    model.update_stats()
    assert model.stats["energy"] > 0 and model.stats["step_ms"] > 0
    model.open_mesh(fork_file)
    assert model.stats["energy"] == 0 and model.stats["constraint_error"] == 0
    assert model.stats["step_ms"] == 0 and model.frame_times.worst() == 0
    model.update_stats()
    assert model.stats["energy"] == 0


def test_undo_redo_of_drag_add_delete_and_parameters(model):
    k = pose(model)
    moved = model.posed.copy()
    assert model.undo()  # the drag
    model.settle()
    assert np.abs(model.posed - model.V).max() < 1e-3
    assert model.redo()
    model.settle()
    assert np.abs(model.posed - moved).max() < 1e-3
    model.delete_handle(k)
    assert len(model.handles) == 1
    model.undo()
    assert len(model.handles) == 2
    model.set_param("lam", 1e-6)
    model.undo()
    assert model.params.lam == 1e-8 and model.deformer.params.lam == 1e-8
    assert not model.redo_stack == []


def test_switching_distance_keeps_handles_and_pose(model):
    k = pose(model)
    before = model.posed.copy()
    model.set_distance("fmm")
    model.settle()
    assert model.deformer.params.distance == "fmm"
    assert len(model.handles) == 2
    tip = model.handles[k].vertices
    assert np.allclose(model.posed[tip], before[tip], atol=0.01)  # the handle is still met


def test_sphere_scale_takes_effect(model):
    pose(model, lift=0.0)
    before = model.posed.copy()
    model.set_sphere_scale(0, 1.8)
    model.settle()
    assert np.abs(model.posed - before).max() > 1e-3
    with pytest.raises(IRBFError):
        model.set_sphere_scale(10 ** 6, 2.0)


def test_a_sphere_scale_slider_drag_is_one_undo_step(model):
    # What the panel does each frame of a drag of the uniform scale slider: the sphere follows
    # every change, the drag is one step, and undo says what it took back.
    from types import SimpleNamespace

    from irbf_editor.panels import sphere_scale_drag

    pose(model, lift=0.0)
    view = SimpleNamespace(model=model, _sphere_drag=False)
    depth = len(model.undo_stack)
    for u in (1.2, 1.4, 1.5, 1.6):
        sphere_scale_drag(view, True, False, 0, np.full(3, u))
        assert np.allclose(model.sphere_scales[0], u)
    sphere_scale_drag(view, False, True, 0, np.full(3, 1.6))
    assert len(model.undo_stack) == depth + 1 and not view._sphere_drag
    sphere_scale_drag(view, True, True, 0, np.full(3, 0.8))  # a click that sets a value: one more
    assert len(model.undo_stack) == depth + 2
    model.undo()
    assert np.allclose(model.sphere_scales[0], 1.6)
    model.undo()
    assert np.allclose(model.sphere_scales[0], 1.0) and model.status == "undone: sphere 0 scaled"


def test_new_spheres_say_that_the_sphere_scales_were_reset(model):
    model.set_sphere_scale(2, 1.5)
    model.set_param("sphere_coverage", 0.4)
    model.settle()
    assert np.all(model.sphere_scales == 1.0)
    assert "sphere scales were reset" in model.status
    model.undo()
    model.settle()
    assert np.allclose(model.sphere_scales[2], 1.5)


def test_save_posed_mesh_and_session_round_trip(model, fork_file, tmp_path):
    pose(model)
    model.set_sphere_scale(3, (1.2, 1.0, 0.8))
    model.settle()
    out = tmp_path / "posed.ply"
    model.save_posed(out)
    U, F = load_mesh(out)
    assert np.allclose(U, model.posed_vertices(), atol=1e-6) and np.array_equal(F, model.F)
    with pytest.raises(IRBFError, match="input mesh"):
        model.save_posed(fork_file)
    session = tmp_path / "s.json"
    model.save_session(session)
    doc = json.loads(session.read_text())
    assert doc["mesh_sha256"] and len(doc["handles"]) == 2 and doc["sphere_scales"]
    other = EditorModel(cache=tmp_path / "cache", background=False)
    other.load_session(session)
    other.settle()
    # Re-solved from the stored handles (cold start) rather than continued from the drag: the
    # same minimum up to the solver's convergence, well under what a user could see.
    diag = np.linalg.norm(np.ptp(model.V, axis=0))
    assert np.abs(other.posed - model.posed).max() < 1e-3 * diag
    assert np.allclose(other.sphere_scales, model.sphere_scales)


def test_bad_files_keep_the_scene(model, tmp_path):
    pose(model)
    before = model.posed.copy()
    bad = tmp_path / "bad.obj"
    bad.write_bytes(b"\x00\x01garbage")
    with pytest.raises(IRBFError, match="bad.obj"):
        model.open_mesh(bad)
    junk = tmp_path / "junk.json"
    junk.write_text("{")
    with pytest.raises(IRBFError, match="junk.json"):
        model.load_session(junk)
    assert len(model.handles) == 2 and np.array_equal(model.posed, before)


def test_changed_mesh_is_refused_by_the_session(model, fork_file, tmp_path):
    pose(model)
    session = tmp_path / "s.json"
    model.save_session(session)
    doc = json.loads(session.read_text())
    V, F = load_mesh(fork_file)
    changed = tmp_path / "changed.obj"
    save_mesh(changed, V * 1.01, F)
    doc["mesh"] = str(changed)
    session.write_text(json.dumps(doc))
    with pytest.raises(IRBFError, match="changed since"):
        EditorModel(background=False, cache=False).load_session(session)


def test_autosave_and_restore_offer(fork_file, tmp_path):
    m = EditorModel(cache=False, background=False)
    m.autosave_folder = tmp_path / "autosave"
    m.open_mesh(fork_file)
    assert m.restore_offer is None
    pose(m)
    assert m.autosave() is None  # the first change: too soon after opening
    path = m.autosave(force=True)
    assert path is not None and path.exists()
    assert m.autosave(force=True) is None  # nothing changed since
    # A later start on the same mesh offers the session and restores it.
    again = EditorModel(cache=False, background=False)
    again.autosave_folder = tmp_path / "autosave"
    again.open_mesh(fork_file)
    assert again.restore_offer == path
    again.restore_autosave()
    again.settle()
    assert len(again.handles) == 2
    assert np.allclose(again.handles[1].transform, m.handles[1].transform)
    third = EditorModel(cache=False, background=False)
    third.autosave_folder = tmp_path / "autosave"
    third.open_mesh(fork_file)
    third.discard_autosave()
    assert not path.exists()


def test_a_broken_frame_does_not_lose_the_session(fork_file, tmp_path, monkeypatch):
    m = EditorModel(cache=False, background=False)
    m.autosave_folder = tmp_path / "autosave"
    m.open_mesh(fork_file)
    pose(m)
    monkeypatch.setattr(m.deformer, "solve", lambda *a, **k: 1 / 0)
    m._changed()
    with pytest.raises(ZeroDivisionError):
        m.step()  # the view catches this; the document is intact and still saved
    assert m.autosave(force=True) is not None and len(m.handles) == 2


def test_rim_weight_is_a_solve_setting_with_undo(model):
    # The slider's parameter: no recomputation, the handles still met, undo restores it.
    k = pose(model)
    tip = model.handles[k].vertices
    target = model.posed[tip].copy()
    model.set_param("rim_weight", 1.0)
    model.settle()
    assert model.deformer.params.rim_weight == 1.0
    assert np.allclose(model.posed[tip], target, atol=0.01)
    model.undo()
    assert model.params.rim_weight == 0.25 and model.deformer.params.rim_weight == 0.25


def test_fine_width_rebuilds_the_basis_without_a_precomputation_and_undoes(model):
    # The fine width slider with fine gap 0: a second kernel block at every centre (twice the
    # coefficient columns), the pose's handles still met, and undo goes back to the one-width
    # basis.
    k = pose(model)
    tip = model.handles[k].vertices
    target = model.posed[tip].copy()
    pre, columns = model.deformer.pre, model.deformer.rbf_directions.shape[0]
    model.set_param("fine_gap", 0.0)
    model.set_param("fine_width", 0.5)
    model.settle()
    assert model.deformer.pre is pre
    assert model.deformer.rbf_directions.shape[0] == 2 * columns
    assert np.allclose(model.posed[tip], target, atol=0.01)
    model.undo()
    model.settle()
    assert model.params.fine_width == 0.0
    assert model.deformer.rbf_directions.shape[0] == columns


def test_status_line_follows_every_command(model):
    k = pose(model)
    # undo and redo say what they took back: the drag, then the handle added before it
    assert model.undo() and model.status == "undone: a drag"
    assert model.undo() and model.status.startswith("undone: ") and "added" in model.status
    assert model.redo() and model.status.startswith("redone: ") and "added" in model.status
    assert model.redo() and model.status == "redone: a drag"
    model.reset_pose()
    assert model.status == "pose reset"  # not "redone" any more
    model.select_handle(k)
    assert "selected" in model.status
    model.select_sphere(2)
    assert model.selected_sphere == 2 and model.status == "selected sphere 2"
    with pytest.raises(IRBFError):
        model.select_sphere(10 ** 6)


def test_distortion_is_per_vertex_stretch_and_follows_a_drag(model):
    from irbf_core import VertexStretch

    k = pose(model, lift=0.0)
    model.set_display(show_distortion=True)
    assert np.allclose(model.distortion, 1.0, atol=1e-3)  # at rest nothing is stretched
    T = np.eye(4)
    T[:3, :3] = [[1.6, 0, 0], [0, 1, 0], [0, 0, 1]]  # stretch the tip
    model.begin_drag()
    model.set_handle_transform(k, T)
    model.step()
    first = model.distortion.copy()
    # measured on the float32 rows, not on the drawn 16-bit positions (whose rounding, divided
    # by edge lengths, would speckle the colours)
    precise = model.deformer.display_vertices(precise=True)
    assert np.abs(precise - model.posed).max() < 1e-4 * model.diagonal()
    assert np.allclose(first, VertexStretch(model.V, model.F)(precise))
    model.settle()
    assert model.distortion.max() > 1.2 and not np.array_equal(model.distortion, first)


def test_stats_give_the_worst_step_of_the_last_second(model):
    pose(model)
    model.frame_times.record(123.0)
    model.set_handle_transform(1, np.eye(4))
    model.step()
    assert model.stats["worst_step_ms"] >= 123.0 and model.stats["step_ms"] < 123.0
