"""Spatial queries on a triangle surface: winding numbers, nearest points, first ray hits.

libigl's one-shot functions build a tree for every call: 0.15-0.25 s on the armadillo's 86k
triangles, and a grid method's precomputation asks the same surface two dozen times. Inside
:func:`shared_trees` each surface's trees are built once and kept until the block ends (the
precomputation opens one); outside it every call builds its own, so nothing is held longer
than the work that needs it. The answers are the same either way, to the bit
(``tests/test_surface_queries.py``).
"""
from __future__ import annotations

import hashlib
import threading
from contextlib import contextmanager
from functools import cached_property

import numpy as np

_scope = threading.local()


class _SurfaceTrees:
    """The trees of one surface, each built on first use."""

    def __init__(self, V, F):
        self.V, self.F = V, F

    @cached_property
    def aabb(self):
        import igl

        tree = igl.AABB()
        tree.init(self.V, self.F)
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
    return trees.aabb.squared_distance(trees.V, trees.F, Q)


def first_hits(V, F, origins, directions):
    """The first triangle (k,) (-1 for none) each ray ``origins + t directions`` (k, 3) hits at
    t >= 0, and its t (k,)."""
    trees = surface_trees(V, F)
    origins = np.ascontiguousarray(origins, dtype=np.float64).reshape(-1, 3)
    directions = np.ascontiguousarray(directions, dtype=np.float64).reshape(-1, 3)
    if origins.shape[0] == 0:
        return np.zeros(0, np.int64), np.zeros(0)
    face, t, _ = trees.aabb.intersect_ray_first(trees.V, trees.F, origins, directions)
    return face, t
