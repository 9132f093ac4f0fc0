"""Reading and writing point clouds: PLY, XYZ, OBJ and OFF files without faces.

A cloud is written back in the format it came in, point for point in the same order, with
its other attributes (a PLY's colours and any other vertex property, an XYZ's extra columns,
an OBJ's vertex colours) kept; positions and normals are replaced.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import IRBFError
from .mesh_io import file_extension, require_nonempty_file

#: Extensions a cloud is read from and written to.
CLOUD_EXTENSIONS = ("ply", "xyz", "obj", "off")

_PLY_TYPES = {"char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1", "short": "i2",
              "int16": "i2", "ushort": "u2", "uint16": "u2", "int": "i4", "int32": "i4",
              "uint": "u4", "uint32": "u4", "float": "f4", "float32": "f4", "double": "f8",
              "float64": "f8"}
_PLY_NAMES = {"i1": "char", "u1": "uchar", "i2": "short", "u2": "ushort", "i4": "int",
              "u4": "uint", "f4": "float", "f8": "double"}


@dataclass
class CloudFile:
    """A point cloud as read from a file.

    Attributes
    ----------
    points : (n, 3) float64 array
    normals : (n, 3) float64 array or None
        As stored (not normalised); None when the file has none.
    format : str
        The extension it was read from.
    extra : dict
        What else the file holds per point, to write back: ``ply`` (a structured array of
        every vertex property), ``columns`` (XYZ: the columns after the normals, (n, c)),
        ``colors`` (OBJ: (n, 3) vertex colours), ``off_header`` (``OFF``, ``NOFF``, ...).
    """

    points: np.ndarray
    normals: np.ndarray = None
    format: str = "xyz"
    extra: dict = field(default_factory=dict)


def _fail(path, reason):
    raise IRBFError(f"{path}: cannot be read as a point cloud ({reason})")


# ---------------------------------------------------------------------- is it a cloud?
def _ply_header(path):
    """The header lines of a PLY file (bytes decoded as ASCII), up to ``end_header``."""
    lines = []
    with open(path, "rb") as f:
        for _ in range(10_000):
            line = f.readline()
            if not line:
                break
            text = line.decode("ascii", errors="replace").strip()
            lines.append(text)
            if text == "end_header":
                return lines
    return None


def has_faces(path):
    """Whether a PLY, OBJ or OFF file holds faces (False: a point cloud). An XYZ never does."""
    path = Path(path)
    ext = file_extension(path)
    if ext == "xyz":
        return False
    if ext == "ply":
        header = _ply_header(path)
        if header is None:
            return True  # not a PLY we understand: let the mesh reader say why
        for line in header:
            parts = line.split()
            if len(parts) == 3 and parts[0] == "element" and parts[1] == "face":
                return int(parts[2]) > 0
        return False
    if ext == "obj":
        import re

        return re.search(rb"(?:^|\n)[ \t]*f[ \t]", path.read_bytes()) is not None
    if ext == "off":
        tokens = _off_tokens(path)
        return tokens is None or len(tokens) < 4 or _int(tokens[2]) != 0
    return True


def _int(text):
    try:
        return int(text)
    except ValueError:
        return -1


def _off_tokens(path, limit=None):
    """Tokens of an OFF file with comments removed (None when unreadable)."""
    try:
        text = Path(path).read_text(errors="replace")
    except OSError:
        return None
    tokens = []
    for line in text.splitlines():
        line = line.split("#", 1)[0]
        tokens.extend(line.split())
        if limit is not None and len(tokens) >= limit:
            break
    return tokens


# ---------------------------------------------------------------------- reading
def read_cloud(path):
    """Read a point cloud (PLY, XYZ, OBJ or OFF without faces).

    Returns
    -------
    CloudFile

    Raises
    ------
    IRBFError
        One line naming the file: missing, empty, unreadable, no points.
    """
    path = require_nonempty_file(path)
    ext = file_extension(path)
    reader = {"ply": _read_ply, "xyz": _read_xyz, "obj": _read_obj, "off": _read_off}.get(ext)
    if reader is None:
        raise IRBFError(f"{path}: unsupported point cloud extension '.{ext}' (use one of: "
                        + ", ".join("." + e for e in CLOUD_EXTENSIONS) + ")")
    cloud = reader(path)
    if cloud.points.shape[0] == 0:
        raise IRBFError(f"{path}: no points")
    return cloud


def _read_ply(path):
    import trimesh

    try:
        loaded = trimesh.load(str(path), file_type="ply", process=False)
    except Exception as exc:  # trimesh raises many types for malformed files
        _fail(path, str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__)
    raw = getattr(loaded, "metadata", {}).get("_ply_raw", {}).get("vertex")
    if raw is None or "data" not in raw:
        _fail(path, "no vertex element")
    data = np.asarray(raw["data"])
    if data.dtype.names is None:
        _fail(path, "vertex properties are not a table")
    data = data.reshape(-1)
    names = data.dtype.names
    if not all(c in names for c in "xyz"):
        _fail(path, "vertices need x, y and z")
    P = np.column_stack([data[c].astype(np.float64) for c in "xyz"])
    N = None
    if all(c in names for c in ("nx", "ny", "nz")):
        N = np.column_stack([data[c].astype(np.float64) for c in ("nx", "ny", "nz")])
    return CloudFile(P, N, "ply", {"ply": data.copy()})


def _read_xyz(path):
    try:
        table = np.loadtxt(path, ndmin=2, comments="#", delimiter=None)
    except ValueError:
        try:
            table = np.loadtxt(path, ndmin=2, comments="#", delimiter=",")
        except ValueError as exc:
            _fail(path, str(exc).splitlines()[0][:160])
    if table.shape[1] < 3:
        _fail(path, f"{table.shape[1]} columns, need x y z [nx ny nz ...]")
    N = table[:, 3:6] if table.shape[1] >= 6 else None
    rest = table[:, 6:] if table.shape[1] >= 6 else table[:, 3:]
    return CloudFile(table[:, :3].copy(), None if N is None else N.copy(), "xyz",
                     {"columns": rest.copy(), "columns_after_normals": N is not None})


def _read_obj(path):
    v, vn = [], []
    with open(path, "r", errors="replace") as f:
        for line in f:
            if line.startswith("v "):
                v.append(line.split()[1:])
            elif line.startswith("vn "):
                vn.append(line.split()[1:4])
    try:
        width = {len(row) for row in v}
        if width - {3, 4, 6, 7}:
            _fail(path, "vertex lines need 3 coordinates (and optionally w or r g b)")
        rows = [row[:3] + (row[3:6] if len(row) >= 6 else []) for row in v]
        table = np.array([[float(x) for x in row] + [np.nan] * (6 - len(row)) for row in rows])
        N = np.array(vn, dtype=np.float64) if vn else None
    except ValueError as exc:
        _fail(path, str(exc)[:160])
    if table.size == 0:
        return CloudFile(np.zeros((0, 3)), None, "obj")
    colors = table[:, 3:6] if not np.isnan(table[:, 3:6]).any() else None
    if N is not None and N.shape != (table.shape[0], 3):
        N = None  # normals not one per vertex: estimated instead
    return CloudFile(table[:, :3].copy(), N, "obj", {"colors": colors})


def _read_off(path):
    tokens = _off_tokens(path)
    if not tokens:
        _fail(path, "empty")
    head = tokens[0]
    if not head.endswith("OFF"):
        _fail(path, "no OFF header")
    try:
        n = int(tokens[1])
    except (IndexError, ValueError):
        _fail(path, "no vertex count")
    per = 3 + (3 if "N" in head[:-3] else 0) + (4 if "C" in head[:-3] else 0)
    values = tokens[4:4 + n * per]
    if len(values) < n * per:
        _fail(path, f"{n} vertices announced, fewer given")
    try:
        table = np.array(values, dtype=np.float64).reshape(n, per)
    except ValueError as exc:
        _fail(path, str(exc)[:160])
    N = table[:, 3:6].copy() if "N" in head[:-3] else None
    return CloudFile(table[:, :3].copy(), N, "off", {"off_header": head, "off_table": table})


# ---------------------------------------------------------------------- writing
def write_cloud(path, points, normals, like):
    """Write a cloud in the format of ``path``'s extension, with the attributes of the
    :class:`CloudFile` ``like`` (same point count and order) where that format holds them.

    Parameters
    ----------
    path : str or os.PathLike
    points : (n, 3) float array
    normals : (n, 3) float array or None
        Written where the format holds normals (PLY adds nx, ny, nz if the input had none).
    like : CloudFile
    """
    from .mesh_io import atomic_write

    path = Path(path)
    ext = file_extension(path)
    P = np.asarray(points, dtype=np.float64)
    N = None if normals is None else np.asarray(normals, dtype=np.float64)
    if P.shape[0] != like.points.shape[0]:
        raise IRBFError(f"{path}: {P.shape[0]} points for a cloud of {like.points.shape[0]}")
    writer = {"ply": _ply_bytes, "xyz": _xyz_bytes, "obj": _obj_bytes, "off": _off_bytes}.get(ext)
    if writer is None:
        raise IRBFError(f"{path}: cannot write a point cloud as '.{ext}' (use one of: "
                        + ", ".join("." + e for e in CLOUD_EXTENSIONS) + ")")
    atomic_write(path, writer(P, N, like if like.format == ext else _converted(like)))


def _converted(like):
    """The attributes of ``like`` that another format can carry (none beyond the normals)."""
    return CloudFile(like.points, like.normals, like.format, {})


def _ply_bytes(P, N, like):
    data = like.extra.get("ply")
    if data is None:
        fields = [(c, "<f8") for c in "xyz"]
        data = np.zeros(P.shape[0], dtype=fields)
    data = data.copy()
    if N is not None and not all(c in data.dtype.names for c in ("nx", "ny", "nz")):
        from numpy.lib import recfunctions

        data = recfunctions.append_fields(data, ["nx", "ny", "nz"],
                                          [np.zeros(P.shape[0], np.float32)] * 3, usemask=False)
    for j, c in enumerate("xyz"):
        data[c] = P[:, j]
    if N is not None:
        for j, c in enumerate(("nx", "ny", "nz")):
            data[c] = N[:, j]
    dtype = []
    lines = ["ply", "format binary_little_endian 1.0", f"element vertex {P.shape[0]}"]
    for name in data.dtype.names:
        kind = data.dtype[name]
        code = kind.str.lstrip("<>|=")
        if code not in _PLY_NAMES:
            raise IRBFError(f"vertex property '{name}' of type {kind} cannot be written to PLY")
        dtype.append((name, "<" + code))
        lines.append(f"property {_PLY_NAMES[code]} {name}")
    lines.append("end_header")
    body = data.astype(dtype).tobytes()
    return ("\n".join(lines) + "\n").encode("ascii") + body


def _rows(table, prefix=""):
    """Lines of numbers (shortest round-trip digits), one per row of ``table`` (n, c)."""
    text = np.char.mod("%.17g", np.asarray(table, dtype=np.float64))
    lines = [" ".join(row) for row in text.tolist()]
    return "".join(prefix + line + "\n" for line in lines)


def _xyz_bytes(P, N, like):
    columns = [P]
    if N is not None:
        columns.append(N)
    rest = like.extra.get("columns")
    if rest is not None and rest.shape[1]:
        columns.append(rest)
    return _rows(np.hstack(columns)).encode()


def _obj_bytes(P, N, like):
    colors = like.extra.get("colors")
    table = P if colors is None else np.hstack([P, colors])
    out = _rows(table, "v ")
    if N is not None:
        out += _rows(N, "vn ")
    return out.encode()


def _off_bytes(P, N, like):
    head = like.extra.get("off_header", "OFF")
    table = like.extra.get("off_table")
    has_n = "N" in head[:-3]
    if table is None or table.shape[0] != P.shape[0]:
        head, table, has_n = ("NOFF" if N is not None else "OFF"), None, N is not None
        table = np.hstack([P] + ([N] if N is not None else []))
    table = table.copy()
    table[:, :3] = P
    if has_n and N is not None:
        table[:, 3:6] = N
    return (f"{head}\n{P.shape[0]} 0 0\n" + _rows(table)).encode()
