"""Display on a proxy: the RBF part of the map and its Jacobian at a subset of the vertices.

For a mesh of a million vertices the dense basis (n x r, even in float32) is 450 MB that every
frame has to read: too slow for 30 frames per second and too large for a 2 GB budget. The RBF
part ``g(p) = sum_j phi_j(p) a_j`` is smooth at the kernel's scale ``h``, far coarser than the
vertex spacing, so every frame computes it, with its Jacobian ``J``, at ``n_p`` well spread
proxy vertices, and every vertex takes the first-order Taylor step from its nearest proxy::

    f(p) = A p + t + g(q) + J(q) (p - q)

The affine part stays exact. The added error is second order in the distance to the nearest
proxy. Measured on the loop-subdivided armadillo against linear moving least squares over 8
proxies: max 1.1e-4 against 2.0e-3 of the diagonal (``benchmarks/proxy_error.py`` prints it).
The nearest proxy is looked for on the same side of the surface (:func:`nearest_facing_proxy`):
across a thin gap between two parts ``g`` jumps, and the other side's proxy would glue them.

Only the display uses the proxy: constraint rows and saved meshes are evaluated exactly.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
import scipy.spatial

from .display import accumulate_rows_range
from .topology import connected_parts

#: Nearest proxies examined per vertex for one on the same side of the surface.
CANDIDATES = 16
#: A proxy is usable for a vertex when their normals make less than ~70 degrees ...
MIN_NORMAL_COSINE = 0.3
#: ... and neither lies more than ~17 degrees in front of the other's tangent plane.
MAX_AHEAD = 0.3
#: Step of the central differences giving the Jacobian rows, in the unit frame (diagonal 1):
#: far below the proxy spacing (~0.005 for 25k proxies) and far above float64 rounding.
JACOBIAN_STEP = 1e-3


@dataclass
class Proxy:
    """Proxy vertices and, for every vertex, its proxy and its offset from it.

    Attributes
    ----------
    ids : (n_p,) int64 array
        Vertex ids of the proxies, increasing.
    nearest : (n,) int32 array
        For every vertex, the row of ``ids`` of its proxy.
    offsets : (n, 3) float32 array
        ``p - q`` in the unit frame.
    """

    ids: np.ndarray
    nearest: np.ndarray
    offsets: np.ndarray

    def to_arrays(self):
        return {"proxy_ids": self.ids, "proxy_nearest": self.nearest, "proxy_offsets": self.offsets}

    @staticmethod
    def from_arrays(a):
        return Proxy(np.asarray(a["proxy_ids"]), np.asarray(a["proxy_nearest"]),
                     np.asarray(a["proxy_offsets"]))


def select_proxy(V, count):
    """About ``count`` vertex ids spread evenly over ``V`` (n, 3): one per cell of a cubic grid
    whose cell size is bisected until the number of occupied cells is within 10% of ``count``.

    Returns ``ids`` (n_p,) int64, increasing, ``n_p <= n``.
    """
    V = np.asarray(V, dtype=np.float64)
    if count >= V.shape[0]:
        return np.arange(V.shape[0])
    lo, extent = V.min(axis=0), float(np.ptp(V, axis=0).max()) + 1e-30
    small, large = extent * 1e-5, extent
    ids = np.arange(V.shape[0])
    for _ in range(60):
        cell = np.sqrt(small * large)
        cells = np.floor((V - lo) / cell).astype(np.int64)
        side = int(cells.max()) + 1
        keys = (cells[:, 0] * side + cells[:, 1]) * side + cells[:, 2]
        _, ids = np.unique(keys, return_index=True)
        if abs(ids.size - count) <= 0.1 * count:
            break
        if ids.size > count:
            small = cell
        else:
            large = cell
    return np.sort(ids)


def nearest_facing_proxy(V, normals, ids, parts=None, chunk=200_000):
    """For every vertex of ``V`` (n, 3) with unit ``normals`` (n, 3), the nearest proxy among
    ``ids`` on the same side of the surface.

    A proxy ``q`` of a vertex ``p`` is on the same side when their normals make less than ~70
    degrees and neither lies in front of the other (``(q - p) . n_p`` and ``(p - q) . n_q`` at
    most 0.3 of their distance): the facing side of a thin gap, or the other face at a sharp
    edge next to a gap, fails one of the two. A proxy of another connected part (``parts``,
    a label per vertex) never passes. When no candidate passes, the one that fails least is
    taken.

    A normal that is not finite counts as zero (it passes no test).

    Returns ``nearest`` (n,) int32, rows of ``ids``; a proxy is its own nearest.
    """
    V = np.ascontiguousarray(V, dtype=np.float64).reshape(-1, 3)
    # The compiled pass checks no bounds: the shapes are checked here.
    normals = np.ascontiguousarray(normals, dtype=np.float64)
    if normals.shape != V.shape:
        raise ValueError(f"normals of shape {normals.shape} for vertices of shape {V.shape}")
    normals = np.where(np.isfinite(normals).all(axis=1)[:, None], normals, 0.0)
    ids = np.asarray(ids, dtype=np.int64)
    if ids.size and (ids.min() < 0 or ids.max() >= V.shape[0]):
        raise ValueError(f"proxy ids outside 0..{V.shape[0] - 1}")
    labels = np.zeros(0, np.int64) if parts is None else np.ascontiguousarray(parts, dtype=np.int64)
    if parts is not None and labels.shape != (V.shape[0],):
        raise ValueError(f"{labels.shape} part labels for {V.shape[0]} vertices")
    tree = scipy.spatial.cKDTree(V[ids])
    k = min(CANDIDATES, ids.size)
    nearest = np.empty(V.shape[0], dtype=np.int32)
    for s in range(0, V.shape[0], chunk):
        dist, near = tree.query(V[s:s + chunk], k)
        _first_facing(V, normals, ids, labels, s, np.ascontiguousarray(dist.reshape(-1, k)),
                      np.ascontiguousarray(near.reshape(-1, k), dtype=np.int64), nearest)
    nearest[ids] = np.arange(ids.size, dtype=np.int32)
    return nearest


@numba.njit(cache=True, parallel=True)
def _first_facing(V, normals, ids, parts, start, dist, near, nearest):
    """For the vertices ``start + p`` of one chunk, the first of their candidate proxies
    ``near[p]`` (rows of ``ids``, at distances ``dist[p]``) that passes the same-side test of
    :func:`nearest_facing_proxy`, else the one that fails it least. The tests' sums are taken
    in numpy's order, so the choices are those of the same tests on (chunk, k, 3) arrays
    (``tests/test_proxy.py``), for finite normals."""
    for p in numba.prange(near.shape[0]):
        v = start + p
        n0, n1, n2 = normals[v, 0], normals[v, 1], normals[v, 2]
        best = 0
        least = np.inf
        chosen = -1
        for c in range(near.shape[1]):
            q = ids[near[p, c]]
            d0, d1, d2 = V[q, 0] - V[v, 0], V[q, 1] - V[v, 1], V[q, 2] - V[v, 2]
            m0, m1, m2 = normals[q, 0], normals[q, 1], normals[q, 2]
            length = max(dist[p, c], 1e-30)
            ahead_of_p = (d0 * n0 + d1 * n1 + d2 * n2) / length
            ahead_of_q = -(d0 * m0 + d1 * m1 + d2 * m2) / length
            cosine = m0 * n0 + m1 * n1 + m2 * n2
            failure = (max(MIN_NORMAL_COSINE - cosine, 0.0) + max(ahead_of_p - MAX_AHEAD, 0.0)
                       + max(ahead_of_q - MAX_AHEAD, 0.0))
            if parts.size and parts[q] != parts[v]:
                failure += 10.0
            if failure == 0.0:
                chosen = c
                break
            if failure < least:
                least = failure
                best = c
        nearest[v] = near[p, best if chosen < 0 else chosen]


def build_proxy(V, normals, count, F=None):
    """:class:`Proxy` of about ``count`` vertices of ``V`` (n, 3) with unit ``normals`` (n, 3).

    With the faces ``F`` every connected part gets at least one proxy of its own and its
    vertices only use their part's proxies: a small separate piece (a loose button on a
    scanned coat) would otherwise follow the nearest proxy of another part.
    """
    ids = select_proxy(V, count)
    parts = None
    if F is not None:
        parts = connected_parts(V.shape[0], F)
        missing = np.setdiff1d(np.arange(parts.max() + 1), parts[ids])
        if missing.size:
            first = np.full(parts.max() + 1, -1)
            first[parts[::-1]] = np.arange(V.shape[0])[::-1]  # lowest vertex id of each part
            ids = np.union1d(ids, first[missing])
    nearest = nearest_facing_proxy(V, normals, ids, parts)
    offsets = (V - V[ids[nearest]]).astype(np.float32)
    return Proxy(ids, nearest, offsets)


def jacobian_points(Q, step=JACOBIAN_STEP):
    """The points (6 n_p, 3) whose basis rows give the Jacobian rows of ``Q`` (n_p, 3) by
    central differences: ``Q + step e_i`` then ``Q - step e_i`` for i = x, y, z."""
    Q = np.asarray(Q, dtype=np.float64)
    return np.concatenate([Q + s * step * e for s in (1.0, -1.0) for e in np.eye(3)])


def proxy_rows(rows_at, Q, rows=None, step=JACOBIAN_STEP):
    """Basis rows (4 n_p, r) of the proxies ``Q`` (n_p, 3): their rows, then the rows'
    derivatives along x, y and z. ``rows_at(P)`` gives float64 rows (len(P), r); ``rows``
    are those of ``Q`` when the caller has them already."""
    n = Q.shape[0]
    R = rows_at(Q) if rows is None else rows
    S = rows_at(jacobian_points(Q, step))
    plus, minus = S[:3 * n], S[3 * n:]
    return np.concatenate([R, (plus - minus) / (2.0 * step)])


@numba.njit(cache=True, parallel=True)
def _proxy_values(a, rows_T, out):
    """``out`` (3, q) = ``(rows_T.T @ a).T`` for ``rows_T`` (r, q) float32, ``a`` (r, 3)
    float32.

    Blocks of columns on every core; within a block every loop runs along contiguous memory,
    so it vectorises (a (q, 3) output, strided by 3, measured 6x slower), and eight rows are
    summed per pass over the block (:func:`~irbf_core.display.accumulate_rows_range`): on a
    million vertices (103,788 columns, 135 rows) 18.7 -> 3.9-4.2 ms on two cores, 41 -> 6.6-6.7
    ms on one, against a pass per row (docs/changelog.md, 2026-12-18).
    """
    q = rows_T.shape[1]
    block = 4096
    for b in numba.prange((q + block - 1) // block):
        s, e = b * block, min(q, (b + 1) * block)
        out[:, s:e] = 0.0
        accumulate_rows_range(rows_T, a, out, s, e)


@numba.njit(cache=True, fastmath=True, parallel=True)
def _taylor_from_proxy(points, A, t, nearest, offsets, values, n_p, out):
    # Each proxy's twelve values (its value and its three derivatives, x y z each) gathered
    # into one row first: a vertex then reads one row instead of twelve places of ``values``.
    table = np.empty((n_p, 12), dtype=np.float32)
    for q in numba.prange(n_p):
        for j in range(4):
            for c in range(3):
                table[q, 3 * j + c] = values[c, j * n_p + q]
    for v in numba.prange(points.shape[0]):
        q = nearest[v]
        dx, dy, dz = offsets[v, 0], offsets[v, 1], offsets[v, 2]
        x, y, z = points[v, 0], points[v, 1], points[v, 2]
        for c in range(3):
            out[v, c] = (A[0, c] * x + A[1, c] * y + A[2, c] * z + t[c] + table[q, c]
                         + dx * table[q, 3 + c] + dy * table[q, 6 + c] + dz * table[q, 9 + c])


def display_positions(points, A, t, proxy, rows_T, a):
    """Per-frame positions (n, 3) float32 of every vertex.

    Parameters
    ----------
    points : (n, 3) float32 array
        Rest vertices in the unit frame.
    A : (3, 3), t : (3,)
        Affine part, ``p -> p @ A + t``.
    proxy : Proxy
    rows_T : (r, 4 n_p) float32 array
        :func:`proxy_rows`, transposed.
    a : (r, 3) array
        RBF coefficients (reduced) of the frame.

    Both passes are numba kernels without BLAS: OpenBLAS threads still spinning from the
    solve would halve the speed of a numba kernel next to them (measured 26 ms against 8 ms
    for the vertex pass on a million vertices). They use as many threads as numba is given;
    :meth:`irbf_core.Deformer.display_vertices` gives them every core, inside a frame too.
    """
    values = np.empty((3, rows_T.shape[1]), dtype=np.float32)
    _proxy_values(np.asarray(a, np.float32), rows_T, values)
    out = np.empty((points.shape[0], 3), dtype=np.float32)
    _taylor_from_proxy(points, np.asarray(A, np.float32), np.asarray(t, np.float32), proxy.nearest,
                       proxy.offsets, values, proxy.ids.size, out)
    return out
