"""Reading, validating and writing triangle meshes.

Loading goes through trimesh with ``process=False`` so that the vertex count and order of the
file are kept: a posed mesh written back lines up vertex for vertex with its input.
"""
from __future__ import annotations

import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np

from .errors import IRBFError

#: Extensions we read and write, by trimesh's file type names.
MESH_EXTENSIONS = ("obj", "ply", "off", "stl", "glb")


def file_extension(path) -> str:
    """The lower-case extension of ``path`` without its dot (``"ply"``)."""
    return Path(path).suffix.lower().lstrip(".")


def require_nonempty_file(path) -> Path:
    """``path`` as a Path, or IRBFError naming it: missing, or empty."""
    path = Path(path)
    if not path.exists():
        raise IRBFError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise IRBFError(f"{path}: file is empty")
    return path


def load_mesh(path):
    """Read a triangle mesh from disk and validate it.

    Parameters
    ----------
    path : str or os.PathLike
        OBJ, PLY, OFF, STL or GLB file. Multi-object files (GLB scenes) are merged.

    Returns
    -------
    V : (n, 3) float64 array
        Vertex positions, in the file's order.
    F : (f, 3) int64 array
        Triangle indices into ``V``.

    Raises
    ------
    IRBFError
        One line naming the file and the problem: missing, unreadable, unsupported extension, no
        triangles, non-finite coordinates or out-of-range indices.

    Examples
    --------
    >>> V, F = load_mesh("assets/tuning_fork.obj")  # doctest: +SKIP
    """
    import trimesh

    path = Path(path)
    if not path.exists():
        raise IRBFError(f"{path}: no such file")
    if path.is_dir():
        raise IRBFError(f"{path}: is a folder, not a mesh file")
    ext = file_extension(path)
    if ext not in MESH_EXTENSIONS:
        raise IRBFError(f"{path}: unsupported extension '.{ext}' (use one of: "
                        + ", ".join("." + e for e in MESH_EXTENSIONS) + ")")
    if path.stat().st_size == 0:
        raise IRBFError(f"{path}: file is empty")
    check_format_matches_extension(path, ext)
    try:
        # maintain_order: trimesh's OBJ reader otherwise drops unreferenced vertices, and the
        # promise is an output with the input's vertex count and order.
        options = {"maintain_order": True} if ext == "obj" else {}
        loaded = trimesh.load(str(path), file_type=ext, process=False, **options)
        if isinstance(loaded, trimesh.Scene):
            loaded = loaded.to_geometry() if hasattr(loaded, "to_geometry") else loaded.dump(concatenate=True)
    except Exception as exc:  # trimesh raises many types for malformed files
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        if isinstance(exc, IndexError):
            raise IRBFError(f"{path}: face indices out of range ({reason[:160]})") from None
        raise IRBFError(f"{path}: cannot be read as .{ext} ({reason[:160]})") from None
    if isinstance(loaded, trimesh.PointCloud):
        raise IRBFError(f"{path}: {len(loaded.vertices)} vertices but no triangles (a point cloud); "
                        "irbf needs a surface to fill with spheres")
    V = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), dtype=np.float64)
    F = np.asarray(getattr(loaded, "faces", np.zeros((0, 3))), dtype=np.int64)
    if ext == "stl" and F.size:
        V, F = merge_coincident_vertices(V, F)
    return validate_mesh(V, F, name=str(path))


def sniff_format(path):
    """The format a file's first bytes say it holds (``"off"``, ``"ply"``, ``"glb"``, ASCII
    ``"stl"`` or ``"obj"``), or None when they say nothing sure (a binary STL, say)."""
    with open(path, "rb") as f:
        head = f.read(4096)
    if head.startswith(b"glTF"):
        return "glb"
    text = head.decode("ascii", errors="replace")
    words = [line.split()[0] for line in text.splitlines()
             if line.strip() and not line.lstrip().startswith("#")]
    if not words:
        return None
    first = words[0]
    if first == "ply":
        return "ply"
    if first.endswith("OFF") and len(first) <= 5:  # OFF, COFF, NOFF, CNOFF, STOFF
        return "off"
    if first == "solid" and "facet" in text:
        return "stl"
    if first in ("v", "vn", "vt", "f", "o", "g", "mtllib", "usemtl", "s"):
        return "obj"
    return None


def check_format_matches_extension(path, ext):
    """IRBFError when the content is another format than the extension says: a parser of the
    wrong format reads nothing and the message would be about that ("no points")."""
    found = sniff_format(path)
    if found is not None and found != ext:
        raise IRBFError(f"{path}: holds a .{found} file, not .{ext} (rename it to end in .{found})")


def merge_coincident_vertices(V, F):
    """Merge exactly coincident vertices, numbering them by first use (STL stores triangle
    soups: without this every triangle would be its own part)."""
    _, first, inverse = np.unique(V, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)            # unique rows in order of first occurrence
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return V[np.sort(first)], rank[inverse.reshape(-1)][F]


def validate_mesh(V, F, name="mesh"):
    """Check a mesh for the problems that would break the pipeline.

    Parameters
    ----------
    V : (n, 3) array_like
    F : (f, 3) array_like of int
    name : str
        Used in error messages (usually the file path).

    Returns
    -------
    V : (n, 3) float64 array
    F : (f', 3) int64 array
        ``F`` without degenerate faces (a repeated index); order of the rest kept.
    """
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.asarray(F)
    if V.ndim != 2 or V.shape[1] != 3 or V.shape[0] == 0:
        raise IRBFError(f"{name}: no vertices (expected an n x 3 array of positions)")
    if F.size == 0:
        raise IRBFError(f"{name}: {V.shape[0]} vertices but no triangles; irbf needs a surface")
    if F.ndim != 2 or F.shape[1] != 3:
        raise IRBFError(f"{name}: faces must be triangles (got shape {F.shape})")
    bad = ~np.isfinite(V).all(axis=1)
    if bad.any():
        raise IRBFError(f"{name}: {int(bad.sum())} vertices have NaN or infinite coordinates "
                        f"(first is vertex {int(np.flatnonzero(bad)[0])})")
    F = np.ascontiguousarray(F, dtype=np.int64)
    if F.min() < 0 or F.max() >= V.shape[0]:
        raise IRBFError(f"{name}: face indices out of range (found {int(F.min())}..{int(F.max())} "
                        f"for {V.shape[0]} vertices)")
    degenerate = (F[:, 0] == F[:, 1]) | (F[:, 1] == F[:, 2]) | (F[:, 0] == F[:, 2])
    F = F[~degenerate]
    if F.shape[0] == 0:
        raise IRBFError(f"{name}: every triangle is degenerate (repeats a vertex)")
    extent = V.max(axis=0) - V.min(axis=0)
    if not np.linalg.norm(extent) > 0:
        raise IRBFError(f"{name}: all vertices coincide; the shape has no size")
    return V, F


def save_mesh(path, V, F, overwrite=True):
    """Write a triangle mesh atomically (temporary file in the same folder, then rename).

    Parameters
    ----------
    path : str or os.PathLike
        Format chosen by extension: OBJ, PLY, OFF, STL or GLB.
    V : (n, 3) array_like
    F : (f, 3) array_like of int
    overwrite : bool
        When False an existing file is an error, so an input mesh is never replaced silently.
    """
    import trimesh

    path = Path(path)
    ext = file_extension(path)
    choices = ", ".join("." + e for e in MESH_EXTENSIONS)
    if path.is_dir():
        raise IRBFError(f"{path}: is a folder; give a file name (ending in one of: {choices})")
    if not ext:
        raise IRBFError(f"{path}: no extension; add one of: {choices}")
    if ext not in MESH_EXTENSIONS:
        raise IRBFError(f"{path}: cannot write '.{ext}' (use one of: {choices})")
    if path.exists() and not overwrite:
        raise IRBFError(f"{path}: exists already; choose another name or allow overwriting")
    V = np.asarray(V, dtype=np.float64)
    mesh = trimesh.Trimesh(V, np.asarray(F, dtype=np.int64), process=False)
    # trimesh's own places (OBJ 8, OFF 10) are fixed: too few for a small shape
    options = {"digits": max(text_digits(V), {"obj": 8, "off": 10}[ext])} if ext in ("obj", "off") else {}
    data = mesh.export(file_type=ext, **options)
    atomic_write(path, data.encode() if isinstance(data, str) else data)


#: Text formats write coordinates to this fraction of the shape's size or finer.
TEXT_PRECISION = 1e-8


def text_digits(V):
    """Decimal places for the coordinates (n, 3) of a text format (OBJ, OFF) that round no
    vertex by more than :data:`TEXT_PRECISION` of the shape's size (a shape 1e-6 across
    written with 8 places kept two significant digits)."""
    V = np.asarray(V, dtype=np.float64)
    size = float(np.max(np.ptp(V, axis=0))) if V.size else 1.0
    if not np.isfinite(size) or size <= 0:
        return 8
    return int(np.clip(np.ceil(-np.log10(size * TEXT_PRECISION)), 8, 17))


def atomic_write(path, data: bytes):
    """Write ``data`` to ``path`` so that a crash leaves either the old file or the new one."""
    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise IRBFError(f"{path}: folder {folder} does not exist")
    fd, tmp = tempfile.mkstemp(prefix="." + path.name + ".", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        # mkstemp makes a private file; give the result the mode a plain open() would
        # (or keep the mode of the file it replaces).
        if path.exists():
            mode = path.stat().st_mode & 0o777
        else:
            umask = os.umask(0)
            os.umask(umask)
            mode = 0o666 & ~umask
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def mesh_hash(V, F):
    """SHA-256 hex digest of a mesh's content: vertices (n, 3) as float64, faces (f, 3) as
    int64 (the identity of a mesh for the cache and for saved sessions)."""
    h = hashlib.sha256()
    h.update(np.ascontiguousarray(V, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(F, dtype=np.int64).tobytes())
    return h.hexdigest()
