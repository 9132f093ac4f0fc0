"""Flat shapes (every vertex on one plane, any orientation) pose in their plane."""
import json

import numpy as np
import pytest

from irbf_core import Deformer, Handle, IRBFParams
from irbf_core.cli import main
from irbf_core.flat import flat_plane, planar_axes, plane_distance, shape_frame
from irbf_core.mesh_io import load_mesh, save_mesh
from irbf_core.volume import surface_area

NORMAL = np.array([1.0, 2.0, 2.0]) / 3.0


def flat_bar(normal=NORMAL, length=4.0, width=1.0, cells=(60, 15)):
    """A triangulated strip ``length`` x ``width`` in the plane through (0.3, -1, 2) with this
    normal: (V (n, 3), F, in-plane coordinates (n, 2), in-plane axes (2, 3))."""
    nx, ny = cells
    x, y = np.meshgrid(np.linspace(0, length, nx + 1), np.linspace(0, width, ny + 1), indexing="ij")
    uv = np.column_stack([x.ravel(), y.ravel()])
    idx = np.arange(uv.shape[0]).reshape(nx + 1, ny + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    F = np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    R = planar_axes(normal)
    V = uv @ R[:2] + np.array([0.3, -1.0, 2.0])
    return V, F, uv, R[:2]


def in_plane_bend(V, uv, axes, ids, degrees=60.0, length=3.6):
    """The transform that bends the strip's end ``ids`` into an arc of ``degrees`` keeping
    its length: rotated about the plane's normal, moved in the plane."""
    th = np.radians(degrees)
    normal = np.cross(axes[0], axes[1])
    K = np.array([[0, -normal[2], normal[1]], [normal[2], 0, -normal[0]], [-normal[1], normal[0], 0]])
    M = np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K
    radius = length / th
    shift = (radius * np.sin(th) - length) * axes[0] + radius * (1 - np.cos(th)) * axes[1]
    centre = V[ids].mean(axis=0)
    T = np.eye(4)
    T[:3, :3] = M
    T[:3, 3] = centre - M @ centre + shift
    return T


def test_flat_plane_and_frame():
    V, F, uv, axes = flat_bar()
    normal, point = flat_plane(V)
    assert abs(abs(normal @ NORMAL) - 1) < 1e-12
    frame = shape_frame(V)
    Vn = frame.to_unit(V)
    assert np.abs(Vn[:, 2]).max() < 1e-12
    assert np.allclose(frame.from_unit(Vn), V, atol=1e-12)
    assert flat_plane(V + np.random.default_rng(0).normal(scale=1e-3, size=V.shape)) is None
    lifted = V.copy()
    lifted[-1] += 0.01 * NORMAL  # one vertex off the plane: a solid's frame
    assert shape_frame(lifted).rotation is None


def test_a_coordinate_plane_keeps_its_axes():
    R = planar_axes([0.0, 0.0, 1.0])
    assert np.array_equal(R, np.eye(3))
    for normal in ([1.0, 0, 0], [0, -1.0, 0]):
        R = planar_axes(normal)
        assert np.isclose(np.linalg.det(R), 1.0) and np.array_equal(R[2], normal)


@pytest.mark.parametrize("distance", ["euclidean", "fmm"])
def test_a_flat_shape_bent_in_its_plane_stays_in_it(distance):
    V, F, uv, axes = flat_bar()
    d = Deformer(V, F, IRBFParams(distance=distance))
    assert d.pre.is_flat and d.grid.is_shell
    left, right = np.flatnonzero(uv[:, 0] < 0.4), np.flatnonzero(uv[:, 0] > 3.6)
    T = in_plane_bend(V, uv, axes, right)
    d.set_handles([Handle(left), Handle(right, T)])
    d.solve(50)
    U = d.vertices()
    diagonal = np.linalg.norm(np.ptp(V, axis=0))
    assert plane_distance(U, NORMAL, V[0]).max() <= 1e-6 * diagonal
    assert surface_area(U, F) == pytest.approx(surface_area(V, F), rel=0.03)
    target = V[right] @ T[:3, :3].T + T[:3, 3]
    assert np.linalg.norm(U[right] - target, axis=1).max() < 0.002 * diagonal
    # the spheres and centres lie on the plane in the unit frame
    assert np.all(d.spheres.centers[:, 2] == 0.0)
    assert np.abs(d.centers[:, 2]).max() < 1e-12


def test_the_report_of_a_flat_shape_gives_its_area_ratio(tmp_path):
    V, F, uv, axes = flat_bar(cells=(40, 10))
    mesh = tmp_path / "strip.obj"
    save_mesh(mesh, V, F)
    V, F = load_mesh(mesh)
    left, right = np.flatnonzero(uv[:, 0] < 0.4), np.flatnonzero(uv[:, 0] > 3.6)
    T = in_plane_bend(V, uv, axes, right)
    pose = tmp_path / "pose.json"
    pose.write_text(json.dumps({"handles": [{"vertices": left.tolist()},
                                            {"vertices": right.tolist(), "transform": T.tolist()}]}))
    report = tmp_path / "report.json"
    assert main(["pose", str(mesh), "--handles", str(pose), "--iterations", "30", "--no-cache",
                 "--quiet", "--report", str(report), "-o", str(tmp_path / "out.obj")]) == 0
    r = json.loads(report.read_text())
    assert r["flat"] and r["volume_ratio"] is None
    assert r["area_ratio"] == pytest.approx(1.0, abs=0.03)
    U, _ = load_mesh(tmp_path / "out.obj")
    assert plane_distance(U, NORMAL, V[0]).max() <= 1e-6 * np.linalg.norm(np.ptp(V, axis=0))
