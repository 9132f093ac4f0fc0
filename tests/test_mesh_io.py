import numpy as np
import pytest
from conftest import capsule

from irbf_core.errors import IRBFError
from irbf_core.mesh_io import MESH_EXTENSIONS, load_mesh, save_mesh, validate_mesh


@pytest.mark.parametrize("ext", MESH_EXTENSIONS)
def test_round_trip_keeps_vertex_order(tmp_path, ext):
    V, F = capsule(count=(8, 8))
    V = V[::-1].copy()  # an order trimesh would not produce itself
    F = (V.shape[0] - 1 - F)[:, ::-1]
    path = tmp_path / f"m.{ext}"
    save_mesh(path, V, F)
    V2, F2 = load_mesh(path)
    assert V2.shape == V.shape
    if ext == "stl":  # no shared vertices in the file: the same triangles, numbered by first use
        assert np.allclose(V2[F2], V[F], atol=1e-6)
        return
    assert np.allclose(V2, V, atol=1e-6)  # GLB stores float32
    assert np.array_equal(F2, F)


@pytest.mark.parametrize("ext", MESH_EXTENSIONS)
@pytest.mark.parametrize("size", [1e-6, 1.0, 1e6])
def test_every_format_keeps_the_shape_at_any_size(tmp_path, ext, size):
    # Text formats with a fixed count of decimals kept two significant digits of a shape 1e-6
    # across (OBJ, 8 places): 0.5% of its size lost to rounding.
    V, F = capsule(count=(8, 8))
    V = V * size + 3.0 * size
    path = tmp_path / f"m.{ext}"
    save_mesh(path, V, F)
    V2, F2 = load_mesh(path)
    error = np.abs(V2[F2] - V[F]).max() if ext == "stl" else np.abs(V2 - V).max()
    assert error <= 1e-7 * np.ptp(V, axis=0).max()  # float32 (STL, GLB, PLY) or the text's digits


@pytest.mark.parametrize("written, named", [("off", "obj"), ("obj", "off"), ("ply", "obj"),
                                            ("stl", "off"), ("glb", "ply")])
def test_a_file_named_as_another_format_says_which_it_holds(tmp_path, written, named):
    # An OFF file named .obj read as OBJ gave "no points", about nothing the user did.
    from irbf_core.objects import load_object

    V, F = capsule(count=(6, 6))
    save_mesh(tmp_path / f"m.{written}", V, F)
    if written == "stl":  # trimesh writes binary STL; an ASCII one says so in its text
        import trimesh

        (tmp_path / "m.stl").write_text(trimesh.exchange.stl.export_stl_ascii(trimesh.Trimesh(V, F)))
    wrong = tmp_path / f"m_{written}.{named}"
    wrong.write_bytes((tmp_path / f"m.{written}").read_bytes())
    for read in (load_mesh, load_object):
        with pytest.raises(IRBFError, match=rf"holds a \.{written} file, not \.{named} \(rename it"):
            read(wrong)


def test_save_refuses_to_overwrite_when_asked(tmp_path):
    V, F = capsule(count=(6, 6))
    path = tmp_path / "m.obj"
    save_mesh(path, V, F)
    with pytest.raises(IRBFError, match="exists"):
        save_mesh(path, V, F, overwrite=False)


def test_a_save_to_a_folder_or_without_extension_says_which(tmp_path):
    V, F = capsule(count=(6, 6))
    with pytest.raises(IRBFError, match="is a folder; give a file name"):
        save_mesh(tmp_path, V, F)
    with pytest.raises(IRBFError, match="no extension; add one of: .obj"):
        save_mesh(tmp_path / "posed", V, F)


def test_validation_messages():
    V, F = capsule(count=(6, 6))
    with pytest.raises(IRBFError, match="no triangles"):
        validate_mesh(V, np.zeros((0, 3)), "x.obj")
    bad = V.copy()
    bad[3, 1] = np.nan
    with pytest.raises(IRBFError, match="NaN"):
        validate_mesh(bad, F, "x.obj")
    with pytest.raises(IRBFError, match="out of range"):
        validate_mesh(V, F + 1000, "x.obj")
    degenerate = np.vstack([F, [[0, 0, 1]]])
    assert validate_mesh(V, degenerate)[1].shape == F.shape


def test_obj_unreferenced_vertices_are_kept(tmp_path):
    path = tmp_path / "u.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 5 5 5\nv 0 0 1\nf 1 2 3\nf 1 2 5\n")
    V, F = load_mesh(path)
    assert V.shape == (5, 3) and F.tolist() == [[0, 1, 2], [0, 1, 4]]


class Interrupted(BaseException):
    """Stands for the process being killed between writing and renaming."""


def writers(tmp_path):
    from irbf_core import Handle, save_pose_json
    from irbf_core.cache import save_entry

    V, F = capsule(count=(6, 6))
    return {
        "mesh": (tmp_path / "posed.obj", lambda p: save_mesh(p, V * 2.0, F)),
        "pose": (tmp_path / "pose.json", lambda p: save_pose_json(p, [Handle([0, 1])])),
        "cache entry": (tmp_path / ("0" * 40 + ".npz"),
                        lambda p: save_entry("0" * 40, {"a": np.ones(3)}, p.parent)),
    }


@pytest.mark.parametrize("writer", ["mesh", "pose", "cache entry"])
def test_a_save_interrupted_before_its_rename_keeps_the_old_file(tmp_path, monkeypatch, writer):
    import os

    path, write = writers(tmp_path)[writer]
    path.write_bytes(b"the previous version")

    def killed(src, dst):
        raise Interrupted()

    monkeypatch.setattr(os, "replace", killed)
    with pytest.raises(Interrupted):
        write(path)
    assert path.read_bytes() == b"the previous version"
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]  # no temporary left
    monkeypatch.undo()
    write(path)
    assert path.read_bytes() != b"the previous version"
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]
