"""The connectivity of a triangle mesh: its edges, its boundary, its connected parts."""
from __future__ import annotations

import numpy as np


def _directed_edges(F):
    """The directed edges (3 f, 2) int64 of the triangles: every (0, 1) edge, then every
    (1, 2), then every (2, 0)."""
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    return np.concatenate([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]])


def _edge_keys(E, n):
    """One int64 key per undirected edge of ``E`` (e, 2)."""
    lo, hi = np.minimum(E[:, 0], E[:, 1]), np.maximum(E[:, 0], E[:, 1])
    return lo * np.int64(n) + hi


def _run_starts(sorted_keys):
    """Where each run of equal values of ``sorted_keys`` (k,) starts, and k at the end: a sort
    and this take 0.6 s on the 15.7M edge keys of a 2.6M-vertex mesh, against 37 s for
    ``np.unique(axis=0)`` on rows and 14 s for ``np.unique`` of the keys."""
    return np.flatnonzero(np.concatenate([[True], sorted_keys[1:] != sorted_keys[:-1], [True]]))


def unique_edges(F):
    """Undirected edges (e, 2) int64 of a triangle mesh, each once, sorted by (i, j)."""
    E = _directed_edges(F)
    if E.shape[0] == 0:
        return np.zeros((0, 2), dtype=np.int64)
    n = int(E.max()) + 1
    keys = np.sort(_edge_keys(E, n))
    keys = keys[_run_starts(keys)[:-1]]
    return np.stack([keys // n, keys % n], axis=1)


def boundary_edges(F):
    """Edges (b, 2) int64 used by exactly one triangle, oriented as in that triangle: the set
    of libigl's ``boundary_facets``, in the order of :func:`_directed_edges`; none for a
    closed surface."""
    E = _directed_edges(F)
    if E.shape[0] == 0:
        return np.zeros((0, 2), dtype=np.int64)
    keys = _edge_keys(E, int(E.max()) + 1)
    order = np.argsort(keys)
    starts = _run_starts(keys[order])
    single = starts[:-1][np.diff(starts) == 1]
    return E[np.sort(order[single])]


def is_closed_and_oriented(F):
    """Whether every directed edge (a, b) of the triangles ``F`` (f, 3) has its reverse (b, a)
    as often: closed, with neighbouring triangles oriented alike, so that the winding number
    is constant off the surface. A flipped triangle or a hole fails it."""
    E = _directed_edges(F)
    if E.shape[0] == 0:
        return False
    n = np.int64(int(E.max()) + 1)
    return bool(np.array_equal(np.sort(E[:, 0] * n + E[:, 1]), np.sort(E[:, 1] * n + E[:, 0])))


def boundary_edge_count(F):
    """Number of edges used by exactly one triangle (0 for a closed surface)."""
    return int(boundary_edges(F).shape[0])


def connected_parts(n, F):
    """Label (n,) int of the connected part of every vertex of a mesh of ``n`` vertices through
    its faces ``F`` (f, k) (triangles, or any polygons of k corners); a vertex in no face is a
    part of its own."""
    import scipy.sparse
    import scipy.sparse.csgraph

    F = np.asarray(F, dtype=np.int64)
    k = F.shape[1] if F.ndim == 2 else 0
    # A path through each face's corners connects them: k - 1 of its k edges (a third fewer
    # entries for the sparse graph of a triangle mesh).
    edges = (np.concatenate([F[:, [i, i + 1]] for i in range(k - 1)]) if k > 1
             else np.zeros((0, 2), np.int64))
    A = scipy.sparse.coo_matrix((np.ones(edges.shape[0]), (edges[:, 0], edges[:, 1])), shape=(n, n))
    return scipy.sparse.csgraph.connected_components(A, directed=False)[1]
