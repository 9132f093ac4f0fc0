"""The pose library: store a pose, apply it later (also after a session round trip)."""
import numpy as np
import pytest
from editor_helpers import fork_file

from irbf_core import IRBFError, IRBFParams, load_pose_json
from irbf_core.transforms import transform_from_fields
from irbf_editor import EditorModel


def test_store_apply_and_keep_poses_in_the_session(tmp_path):
    m = EditorModel(params=IRBFParams(n_centers=60), cache=tmp_path / "cache", background=False)
    m.open_mesh(fork_file(tmp_path, subdivisions=2))
    m.set_save_folder(tmp_path)
    V = m.V
    m.add_handle(V[np.argmin(V[:, 2])], 0.2, anchor=True)
    k = m.add_handle(V[np.argmax(V[:, 2] - 10 * V[:, 0])], 0.15)
    T = transform_from_fields([0.1, 0.3, 0.0], [20, 0, 10], [1, 1, 1], m.handles[k].center)
    m.set_handle_transform(k, T, record=True)
    m.settle()
    posed = m.posed.copy()
    m.store_pose("reach")
    m.reset_pose()
    m.settle()
    assert np.abs(m.posed - V).max() < 1e-3
    m.apply_pose("reach")
    m.settle()
    assert np.allclose(m.handles[k].transform, T) and np.abs(m.posed - posed).max() < 1e-3
    # later: the session keeps the library; applying re-creates a deleted handle
    m.save_session("s.json")
    other = EditorModel(params=IRBFParams(n_centers=60), cache=tmp_path / "cache", background=False)
    other.load_session(tmp_path / "s.json")
    other.delete_handle(1)
    other.apply_pose("reach")
    other.settle()
    assert len(other.handles) == 2 and np.abs(other.posed - posed).max() < 1e-3
    # the pose as a POSE.json for irbf pose
    assert m.export_pose("reach.json") == "saved"
    handles = load_pose_json(tmp_path / "reach.json")
    assert np.allclose(handles[1].transform, T) and np.allclose(handles[0].transform, np.eye(4))
    with pytest.raises(IRBFError):
        m.apply_pose("nope")
    with pytest.raises(IRBFError):
        m.store_pose("  ")
    m.delete_pose("reach")
    assert m.doc.poses == {}


def test_an_exported_pose_gives_the_editors_pose_through_irbf_pose(tmp_path, monkeypatch):
    # Export POSE.json held the handles only: a pose made with another h and a scaled sphere
    # came out of irbf pose up to 19% of the diagonal away from the editor's (the elephant).
    from irbf_core import load_mesh
    from irbf_core.cli import main

    monkeypatch.chdir(tmp_path)
    m = EditorModel(params=IRBFParams(n_centers=60), cache=tmp_path / "cache", background=False)
    mesh = fork_file(tmp_path)
    m.open_mesh(mesh)
    V = m.V
    m.add_handle(V[np.argmin(V[:, 2])], 0.2, anchor=True)
    k = m.add_handle(V[np.argmax(V[:, 2] - 10 * V[:, 0])], 0.08)
    T = np.eye(4)
    T[1, 3] = 0.25
    m.set_handle_transform(k, T, record=True)
    m.set_param("h", 0.25)
    m.set_sphere_scale(int(np.argmax(m.deformer.spheres.radii)), 1.6)
    m.settle()
    for _ in range(30):  # the editor's pose, converged
        m.step()
    assert m.export_pose("p.json") == "saved"
    assert main(["pose", str(mesh), "--handles", "p.json", "--iterations", "300", "--quiet",
                 "-o", "cli.ply"]) == 0
    U, _ = load_mesh(tmp_path / "cli.ply")
    diag = float(np.linalg.norm(np.ptp(V, axis=0)))
    assert np.abs(U - m.posed_vertices()).max() < 1e-4 * diag  # 7e-3 with the handles alone
    # an option given on the command line still wins over the file's
    assert main(["pose", str(mesh), "--handles", "p.json", "--distance", "fmm", "--quiet",
                 "--report", "r.json", "-o", "fmm.ply"]) == 0
    import json

    assert json.loads((tmp_path / "r.json").read_text())["distance"] == "fmm"

