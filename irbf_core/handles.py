"""Handles: sets of vertices with a 4x4 transform. An anchor is a handle whose transform is the
identity. Reading them from pose JSON files and from the survey's ``.sel``/``.def`` pair.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import IRBFError


@dataclass
class Handle:
    """A set of vertices moved together by one transform.

    Attributes
    ----------
    vertices : (k,) int64 array
        Indices into the mesh's vertices.
    transform : (4, 4) float64 array
        Target of a vertex p is ``transform @ [p, 1]`` (user frame, column vectors).
    name : str
    """

    vertices: np.ndarray
    transform: np.ndarray = field(default_factory=lambda: np.eye(4))
    name: str = ""

    def __post_init__(self):
        v = np.asarray(self.vertices, dtype=np.int64).reshape(-1)
        # Already sorted and unique (the editor's handles, every new handle set): kept as they
        # are, where np.unique sorted thousands of ids again (0.5 ms per handle).
        self.vertices = v if v.size < 2 or bool(np.all(v[1:] > v[:-1])) else np.unique(v)
        self.transform = np.asarray(self.transform, dtype=np.float64).reshape(4, 4)

    @property
    def is_anchor(self):
        return bool(np.allclose(self.transform, np.eye(4)))

    def targets(self, V):
        """Target positions (k, 3) of the handle's vertices, from rest positions ``V`` (n, 3)."""
        P = np.asarray(V, dtype=np.float64)[self.vertices]
        return P @ self.transform[:3, :3].T + self.transform[:3, 3]


_LAST_ROW = np.array([0.0, 0.0, 0.0, 1.0])
_LAST_ROW_TOLERANCE = 1e-8 + 1e-5 * _LAST_ROW  # np.allclose's, without its cost in every frame


def check_handles(handles, n_vertices, source="handles"):
    """Raise IRBFError unless every handle is non-empty, in range and has a finite affine
    transform with an invertible linear part."""
    for k, h in enumerate(handles):
        label = f"{source}: handle {k}" + (f" ('{h.name}')" if h.name else "")
        if h.vertices.size == 0:
            raise IRBFError(f"{label} has no vertices")
        if h.vertices.min() < 0 or h.vertices.max() >= n_vertices:
            raise IRBFError(f"{label}: vertex index out of range (found {int(h.vertices.min())}.."
                            f"{int(h.vertices.max())} for {n_vertices} vertices)")
        if not np.all(np.isfinite(h.transform)):
            raise IRBFError(f"{label}: transform contains NaN or infinity")
        if not np.all(np.abs(h.transform[3] - _LAST_ROW) <= _LAST_ROW_TOLERANCE):
            raise IRBFError(f"{label}: transform's last row must be [0, 0, 0, 1]")
        if abs(np.linalg.det(h.transform[:3, :3])) < 1e-12:
            raise IRBFError(f"{label}: transform is singular (it collapses the handle)")


@dataclass
class PoseFile:
    """What a POSE.json holds (:func:`load_pose_file`).

    Attributes
    ----------
    handles : list of Handle
    params : dict or None
        The :class:`~irbf_core.IRBFParams` the pose was made with (``to_dict``), when saved.
    sphere_scales : list of (int, (3,) float64 array)
        Per-sphere scales (the prescribed ``S_b = diag(scale)``) other than 1.
    """

    handles: list
    params: dict | None = None
    sphere_scales: list = field(default_factory=list)


def load_pose_file(path):
    """Read a POSE.json: ``{"handles": [{"vertices": [...], "transform": [[4x4 row-major]]},
    ...]}``, and, as the editor writes them, ``"params"`` (an object of
    :class:`~irbf_core.IRBFParams` fields) and ``"sphere_scales"`` (``[{"index": b, "scale":
    s}]``, s one or three positive numbers). Returns a :class:`PoseFile`; IRBFError naming the
    file and the field on bad content."""
    path = Path(path)
    if not path.exists():
        raise IRBFError(f"{path}: no such file")
    try:
        doc = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise IRBFError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("handles"), list):
        raise IRBFError(f"{path}: expected an object with a list 'handles'")
    handles = []
    for k, item in enumerate(doc["handles"]):
        if not isinstance(item, dict) or "vertices" not in item:
            raise IRBFError(f"{path}: handle {k} needs a 'vertices' list")
        listed = item["vertices"] if isinstance(item["vertices"], list) else [item["vertices"]]
        if any(isinstance(v, bool) for v in listed):
            raise IRBFError(f"{path}: handle {k} has true/false where vertex indices belong")
        try:
            vertices = np.asarray(item["vertices"], dtype=np.float64).reshape(-1)
            T = np.asarray(item.get("transform", np.eye(4).tolist()), dtype=np.float64)
        except (TypeError, ValueError):
            raise IRBFError(f"{path}: handle {k} has non-numeric vertices or transform") from None
        if vertices.size and not np.all(vertices == np.round(vertices)):
            raise IRBFError(f"{path}: handle {k} has non-integer vertex indices")
        if T.shape != (4, 4):
            raise IRBFError(f"{path}: handle {k} transform must be 4x4 (got shape {T.shape})")
        handles.append(Handle(vertices.astype(np.int64), T, name=str(item.get("name", ""))))
    params = doc.get("params")
    if params is not None and not isinstance(params, dict):
        raise IRBFError(f"{path}: 'params' must be an object of parameters")
    scales = doc.get("sphere_scales") or []
    if not isinstance(scales, list):
        raise IRBFError(f"{path}: 'sphere_scales' must be a list")
    return PoseFile(handles, params, parse_sphere_scales(scales, str(path)))


def parse_sphere_scales(items, where):
    """Per-sphere scales as files write them (a POSE.json, a session): a list of ``{"index":
    b, "scale": s}`` with b a sphere number and s one or three positive numbers. Returns
    [(b, (3,) float64 array)]; IRBFError naming ``where`` and the entry otherwise."""
    out = []
    for k, item in enumerate(items):
        label = f"{where}: sphere scale {k}"
        if not isinstance(item, dict):
            raise IRBFError(f"{label} must be an object with 'index' and 'scale'")
        b = item.get("index")
        if isinstance(b, bool) or not isinstance(b, int) or b < 0:
            raise IRBFError(f"{label}: 'index' must be a sphere index, not {json.dumps(b)}")
        try:
            scale = np.broadcast_to(np.asarray(item.get("scale"), dtype=np.float64), (3,)).copy()
        except (TypeError, ValueError):
            raise IRBFError(f"{label}: 'scale' must be one or three numbers") from None
        if not np.all(np.isfinite(scale)) or np.any(scale <= 0):
            raise IRBFError(f"{label}: scales must be positive")
        out.append((int(b), scale))
    return out


def load_pose_json(path):
    """The handles (list of :class:`Handle`) of a POSE.json (:func:`load_pose_file`)."""
    return load_pose_file(path).handles


def save_pose_json(path, handles, params=None, sphere_scales=None):
    """Write handles in the format of :func:`load_pose_file` (atomically), with the parameters
    (an :class:`~irbf_core.IRBFParams`) and the per-sphere scales ((nb, 3) array) the pose was
    made with, so that ``irbf pose`` gives the same pose."""
    from .mesh_io import atomic_write

    doc = {"handles": [{"name": h.name, "vertices": h.vertices.tolist(),
                        "transform": h.transform.tolist()} for h in handles]}
    if params is not None:
        doc["params"] = params.to_dict()
    if sphere_scales is not None:
        S = np.asarray(sphere_scales, dtype=np.float64).reshape(-1, 3)
        doc["sphere_scales"] = [{"index": int(b), "scale": S[b].tolist()}
                                for b in np.flatnonzero(np.any(S != 1.0, axis=1))]
    atomic_write(path, json.dumps(doc, indent=1).encode())


def _numeric_lines(path):
    lines = []
    for line in Path(path).read_text().splitlines():
        line = line.split("#", 1)[0].strip()
        if line:
            lines.append(line)
    return lines


def load_sel_def(sel_path, def_path, n_vertices=None):
    """Handles from the survey format: ``.sel`` (per vertex 0 fixed, 1 free, 2 handle) and
    ``.def`` (one 4x4 transform for the handle vertices).

    Returns
    -------
    list of Handle
        The anchor (status 0) and the handle (status 2), skipping empty ones.
    """
    for p in (sel_path, def_path):
        if not Path(p).exists():
            raise IRBFError(f"{p}: no such file")
    try:
        status = np.array([int(s) for s in _numeric_lines(sel_path)], dtype=np.int64)
    except ValueError:
        raise IRBFError(f"{sel_path}: expected one integer (0, 1 or 2) per line") from None
    if not np.isin(status, (0, 1, 2)).all():
        raise IRBFError(f"{sel_path}: status values must be 0 (fixed), 1 (free) or 2 (handle)")
    if n_vertices is not None and status.size != n_vertices:
        raise IRBFError(f"{sel_path}: {status.size} entries for a mesh of {n_vertices} vertices")
    try:
        T = np.array([[float(x) for x in line.split()] for line in _numeric_lines(def_path)])
    except ValueError:
        raise IRBFError(f"{def_path}: expected a 4x4 matrix of numbers") from None
    if T.shape != (4, 4):
        raise IRBFError(f"{def_path}: expected a 4x4 matrix (got shape {T.shape})")
    handles = []
    if (status == 0).any():
        handles.append(Handle(np.flatnonzero(status == 0), np.eye(4), name="fixed"))
    if (status == 2).any():
        handles.append(Handle(np.flatnonzero(status == 2), T, name="handle"))
    return handles
