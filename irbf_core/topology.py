"""The connectivity of a triangle mesh: its edges, its boundary, its connected parts."""
from __future__ import annotations

import numpy as np


def unique_edges(F):
    """Undirected edges (e, 2) int64 of a triangle mesh, each once, sorted by (i, j)."""
    F = np.asarray(F, dtype=np.int64)
    E = np.sort(np.vstack([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    return np.unique(E, axis=0)


def boundary_edges(F):
    """Edges (b, 2) int64 used by exactly one triangle (libigl's ``boundary_facets``); none
    for a closed surface."""
    import igl

    F = np.ascontiguousarray(F, dtype=np.int64)
    if F.shape[0] == 0:
        return np.zeros((0, 2), dtype=np.int64)
    return np.asarray(igl.boundary_facets(F)[0], dtype=np.int64).reshape(-1, 2)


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
    edges = np.concatenate([F[:, [i, (i + 1) % k]] for i in range(k)]) if k else np.zeros((0, 2), np.int64)
    A = scipy.sparse.coo_matrix((np.ones(edges.shape[0]), (edges[:, 0], edges[:, 1])), shape=(n, n))
    return scipy.sparse.csgraph.connected_components(A, directed=False)[1]
