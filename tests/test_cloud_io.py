"""Point cloud files: read and written back point for point, attributes kept."""
import numpy as np
import pytest

from irbf_core import IRBFError
from irbf_core.cloud_io import CloudFile, has_faces, read_cloud, write_cloud


@pytest.fixture()
def points():
    rng = np.random.default_rng(0)
    P = rng.normal(size=(50, 3))
    N = P / np.linalg.norm(P, axis=1, keepdims=True)
    return P, N


def colored_ply(path, P, N=None):
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("red", "u1"), ("green", "u1"),
              ("blue", "u1"), ("quality", "<f8")]
    data = np.zeros(len(P), dtype=fields)
    for j, c in enumerate("xyz"):
        data[c] = P[:, j]
    data["red"] = np.arange(len(P)) % 256
    data["blue"] = 7
    data["quality"] = np.linspace(0, 1, len(P))
    write_cloud(path, P, N, CloudFile(P, None, "ply", {"ply": data}))
    return data


def test_ply_keeps_every_vertex_property(tmp_path, points):
    P, N = points
    data = colored_ply(tmp_path / "a.ply", P)
    cloud = read_cloud(tmp_path / "a.ply")
    assert cloud.normals is None and np.allclose(cloud.points, P, atol=1e-6)
    Q = P * 2.0
    write_cloud(tmp_path / "b.ply", Q, N, cloud)
    again = read_cloud(tmp_path / "b.ply")
    out = again.extra["ply"]
    assert np.allclose(again.points, Q, atol=1e-5) and np.allclose(again.normals, N, atol=1e-6)
    for name in ("red", "green", "blue", "quality"):
        assert np.array_equal(out[name], data[name])
    assert out.dtype["x"] == np.dtype("<f4")  # the file's own precision


@pytest.mark.parametrize("ext", ["xyz", "obj", "off"])
def test_text_formats_round_trip(tmp_path, points, ext):
    P, N = points
    first = tmp_path / f"a.{ext}"
    write_cloud(first, P, N, CloudFile(P, N, "xyz", {}))
    cloud = read_cloud(first)
    assert cloud.format == ext and np.array_equal(cloud.points, P) and np.array_equal(cloud.normals, N)
    write_cloud(tmp_path / f"b.{ext}", P + 1.0, -N, cloud)
    again = read_cloud(tmp_path / f"b.{ext}")
    assert np.array_equal(again.points, P + 1.0) and np.array_equal(again.normals, -N)
    assert not has_faces(first)


def test_xyz_extra_columns_and_obj_colours_are_kept(tmp_path, points):
    P, N = points
    table = np.hstack([P, N, np.arange(50)[:, None]])
    np.savetxt(tmp_path / "a.xyz", table)
    cloud = read_cloud(tmp_path / "a.xyz")
    write_cloud(tmp_path / "b.xyz", P, N, cloud)
    assert np.array_equal(np.loadtxt(tmp_path / "b.xyz")[:, 6], np.arange(50))
    (tmp_path / "c.obj").write_text("".join(f"v {x} {y} {z} 0.5 0.25 1\n" for x, y, z in P))
    cloud = read_cloud(tmp_path / "c.obj")
    assert cloud.normals is None
    write_cloud(tmp_path / "d.obj", P, N, cloud)
    again = read_cloud(tmp_path / "d.obj")
    assert np.array_equal(again.extra["colors"], np.tile([0.5, 0.25, 1.0], (50, 1)))
    assert np.array_equal(again.normals, N)


def test_faces_tell_a_mesh_from_a_cloud(tmp_path):
    (tmp_path / "m.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    (tmp_path / "m.off").write_text("OFF\n3 1 0\n0 0 0\n1 0 0\n0 1 0\n3 0 1 2\n")
    (tmp_path / "c.off").write_text("OFF\n3 0 0\n0 0 0\n1 0 0\n0 1 0\n")
    assert has_faces(tmp_path / "m.obj") and has_faces(tmp_path / "m.off")
    assert not has_faces(tmp_path / "c.off")


@pytest.mark.parametrize("name, content, message", [
    ("short.xyz", "1 2\n3 4\n", "2 columns"),
    ("words.xyz", "a b c\n", "cannot be read"),
    ("count.off", "OFF\n10 0 0\n1 2 3\n", "10 vertices announced"),
    ("empty.xyz", "", "empty"),
])
def test_bad_files_are_one_line_errors(tmp_path, name, content, message):
    (tmp_path / name).write_text(content)
    with pytest.raises(IRBFError, match=message) as info:
        read_cloud(tmp_path / name)
    assert name in str(info.value) and "\n" not in str(info.value)


def test_a_cloud_is_written_with_its_own_point_count(tmp_path, points):
    P, N = points
    with pytest.raises(IRBFError, match="49 points for a cloud of 50"):
        write_cloud(tmp_path / "a.xyz", P[:-1], None, CloudFile(P, None, "xyz", {}))
