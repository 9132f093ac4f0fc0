"""The editor's document: what a session stores and what undo restores.

A :class:`Document` is plain data (handles, parameters, sphere scales, keys, stored poses,
symmetry, painted density). Commands change it through :class:`irbf_editor.EditorModel`;
history snapshots are deep copies of it, and :func:`documents_equal` compares two of them
exactly (undo must give back the previous document bit for bit).
"""
from __future__ import annotations

import copy
import hashlib
from dataclasses import dataclass, field, fields

import numpy as np

from irbf_core import IRBFParams, mesh_hash  # noqa: F401  (sessions name meshes by it)


@dataclass
class EditorHandle:
    """A handle as the editor keeps it.

    Attributes
    ----------
    vertices : (k,) int64 array
        Rest vertex ids of its region.
    center : (3,) float64 array
        Rest position of its gizmo (the region's centroid); the pivot of its rotations.
    transform : (4, 4) float64 array
        Target of a region vertex p is ``transform @ [p, 1]``.
    anchor : bool
        An anchor holds its vertices where its transform puts them, where they were when it
        was pinned, and has no gizmo.
    name : str
    uid : int
        Stable identity (keys and mirror links refer to it; indices change on delete).
    mirror : int or None
        uid of the handle it mirrors (both directions are linked).
    """

    vertices: np.ndarray
    center: np.ndarray
    transform: np.ndarray = field(default_factory=lambda: np.eye(4))
    anchor: bool = False
    name: str = ""
    uid: int = 0
    mirror: int | None = None

    def gizmo_matrix(self):
        """World matrix (4, 4) of the gizmo: the handle's transform applied to its rest frame."""
        G0 = np.eye(4)
        G0[:3, 3] = self.center
        return self.transform @ G0

    def transform_from_gizmo(self, G):
        """The handle transform (4, 4) whose gizmo is at world matrix ``G``."""
        G0inv = np.eye(4)
        G0inv[:3, 3] = -self.center
        return np.asarray(G, dtype=np.float64) @ G0inv


@dataclass
class Key:
    """The handle transforms at one time of the animation.

    Attributes
    ----------
    time : float
        Seconds.
    transforms : dict of int -> (4, 4) float64 array
        Handle uid to its transform at this time.
    """

    time: float
    transforms: dict


@dataclass
class Document:
    """Everything a session stores; the unit of undo.

    Attributes
    ----------
    params : IRBFParams
    handles : list of EditorHandle
    sphere_scales : (nb, 3) float64 array or None
        Per-axis scale of each sphere's prescribed transform (None until the spheres exist).
    selected_handle : int
        Index into ``handles`` or -1.
    keys : list of Key
        Sorted by time.
    time : float
        Current time of the timeline (seconds).
    poses : dict of str -> list of EditorHandle
        The pose library: named copies of the handles.
    symmetry : (4,) float64 array or None
        Mirror plane ``(n_x, n_y, n_z, d)``: the points with ``n . x = d``, ``|n| = 1``.
    mirror_posing : bool
        Moving a mirrored handle moves its partner by the reflected transform.
    density : (n,) float64 array or None
        Painted per-vertex centre density (1 is neutral) for adaptive sampling.
    fps : float
        Frames per second of the timeline (stepping, playback, export).
    next_uid : int
    attachments : list of str
        Paths of the meshes and clouds that ride along with the shape.
    """

    params: IRBFParams = field(default_factory=IRBFParams)
    handles: list = field(default_factory=list)
    sphere_scales: np.ndarray | None = None
    selected_handle: int = -1
    keys: list = field(default_factory=list)
    time: float = 0.0
    poses: dict = field(default_factory=dict)
    symmetry: np.ndarray | None = None
    mirror_posing: bool = False
    density: np.ndarray | None = None
    fps: float = 30.0
    next_uid: int = 1
    attachments: list = field(default_factory=list)

    def copy(self):
        return copy.deepcopy(self)

    def handle_index(self, uid):
        """Index of the handle with ``uid``, or -1."""
        for k, h in enumerate(self.handles):
            if h.uid == uid:
                return k
        return -1


def _equal(a, b):
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        if a is None or b is None:
            return a is None and b is None
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and bool(np.array_equal(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_equal(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_equal(x, y) for x, y in zip(a, b))
    if hasattr(a, "__dataclass_fields__") and type(a) is type(b):
        return all(_equal(getattr(a, f.name), getattr(b, f.name)) for f in fields(a))
    return a == b


def documents_equal(a, b):
    """True when two documents (or parts of them) are exactly equal, arrays bit for bit."""
    return _equal(a, b)


def precompute_key(params, density=None):
    """What a precomputation depends on besides the mesh: a hashable tuple of the
    precomputation parameters (and the density when sampling is adaptive)."""
    values = tuple(getattr(params, k) for k in IRBFParams.PRECOMPUTE_KEYS)
    dens = None
    if params.sampling == "adaptive" and density is not None:
        dens = hashlib.sha256(np.ascontiguousarray(density, dtype=np.float64).tobytes()).hexdigest()
    return values + (dens,)
