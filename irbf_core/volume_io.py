"""Reading and writing tetrahedral meshes (Medit ``.mesh``, Gmsh ``.msh``, VTK ``.vtk`` and
``.vtu``) through meshio.

A tetrahedral mesh is posed by the map of its boundary: its boundary triangles are the support
surface, and every vertex, inside or on the boundary, moves by the map. It is written back in
its own format with the same vertex count and order and the same cells.
"""
from __future__ import annotations

import contextlib
import copy
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import IRBFError
from .mesh_io import file_extension, require_nonempty_file

#: Extensions of tetrahedral meshes, and meshio's name of each format.
VOLUME_FORMATS = {"mesh": "medit", "msh": "gmsh", "vtk": "vtk", "vtu": "vtu"}
VOLUME_EXTENSIONS = tuple(VOLUME_FORMATS)


@dataclass
class VolumeFile:
    """A tetrahedral mesh as read from a file.

    Attributes
    ----------
    points : (n, 3) float64 array
    tets : (t, 4) int64 array
    mesh : meshio.Mesh
        Everything the file holds (other cells, data), to write back.
    format : str
        meshio's format name.
    options : dict
        meshio's write options that reproduce the file (Gmsh: ``binary``).
    """

    points: np.ndarray
    tets: np.ndarray
    mesh: object
    format: str
    options: dict = None


@contextlib.contextmanager
def quiet():
    """meshio prints warnings and errors of its own; the promise is one line of ours."""
    sink = io.StringIO()
    with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
        yield


def read_volume_mesh(path):
    """Read a tetrahedral mesh.

    Returns
    -------
    VolumeFile

    Raises
    ------
    IRBFError
        One line naming the file: missing, unreadable, no tetrahedra, NaN, indices out of
        range, a tetrahedron of repeated vertices.
    """
    import meshio

    path = require_nonempty_file(path)
    ext = file_extension(path)
    if ext not in VOLUME_FORMATS:
        raise IRBFError(f"{path}: unsupported volume mesh extension '.{ext}' (use one of: "
                        + ", ".join("." + e for e in VOLUME_EXTENSIONS) + ")")
    fmt, options = file_format(path)
    try:
        with quiet():
            mesh = meshio.read(str(path), file_format="gmsh" if fmt.startswith("gmsh") else fmt)
    except (Exception, SystemExit) as exc:  # meshio raises many types, and exits on some
        reason = str(exc).splitlines()[0][:160] if not isinstance(exc, SystemExit) and str(exc) \
            else f"not a {fmt} file" if isinstance(exc, SystemExit) else type(exc).__name__
        raise IRBFError(f"{path}: cannot be read as .{ext} ({reason})") from None
    blocks = [np.asarray(c.data, dtype=np.int64) for c in mesh.cells if c.type == "tetra"]
    if not blocks:
        kinds = sorted({c.type for c in mesh.cells}) or ["none"]
        raise IRBFError(f"{path}: no tetrahedra (cells: {', '.join(kinds)})")
    T = np.vstack(blocks)
    P = np.asarray(mesh.points, dtype=np.float64)
    if P.ndim != 2 or P.shape[0] == 0:
        raise IRBFError(f"{path}: no vertices")
    if P.shape[1] == 2:
        P = np.column_stack([P, np.zeros(P.shape[0])])
    bad = ~np.isfinite(P).all(axis=1)
    if bad.any():
        raise IRBFError(f"{path}: {int(bad.sum())} vertices have NaN or infinite coordinates "
                        f"(first is vertex {int(np.flatnonzero(bad)[0])})")
    if T.min() < 0 or T.max() >= P.shape[0]:
        raise IRBFError(f"{path}: tetrahedron indices out of range (found {int(T.min())}.."
                        f"{int(T.max())} for {P.shape[0]} vertices)")
    S = np.sort(T, axis=1)
    if np.any(S[:, 1:] == S[:, :-1]):
        raise IRBFError(f"{path}: a tetrahedron repeats a vertex")
    return VolumeFile(P, T, mesh, fmt, options)


def file_format(path):
    """meshio's format name and write options that reproduce the file at ``path``: a Gmsh
    file keeps its version (2.2 or 4.1) and its binary or ASCII body."""
    ext = file_extension(path)
    if ext != "msh":
        return VOLUME_FORMATS[ext], {}
    with open(path, "rb") as f:
        head = f.read(64).split(b"\n")
    if len(head) > 1 and head[0].strip() == b"$MeshFormat":
        fields = head[1].split()
        version = fields[0].decode(errors="replace") if fields else "4.1"
        binary = len(fields) > 1 and fields[1] == b"1"
        return ("gmsh22" if version.startswith("2") else "gmsh"), {"binary": binary}
    return "ansys", {"binary": False}


def boundary_triangles(T):
    """Triangles (b, 3) on the boundary of tetrahedra ``T`` (t, 4): the faces that belong to
    one tetrahedron only, facing out."""
    import igl

    F = igl.boundary_facets(np.ascontiguousarray(T, dtype=np.int64))
    F = F[0] if isinstance(F, tuple) else F
    return np.asarray(F, dtype=np.int64).reshape(-1, 3)


def compact_surface(V, F):
    """The vertices a surface uses, renumbered: ``(V[used], F')`` and ``used`` (k,)."""
    used = np.unique(F)
    remap = np.full(V.shape[0], -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    return V[used], remap[F], used


def tet_volumes(P, T):
    """Signed volumes (t,) of tetrahedra ``T`` (t, 4) with vertices ``P`` (n, 3)."""
    a, b, c, d = (P[T[:, i]] for i in range(4))
    return np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a)) / 6.0


def like_extension(like):
    """The extension of the format a :class:`VolumeFile` was read in."""
    for ext, fmt in VOLUME_FORMATS.items():
        if fmt == like.format:
            return ext
    return "msh"  # gmsh22, gmsh (4.1), ansys


def write_volume_mesh(path, points, like):
    """Write the tetrahedral mesh ``like`` (a :class:`VolumeFile`) with new ``points`` (n, 3),
    in the format of ``path``'s extension, atomically."""
    import meshio

    from .mesh_io import atomic_write

    path = Path(path)
    ext = file_extension(path)
    if ext not in VOLUME_FORMATS:
        raise IRBFError(f"{path}: cannot write a volume mesh as '.{ext}' (use one of: "
                        + ", ".join("." + e for e in VOLUME_EXTENSIONS) + ")")
    P = np.asarray(points, dtype=np.float64)
    if P.shape != like.points.shape:
        raise IRBFError(f"{path}: {P.shape[0]} vertices for a mesh of {like.points.shape[0]}")
    mesh = copy.copy(like.mesh)
    mesh.points = P[:, :np.asarray(like.mesh.points).shape[1]].copy()
    if ext != like_extension(like):
        # Another format: the cells, and only the data that is not the first format's own.
        def general(data):
            return {k: v for k, v in data.items() if ":" not in k}

        mesh = meshio.Mesh(mesh.points, like.mesh.cells, point_data=general(like.mesh.point_data),
                           cell_data=general(like.mesh.cell_data))
    tmp = path.with_name("." + path.stem + ".writing." + ext)
    try:
        fmt, options = VOLUME_FORMATS[ext], {}
        if ext == like_extension(like):
            fmt, options = like.format, dict(like.options or {})
        elif ext == "msh":
            fmt = "gmsh22"
        with quiet():
            try:
                meshio.write(str(tmp), mesh, file_format=fmt, **options)
            except (KeyError, ValueError):
                # meshio cannot write back every tag set it reads (Gmsh 4.1 entities): the
                # vertices and cells, without the format's tags.
                meshio.write(str(tmp), meshio.Mesh(mesh.points, mesh.cells), file_format=fmt,
                             **options)
        atomic_write(path, tmp.read_bytes())
    except IRBFError:
        raise
    except (Exception, SystemExit) as exc:
        raise IRBFError(f"{path}: cannot write ({str(exc).splitlines()[0][:160]})") from None
    finally:
        if tmp.exists():
            tmp.unlink()
