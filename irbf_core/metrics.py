"""Quality measures of a deformation."""
from __future__ import annotations

import numba
import numpy as np

from .topology import boundary_edge_count, unique_edges  # noqa: F401  (the report's measures)


def signed_volume(V, F):
    """Enclosed volume of a triangle mesh by the divergence theorem (sign from orientation)."""
    V = np.asarray(V, dtype=np.float64)
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def volume_ratio(V_rest, V_posed, F):
    """Volume of the posed mesh over the rest volume (1 is perfect preservation)."""
    return signed_volume(V_posed, F) / signed_volume(V_rest, F)


def bounding_box_diagonal(V):
    V = np.asarray(V, dtype=np.float64)
    return float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))


def max_constraint_error(V_rest, V_posed, handles):
    """Largest distance between a handle vertex and its target, over the bounding-box diagonal."""
    worst = 0.0
    for h in handles:
        err = np.linalg.norm(np.asarray(V_posed)[h.vertices] - h.targets(V_rest), axis=1)
        worst = max(worst, float(err.max()))
    return worst / bounding_box_diagonal(V_rest)


def edge_stretch(V_rest, V_posed, edges):
    """Stretch of every edge, ``max(|e'| / |e|, |e| / |e'|)`` (1 when the length is kept).

    Parameters
    ----------
    V_rest, V_posed : (n, 3) float arrays
    edges : (e, 2) int array, e.g. from :func:`unique_edges`

    Returns
    -------
    (e,) float64 array
        Edges of zero rest length give 1.
    """
    V_rest = np.asarray(V_rest, dtype=np.float64)
    V_posed = np.asarray(V_posed, dtype=np.float64)
    a = np.linalg.norm(V_rest[edges[:, 0]] - V_rest[edges[:, 1]], axis=1)
    b = np.linalg.norm(V_posed[edges[:, 0]] - V_posed[edges[:, 1]], axis=1)
    ok = a > 0
    out = np.ones(edges.shape[0])
    out[ok] = np.maximum(b[ok] / a[ok], a[ok] / np.maximum(b[ok], 1e-300))
    return out


def stretch_summary(V_rest, V_posed, F):
    """``{"max_edge_stretch", "p999_edge_stretch"}`` of a posed mesh (the report's fields)."""
    s = edge_stretch(V_rest, V_posed, unique_edges(F))
    return {"max_edge_stretch": float(s.max()), "p999_edge_stretch": float(np.quantile(s, 0.999))}


class VertexStretch:
    """Per-vertex distortion for display: the largest stretch of the edges at each vertex.

    Built once per mesh (edges and their rest lengths); calling it on posed positions is one
    compiled pass over the edges, cheap enough for every frame of a drag (about 1 ms for the
    armadillo's 130k edges, where gathering and reducing them in numpy took 11-19 ms).

    Parameters
    ----------
    V_rest : (n, 3) float array
    F : (f, 3) int array or None
    edges : (e, 2) int array or None
        The edges to measure instead of the mesh's (a cloud's :func:`neighbour_edges`).
    """

    def __init__(self, V_rest, F, edges=None):
        self.V_rest = np.asarray(V_rest, dtype=np.float64)
        self.edges = np.ascontiguousarray(unique_edges(F) if edges is None else edges, dtype=np.int64)
        self.rest_lengths = np.linalg.norm(self.V_rest[self.edges[:, 0]] - self.V_rest[self.edges[:, 1]], axis=1)
        self.n = self.V_rest.shape[0]

    def __call__(self, V_posed):
        """(n,) float64: the largest stretch of each vertex's edges (1 for an isolated vertex),
        equal to :func:`edge_stretch`'s per edge."""
        P = np.asarray(V_posed)
        if P.dtype not in (np.float32, np.float64):
            P = P.astype(np.float64)
        out = np.ones(self.n)
        _vertex_stretch(self.edges, self.rest_lengths, np.ascontiguousarray(P), out)
        return out


@numba.njit(cache=True)
def _vertex_stretch(edges, rest, P, out):
    """``out[v] = max(out[v], stretch of every edge at v)``, the stretch as in
    :func:`edge_stretch` (an edge of zero rest length: 1)."""
    for e in range(edges.shape[0]):
        a = rest[e]
        if not a > 0:
            continue
        i, j = edges[e, 0], edges[e, 1]
        d0 = np.float64(P[i, 0]) - np.float64(P[j, 0])
        d1 = np.float64(P[i, 1]) - np.float64(P[j, 1])
        d2 = np.float64(P[i, 2]) - np.float64(P[j, 2])
        b = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        s = max(b / a, a / max(b, 1e-300))
        out[i] = max(out[i], s)  # branch-free: the edges meet vertices in no order a
        out[j] = max(out[j], s)  # predictor could follow


def neighbour_edges(P, k=8):
    """Edges (e, 2) from every point of ``P`` (n, 3) to its ``k`` nearest other points, each
    pair once; coincident points are skipped (their distance cannot stretch)."""
    from scipy.spatial import cKDTree

    P = np.asarray(P, dtype=np.float64)
    k = max(1, min(int(k), P.shape[0] - 1))
    dist, idx = cKDTree(P).query(P, k + 1)
    rows = np.repeat(np.arange(P.shape[0]), k)
    cols = idx[:, 1:].reshape(-1)
    keep = dist[:, 1:].reshape(-1) > 0
    pairs = np.sort(np.column_stack([rows[keep], cols[keep]]), axis=1)
    return np.unique(pairs, axis=0)


def neighbour_stretch(P_rest, P_posed, k=8):
    """Per point (n,) the largest stretch ``max(d'/d, d/d')`` of its distances to its ``k``
    nearest neighbours at rest (the measure of spikes in a posed cloud)."""
    return VertexStretch(P_rest, None, edges=neighbour_edges(P_rest, k))(P_posed)
