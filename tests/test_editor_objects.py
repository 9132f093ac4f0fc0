"""The editor poses point clouds, tetrahedral meshes and flat shapes, and carries attached
objects along (model commands, no window)."""
import json

import meshio
import numpy as np
import pytest
from conftest import capsule, sampled_cloud, tet_box

from irbf_core import IRBFError, IRBFParams, save_mesh
from irbf_core.cloud_io import read_cloud
from irbf_core.volume_io import read_volume_mesh
from irbf_editor import EditorModel

PARAMS = IRBFParams(n_centers=40, grid_resolution=32)


def model():
    return EditorModel(params=PARAMS, cache=False, background=False)


def move(x=0.4):
    T = np.eye(4)
    T[:3, 3] = [x, 0.0, 0.0]
    return T


@pytest.fixture()
def cloud_file(tmp_path):
    V, F = capsule(count=(16, 16))
    P = sampled_cloud(V, F, 1500)
    np.savetxt(tmp_path / "scan.xyz", P)
    return tmp_path / "scan.xyz", P


def pose_top(m, P):
    """An anchor at the bottom, a handle at the top moved along x; settles the solve."""
    m.add_handle(P[np.argmin(P[:, 2])], 0.3, anchor=True)
    k = m.add_handle(P[np.argmax(P[:, 2])], 0.3)
    m.set_handle_transform(k, move())
    m.settle()
    return k


def test_a_cloud_opens_as_points_and_handles_pick_points(cloud_file):
    path, P = cloud_file
    m = model()
    m.open_mesh(path)
    assert m.is_cloud and m.deformer is not None and not m.error
    assert m.F.shape == (0, 3) and m.V.shape == P.shape
    k = pose_top(m, P)
    h = m.handles[k]
    assert np.all(np.linalg.norm(P[h.vertices] - P[np.argmax(P[:, 2])], axis=1) <= 0.3 + 1e-9)
    assert np.allclose(m.posed[h.vertices], P[h.vertices] + [0.4, 0, 0], atol=0.01)
    with pytest.raises(IRBFError, match="no surface to cut"):
        m.add_part_handle(P[0])
    m.set_display(show_distortion=True)
    assert m.distortion.shape == (P.shape[0],) and np.all(m.distortion >= 1.0)


def test_a_cloud_is_compared_under_another_distance(cloud_file):
    path, P = cloud_file
    m = model()
    m.open_mesh(path)
    pose_top(m, P)
    m.set_display(compare_method="fmm")
    m.wait()
    m.settle()
    assert not m.error and m.compare_posed is not None and m.compare_posed.shape == P.shape
    assert np.allclose(m.compare_posed[m.handles[1].vertices], m.posed[m.handles[1].vertices], atol=0.02)


def test_a_posed_cloud_is_saved_as_a_cloud_with_its_attached_objects(cloud_file, tmp_path):
    path, P = cloud_file
    V, F = capsule(count=(16, 16))
    save_mesh(tmp_path / "eyes.obj", V * 0.3 + [0, 0, 0.7], F)
    m = model()
    m.open_mesh(path)
    m.set_save_folder(tmp_path)
    pose_top(m, P)
    m.attach(tmp_path / "eyes.obj")
    m.settle()
    eyes = m.attached_posed[0]
    assert eyes.shape == V.shape and np.mean(eyes[:, 0] - (V * 0.3)[:, 0]) > 0.2
    assert m.save_posed() == "saved"
    cloud = read_cloud(tmp_path / "scan-posed.xyz")
    assert cloud.points.shape == P.shape
    assert np.allclose(np.linalg.norm(cloud.normals, axis=1), 1.0)
    assert np.allclose(cloud.points, m.deformer.vertices())
    from irbf_core import load_mesh

    U, F2 = load_mesh(tmp_path / "eyes-posed.obj")
    assert np.array_equal(F2, F) and np.allclose(U, eyes, atol=1e-4)


def test_sessions_remember_attached_objects(cloud_file, tmp_path):
    path, P = cloud_file
    V, F = capsule(count=(12, 12))
    save_mesh(tmp_path / "coat.obj", V * 1.05, F)
    m = model()
    m.open_mesh(path)
    m.set_save_folder(tmp_path)
    pose_top(m, P)
    m.attach(tmp_path / "coat.obj")
    with pytest.raises(IRBFError, match="attached already"):
        m.attach(tmp_path / "coat.obj")
    m.save_session(tmp_path / "s.json")
    assert json.loads((tmp_path / "s.json").read_text())["attachments"] == [str(tmp_path / "coat.obj")]
    other = model()
    other.load_session(tmp_path / "s.json")
    other.settle()
    assert other.is_cloud and len(other.attached) == 1
    assert np.allclose(other.attached_posed[0], m.attached_posed[0], atol=1e-5)
    other.detach(0)
    assert other.attached == [] and other.doc.attachments == []
    other.undo()
    assert [a.path for a in other.attached] == [str(tmp_path / "coat.obj")]


def test_a_session_whose_attached_object_is_gone_still_opens(cloud_file, tmp_path):
    path, P = cloud_file
    V, F = capsule(count=(8, 8))
    save_mesh(tmp_path / "hat.obj", V, F)
    m = model()
    m.open_mesh(path)
    m.attach(tmp_path / "hat.obj")
    m.save_session(tmp_path / "s.json")
    (tmp_path / "hat.obj").unlink()
    other = model()
    other.load_session(tmp_path / "s.json")
    assert other.deformer is not None and other.attached == []
    assert "hat.obj" in other.error


def test_tetrahedra_open_as_their_boundary_and_save_every_vertex(tmp_path):
    P, T = tet_box(3)
    meshio.write(str(tmp_path / "box.mesh"), meshio.Mesh(P, [("tetra", T)]))
    m = model()
    m.open_mesh(tmp_path / "box.mesh")
    m.set_save_folder(tmp_path)
    assert m.object.kind == "volume" and m.V.shape == P.shape and m.F.shape[1] == 3
    pose_top(m, P)
    assert m.save_posed() == "saved"
    out = read_volume_mesh(tmp_path / "box-posed.mesh")
    assert np.array_equal(out.tets, T)
    assert np.allclose(out.points, m.deformer.evaluate(P), atol=1e-9)


def test_the_camera_of_a_flat_shape_faces_its_plane():
    from irbf_editor.app import plane_view
    from test_flat import NORMAL, flat_bar

    V, F, *_ = flat_bar(cells=(20, 5))
    m = model()
    m._set_mesh(V, F, "strip.obj")
    look, up = plane_view(m)
    assert abs(abs(look @ NORMAL) - 1.0) < 1e-12 and abs(up @ NORMAL) < 1e-12
    V3, F3 = capsule(count=(8, 8))
    m._set_mesh(V3, F3, "capsule.obj")
    assert plane_view(m) is None
