"""Handle regions on a point cloud: the graph of each point's nearest neighbours.

:class:`CloudGraph` answers what :class:`~irbf_core.regions.SurfaceGraph` answers (geodesic
discs, one-ring growth and shrinkage, distance fields) with shortest paths along the edges of
the symmetric k-nearest-neighbour graph instead of the mesh edges; so a click near a gap
between two parts takes one side only, as long as the gap is wider than the points' spacing.
A whole part cut at its narrowest cross-section (:func:`~irbf_core.regions.part_at`) needs
triangles and is not offered.
"""
from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.spatial import cKDTree

from .regions import SurfaceGraph, _min_duplicates, _weld

#: Neighbours per point in the graph.
GRAPH_NEIGHBOURS = 8


class CloudGraph(SurfaceGraph):
    """Shortest paths over the k-nearest-neighbour graph of points ``V`` (n, 3).

    Attributes are those of :class:`~irbf_core.regions.SurfaceGraph` (``faces`` is empty;
    ``node_area`` is each point's share of the surface, from its neighbour spacing).
    """

    def __init__(self, V, k=GRAPH_NEIGHBOURS):
        from .pointcloud import point_areas

        self.V = np.asarray(V, dtype=np.float64)
        self.F = np.zeros((0, 3), dtype=np.int64)
        self.n = self.V.shape[0]
        self.rep, self.n_nodes = _weld(self.V)
        P = np.zeros((self.n_nodes, 3))
        P[self.rep] = self.V
        self.P = P
        self.faces = np.zeros((0, 3), dtype=np.int64)
        k = max(1, min(int(k), self.n_nodes - 1))
        dist, idx = cKDTree(P).query(P, k + 1)
        rows = np.repeat(np.arange(self.n_nodes), k)
        cols = idx[:, 1:].reshape(-1)
        w = dist[:, 1:].reshape(-1)
        keep = rows != cols
        rows, cols, w = rows[keep], cols[keep], w[keep]
        self.edge_lengths = w
        W = _min_duplicates(np.r_[rows, cols], np.r_[cols, rows], np.r_[w, w], self.n_nodes)
        self._indptr = W.indptr.astype(np.int64)
        self._indices = W.indices.astype(np.int64)
        self._weights = W.data.astype(np.float64)
        A = W.copy()
        A.data[:] = 1.0
        self.adjacency = sparse.csr_matrix(A)
        self._dist = np.full(self.n_nodes, np.inf)
        self._known = np.zeros(self.n_nodes, dtype=np.bool_)
        self._tree = cKDTree(P)
        self._nf_faces = np.zeros(0, dtype=np.int64)
        self._nf_indptr = np.zeros(self.n_nodes + 1, dtype=np.int64)
        self.node_area = point_areas(P) if self.n_nodes > 1 else np.ones(self.n_nodes)
