"""Spatial queries on a triangle surface: winding numbers, nearest points, first ray hits.

libigl's one-shot functions build a tree for every call: 0.15-0.25 s on the armadillo's 86k
triangles, and a grid method's precomputation asks the same surface two dozen times. Inside
:func:`shared_trees` each surface's trees are built once and kept until the block ends (the
precomputation opens one, and so do each evaluation of a grid distance and the basis); outside
it every call builds its own, so nothing is held longer than the work that needs it. The
answers are the same either way, to the bit (``tests/test_surface_queries.py``).
"""
from __future__ import annotations

import hashlib
import threading
from contextlib import contextmanager
from dataclasses import dataclass
from functools import cached_property

import numpy as np

_scope = threading.local()


class _SurfaceTrees:
    """The trees of one surface, each built on first use."""

    def __init__(self, V, F):
        self.V, self.F = V, F
        self.lattices = {}  # resolution -> WindingLattice (:func:`shared_winding_lattice`)

    @cached_property
    def scale(self):
        """The power of two nearest to taking the median edge to length 1: the AABB tree holds
        the surface scaled by it (see :func:`first_hits`); scaling by a power of two is exact,
        so nearest points and distances come back to the bit."""
        if self.F.shape[0] == 0:
            return 1.0
        edge = float(np.median(np.linalg.norm(self.V[self.F[:, 1]] - self.V[self.F[:, 0]], axis=1)))
        return float(2.0 ** np.round(-np.log2(edge))) if edge > 0 else 1.0

    @cached_property
    def V_scaled(self):
        return np.ascontiguousarray(self.V * self.scale)

    @cached_property
    def aabb(self):
        """libigl's AABB tree of the surface scaled by :attr:`scale`."""
        import igl

        tree = igl.AABB()
        tree.init(self.V_scaled, self.F)
        return tree

    @cached_property
    def winding(self):
        import igl

        tree = igl.FastWindingNumberBVH()
        tree.init(self.V, self.F)
        return tree


@contextmanager
def shared_trees():
    """Within this block, the trees built for a surface serve every later query on the same
    vertices and faces (same values, compared by a digest). Nested blocks share the outer one.
    The cache is per thread."""
    if getattr(_scope, "trees", None) is not None:
        yield
        return
    _scope.trees = {}
    try:
        yield
    finally:
        _scope.trees = None


def surface_trees(V, F):
    """The :class:`_SurfaceTrees` of (V, F): from the open :func:`shared_trees` block, or new."""
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    cache = getattr(_scope, "trees", None)
    if cache is None:
        return _SurfaceTrees(V, F)
    digest = hashlib.blake2b(digest_size=16)
    for a in (V, F):
        digest.update(str(a.shape).encode())
        digest.update(memoryview(a).cast("B"))
    key = digest.hexdigest()
    if key not in cache:
        cache[key] = _SurfaceTrees(V, F)
    return cache[key]


def winding_numbers(V, F, Q):
    """Generalised winding numbers (q,) of points Q (q, 3) with respect to (V, F) (libigl's
    fast winding numbers, expansion order 2, accuracy 2)."""
    Q = np.ascontiguousarray(Q, dtype=np.float64).reshape(-1, 3)
    if Q.shape[0] == 0:
        return np.zeros(0)
    return surface_trees(V, F).winding.winding_number(Q)


def nearest_points(V, F, Q):
    """Squared distances (q,), faces (q,) and nearest surface points (q, 3) of points Q (q, 3)."""
    trees = surface_trees(V, F)
    Q = np.ascontiguousarray(Q, dtype=np.float64).reshape(-1, 3)
    if Q.shape[0] == 0:
        return np.zeros(0), np.zeros(0, np.int64), np.zeros((0, 3))
    d2, face, q = trees.aabb.squared_distance(trees.V_scaled, trees.F, Q * trees.scale)
    return d2 / trees.scale ** 2, face, q / trees.scale


def first_hits(V, F, origins, directions):
    """The first triangle (k,) (-1 for none) each ray ``origins + t directions`` (k, 3) hits at
    t >= 0, and its t (k,); a zero direction hits nothing.

    libigl's ray-triangle test rejects a hit when ``dir . (e1 x e2)`` is below an absolute
    1e-6 (its parallel-ray guard), so it misses triangles that a short ray crosses, or any ray
    on a finely meshed small surface: a segment of a voxel across a slot's face went through
    (libigl/libigl#2408). The rays are cast with unit directions against the surface scaled
    by the power of two that takes its median edge nearest to 1 (:attr:`_SurfaceTrees.scale`),
    where that guard only drops rays within about 1e-6 of a triangle's plane; ``t`` is given
    back for the directions passed.
    """
    trees = surface_trees(V, F)
    origins = np.ascontiguousarray(origins, dtype=np.float64).reshape(-1, 3)
    directions = np.ascontiguousarray(directions, dtype=np.float64).reshape(-1, 3)
    if origins.shape[0] == 0:
        return np.zeros(0, np.int64), np.zeros(0)
    length = np.linalg.norm(directions, axis=1)
    moving = length > 0
    unit = np.divide(directions, length[:, None], out=np.zeros_like(directions),
                     where=moving[:, None])
    scale = trees.scale
    face, t, _ = trees.aabb.intersect_ray_first(trees.V_scaled, trees.F,
                                                np.ascontiguousarray(origins * scale), unit)
    face = np.where(moving, face, -1)
    t = np.where(face >= 0, t / (scale * np.where(moving, length, 1.0)), np.nan)
    return face, t


@dataclass
class WindingLattice:
    """Winding numbers and clearances at the nodes of a lattice around a closed surface
    (:func:`winding_lattice_precompute`).

    Attributes
    ----------
    origin : (3,) float64 array
        The first node.
    spacing : float
    winding : (nx, ny, nz) float64 array
        Generalised winding number at every node.
    clearance : (nx, ny, nz) float64 array
        Distance from every node to the surface.
    """

    origin: np.ndarray
    spacing: float
    winding: np.ndarray
    clearance: np.ndarray


def winding_lattice_precompute(V, F, resolution=48):
    """A :class:`WindingLattice` of ``resolution`` nodes along the longest side of the box of
    (V, F), one more node of margin each side. Its winding numbers stand for those of any
    point nearer a node than the node's clearance only if (V, F) is closed (the winding
    number of a closed surface is constant off it)."""
    V = np.ascontiguousarray(V, dtype=np.float64)
    lo, hi = V.min(axis=0), V.max(axis=0)
    spacing = max(float(np.max(hi - lo)) / max(int(resolution) - 1, 1), 1e-12)
    origin = lo - spacing
    shape = np.ceil((hi - lo) / spacing).astype(np.int64) + 3
    axes = [origin[i] + spacing * np.arange(shape[i]) for i in range(3)]
    nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    d2, _, _ = nearest_points(V, F, nodes)
    return WindingLattice(origin=origin, spacing=spacing,
                          winding=winding_numbers(V, F, nodes).reshape(tuple(shape)),
                          clearance=np.sqrt(d2).reshape(tuple(shape)))


def shared_winding_lattice(V, F, resolution=48):
    """:func:`winding_lattice_precompute` of (V, F), built once per :func:`shared_trees` block
    (MVC asks it for the visibility graph and again for the centres)."""
    trees = surface_trees(V, F)
    if resolution not in trees.lattices:
        trees.lattices[resolution] = winding_lattice_precompute(trees.V, trees.F, resolution)
    return trees.lattices[resolution]


def lattice_winding_numbers(lattice, V, F, Q):
    """Winding numbers (q,) of points Q (q, 3) with respect to the closed surface (V, F) of
    ``lattice`` (:class:`WindingLattice`): a point strictly inside the empty ball of its
    nearest node (radius the node's clearance) takes the node's value, which a closed surface's
    winding number shares across the ball; the others are computed (:func:`winding_numbers`).
    Deep inside a shape most points are near enough a node: at six points along every segment
    between two vertices of MVC's reduced boundary, 55% on the tuning fork's thin prongs, 79-80%
    on cheburashka and the armadillo, 94% in a ball (48 nodes a side)."""
    Q = np.ascontiguousarray(Q, dtype=np.float64).reshape(-1, 3)
    shape = np.array(lattice.winding.shape)
    ijk = np.clip(np.rint((Q - lattice.origin) / lattice.spacing).astype(np.int64), 0, shape - 1)
    offset = np.linalg.norm(Q - (lattice.origin + lattice.spacing * ijk), axis=1)
    flat = np.ravel_multi_index(tuple(ijk.T), tuple(shape))
    known = offset < 0.999 * lattice.clearance.reshape(-1)[flat]
    out = np.empty(Q.shape[0])
    out[known] = lattice.winding.reshape(-1)[flat[known]]
    out[~known] = winding_numbers(V, F, Q[~known])
    return out
