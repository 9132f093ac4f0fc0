"""Meshes, point clouds and tetrahedral meshes posed by the same pipeline."""
import json

import meshio
import numpy as np
import pytest
from conftest import capsule, end_handles, sampled_cloud, tet_box
from scipy.spatial import cKDTree

from irbf_core import Deformer, Handle, IRBFError, IRBFParams
from irbf_core.cli import main
from irbf_core.cloud_io import read_cloud
from irbf_core.mesh_io import save_mesh
from irbf_core.objects import (deformer_for, load_object, object_kind, points_object,
                               posed_normals, shape_ratios)
from irbf_core.volume_io import read_volume_mesh, tet_volumes

PARAMS = IRBFParams(n_centers=60, grid_resolution=40)


def bend():
    T = np.eye(4)
    c, s = np.cos(0.6), np.sin(0.6)
    T[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    T[:3, 3] = [0.4, 0.0, 0.0]
    return T


@pytest.fixture(scope="module")
def mesh_pose():
    V, F = capsule()
    d = Deformer(V, F, PARAMS)
    bottom, top = end_handles(V)
    d.set_handles([Handle(bottom), Handle(top, bend())])
    d.solve(100)
    return V, F, d, bottom, top


def same_handles(V, handles, P):
    """The handles of mesh vertices ``handles`` for the points ``P``: a point belongs to the
    handle of its nearest vertex."""
    near = cKDTree(V).query(P)[1]
    return [np.flatnonzero(np.isin(near, h)) for h in handles]


@pytest.fixture(scope="module")
def cloud_pose(mesh_pose):
    V, F, _, bottom, top = mesh_pose
    P = sampled_cloud(V, F, 3000)
    obj = points_object(P)
    d = deformer_for(obj, PARAMS)
    low, high = same_handles(V, (bottom, top), P)
    d.set_handles([Handle(low), Handle(high, bend())])
    d.solve(100)
    return P, obj, d


def test_a_cloud_poses_like_its_mesh(mesh_pose, cloud_pose):
    V, F, dm, *_ = mesh_pose
    P, obj, dc = cloud_pose
    assert obj.kind == "cloud" and obj.normals_estimated and obj.faces.shape == (0, 3)
    error = np.linalg.norm(dc.vertices() - dm.evaluate(P), axis=1).max()
    assert error <= 0.015 * np.linalg.norm(np.ptp(V, axis=0))


def test_posed_normals_are_unit_and_turn_with_a_rigid_motion(cloud_pose):
    P, obj, d = cloud_pose
    N = posed_normals(d, P, obj.normals)
    assert np.allclose(np.linalg.norm(N, axis=1), 1.0, atol=1e-12)
    rigid = deformer_for(obj, PARAMS)
    T = bend()
    rigid.set_handles([Handle(np.arange(P.shape[0]), T)])
    rigid.solve(5)
    assert np.abs(posed_normals(rigid, P, obj.normals) - obj.normals @ T[:3, :3].T).max() < 1e-6


def test_posed_normals_stay_perpendicular_to_the_posed_surface(cloud_pose):
    P, obj, d = cloud_pose
    N = posed_normals(d, P, obj.normals)
    J = d.jacobians(P)
    tangent = np.cross(obj.normals, np.random.default_rng(5).normal(size=P.shape))
    moved = np.einsum("kij,kj->ki", J, tangent)
    cosine = np.einsum("ij,ij->i", N, moved) / np.linalg.norm(moved, axis=1)
    assert np.abs(cosine).max() < 1e-9
    # and they still point out: the bend turns them by less than a right angle
    assert np.all(np.einsum("ij,ij->i", N, obj.normals) > -0.5)


def test_object_kinds_by_content(tmp_path):
    V, F = capsule(count=(8, 8))
    save_mesh(tmp_path / "m.obj", V, F)
    (tmp_path / "c.obj").write_text("".join(f"v {x} {y} {z}\n" for x, y, z in V))
    P, T = tet_box(2)
    meshio.write(str(tmp_path / "t.vtk"), meshio.Mesh(P, [("tetra", T)]))
    assert [object_kind(tmp_path / n) for n in ("m.obj", "c.obj", "t.vtk", "x.xyz")] == \
        ["mesh", "cloud", "volume", "cloud"]
    assert load_object(tmp_path / "c.obj").points.shape == V.shape
    with pytest.raises(IRBFError, match="unsupported extension"):
        load_object(tmp_path / "m.3ds") if (tmp_path / "m.3ds").write_text("x") else None


def write_cloud_ply(path, P):
    from irbf_core.cloud_io import CloudFile, write_cloud

    data = np.zeros(len(P), dtype=[("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"),
                                   ("green", "u1"), ("blue", "u1")])
    for j, c in enumerate("xyz"):
        data[c] = P[:, j]
    data["green"] = np.arange(len(P)) % 251
    write_cloud(path, P, None, CloudFile(P, None, "ply", {"ply": data}))
    return data


def pose_file(path, handles, transforms):
    path.write_text(json.dumps({"handles": [{"vertices": h.tolist(), "transform": T.tolist()}
                                            for h, T in zip(handles, transforms)]}))
    return path


def test_irbf_pose_writes_a_cloud_back_as_a_cloud(tmp_path):
    V, F = capsule(count=(16, 16))
    P = sampled_cloud(V, F, 1500).astype(np.float32).astype(np.float64)
    colours = write_cloud_ply(tmp_path / "scan.ply", P)
    bottom, top = end_handles(P)
    pose = pose_file(tmp_path / "pose.json", (bottom, top), (np.eye(4), bend()))
    report = tmp_path / "report.json"
    assert main(["pose", str(tmp_path / "scan.ply"), "--handles", str(pose), "--centers", "40",
                 "--iterations", "30", "--no-cache", "--quiet", "--report", str(report),
                 "-o", str(tmp_path / "posed.ply")]) == 0
    out = read_cloud(tmp_path / "posed.ply")
    assert out.points.shape == P.shape
    assert np.array_equal(out.extra["ply"]["green"], colours["green"])
    assert np.allclose(np.linalg.norm(out.normals, axis=1), 1.0, atol=1e-6)
    T = bend()
    assert np.allclose(out.points[top], P[top] @ T[:3, :3].T + T[:3, 3], atol=0.01)
    assert np.allclose(out.points[bottom], P[bottom], atol=0.01)
    r = json.loads(report.read_text())
    assert r["kind"] == "cloud" and r["vertices"] == 1500 and r["normals_estimated"]
    assert 0.9 < r["volume_ratio"] < 1.1


@pytest.mark.parametrize("ext", ["mesh", "msh", "vtk"])
def test_a_tetrahedral_mesh_is_posed_by_the_map_of_its_boundary(tmp_path, ext):
    P, T = tet_box(3)
    path = tmp_path / f"box.{ext}"
    meshio.write(str(path), meshio.Mesh(P, [("tetra", T)]),
                 **({"file_format": "gmsh22", "binary": False} if ext == "msh" else {}))
    z = P[:, 2]
    move = np.eye(4)
    move[:3, 3] = [0.3, 0.0, 0.0]
    pose = pose_file(tmp_path / "pose.json", (np.flatnonzero(z < -0.8), np.flatnonzero(z > 0.8)),
                     (np.eye(4), move))
    out = tmp_path / f"posed.{ext}"
    assert main(["pose", str(path), "--handles", str(pose), "--centers", "40", "--iterations",
                 "30", "--no-cache", "--quiet", "-o", str(out)]) == 0
    posed = read_volume_mesh(out)
    assert posed.format == read_volume_mesh(path).format
    assert np.array_equal(posed.tets, T) and posed.points.shape == P.shape
    # every vertex, inside too, is where the map of the boundary puts it
    obj = load_object(path)
    d = deformer_for(obj, IRBFParams(n_centers=40))
    d.set_handles(json_handles(pose))
    d.solve(30)
    interior = np.flatnonzero(~np.isin(np.arange(P.shape[0]), obj.faces))
    assert interior.size > 0
    assert np.allclose(posed.points[interior], d.evaluate(P[interior]), atol=1e-9)
    assert np.abs(posed.points[interior] - P[interior]).max() > 0.01  # they did move
    assert tet_volumes(posed.points, T).min() > 0  # and no tetrahedron turned inside out


def json_handles(path):
    from irbf_core import load_pose_json

    return load_pose_json(path)


def test_shape_ratios_never_divide_by_zero():
    V, F = capsule(count=(8, 8))
    mesh = load_object_like("mesh", V, F)
    assert shape_ratios(mesh, V, V * 1.1)["volume_ratio"] == pytest.approx(1.331)
    flat = V.copy()
    flat[:, 2] = 0.0
    r = shape_ratios(load_object_like("mesh", flat, F), flat, flat)
    assert r["volume_ratio"] is None and r["area_ratio"] == pytest.approx(1.0)
    zero = np.zeros_like(V)
    r = shape_ratios(load_object_like("mesh", zero, F), zero, zero)
    assert r == {"volume_ratio": None, "area_ratio": None}
    cloud = load_object_like("cloud", V, np.zeros((0, 3), dtype=np.int64))
    assert shape_ratios(cloud, V, V) == {"volume_ratio": None, "area_ratio": None}


def load_object_like(kind, V, F):
    from irbf_core.objects import PoseObject

    return PoseObject(kind, V, F)


@pytest.mark.parametrize("case, expected", [
    ("plane", "one plane"), ("three", "3 distinct points"), ("nan", "NaN"), ("duplicates", "ok"),
])
def test_bad_clouds_give_one_line_errors_or_valid_poses(tmp_path, case, expected):
    V, F = capsule(count=(16, 16))
    P = sampled_cloud(V, F, 800)
    if case == "plane":
        P[:, 2] = 0.0
    elif case == "three":
        P = P[:3]
    elif case == "nan":
        P[7, 1] = np.nan
    elif case == "duplicates":
        P = np.vstack([P, P[:400], P[:10]])
    path = tmp_path / f"{case}.xyz"
    np.savetxt(path, P)
    bottom, top = end_handles(np.nan_to_num(P))
    pose = pose_file(tmp_path / "pose.json", (bottom, top), (np.eye(4), bend()))
    out = tmp_path / "out.xyz"
    code = main(["pose", str(path), "--handles", str(pose), "--centers", "40", "--iterations", "20",
                 "--no-cache", "--quiet", "-o", str(out)])
    if expected == "ok":
        assert code == 0
        U = np.loadtxt(out)[:, :3]
        assert U.shape == P.shape and np.all(np.isfinite(U))
        same = np.flatnonzero(np.all(P[:, None] == P[None, :400], axis=2).any(axis=1))
        assert np.array_equal(U[800:1200], U[:400]) and same.size >= 400
    else:
        assert code == 2 and not out.exists()
        with pytest.raises(IRBFError, match=expected) as info:
            load_object(path)
        assert str(info.value).startswith(str(path)) and "\n" not in str(info.value)
