"""Tetrahedral mesh files: read, boundary, and written back in their own format."""
import meshio
import numpy as np
import pytest
from conftest import tet_box

from irbf_core import IRBFError
from irbf_core.volume_io import (boundary_triangles, read_volume_mesh, tet_volumes,
                                 write_volume_mesh)


def write_box(path, **options):
    P, T = tet_box(3)
    meshio.write(str(path), meshio.Mesh(P, [("tetra", T)]), **options)
    return P, T


def test_the_boundary_of_a_box_is_its_six_faces():
    P, T = tet_box(3)
    B = boundary_triangles(T)
    from irbf_core.metrics import signed_volume
    from irbf_core.volume import surface_area

    assert tet_volumes(P, T).min() > 0
    assert signed_volume(P, B) == pytest.approx(tet_volumes(P, T).sum())
    assert surface_area(P, B) == pytest.approx(2 * 0.36 + 4 * 0.6 * 2.0)


@pytest.mark.parametrize("name, options, header", [
    ("box.mesh", {}, b"MeshVersionFormatted"),
    ("box.msh", {"file_format": "gmsh22", "binary": False}, b"$MeshFormat\n2.2 0 8"),
    ("box.msh", {"file_format": "gmsh", "binary": True}, b"$MeshFormat\n4.1 1 8"),
    ("box.vtk", {}, b"# vtk DataFile"),
])
def test_round_trip_keeps_vertices_cells_and_format(tmp_path, name, options, header):
    P, T = write_box(tmp_path / name, **options)
    volume = read_volume_mesh(tmp_path / name)
    assert np.array_equal(volume.points, P) and np.array_equal(volume.tets, T)
    out = tmp_path / ("posed" + (tmp_path / name).suffix)
    write_volume_mesh(out, P * 2.0, volume)
    assert out.read_bytes().lstrip().startswith(header)
    again = read_volume_mesh(out)
    assert np.allclose(again.points, P * 2.0) and np.array_equal(again.tets, T)


def test_another_format_drops_the_first_formats_own_data(tmp_path):
    write_box(tmp_path / "box.mesh")
    volume = read_volume_mesh(tmp_path / "box.mesh")
    write_volume_mesh(tmp_path / "box.vtu", volume.points, volume)
    assert np.array_equal(read_volume_mesh(tmp_path / "box.vtu").tets, volume.tets)


def test_bad_volume_files_are_one_line_errors(tmp_path):
    (tmp_path / "junk.msh").write_text("garbage\n")
    P, T = tet_box(2)
    meshio.write(str(tmp_path / "tri.vtk"), meshio.Mesh(P, [("triangle", T[:, :3])]))
    T2 = T.copy()
    T2[0, 1] = T2[0, 0]
    meshio.write(str(tmp_path / "flat.vtk"), meshio.Mesh(P, [("tetra", T2)]))
    for name, message in (("junk.msh", "cannot be read"), ("tri.vtk", "no tetrahedra"),
                          ("flat.vtk", "repeats a vertex"), ("none.mesh", "no such file")):
        with pytest.raises(IRBFError, match=message) as info:
            read_volume_mesh(tmp_path / name)
        assert name in str(info.value) and "\n" not in str(info.value)
