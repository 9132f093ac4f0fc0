"""Vertex rows of a grid distance, repaired where they cannot be a distance.

A grid method samples its field at the vertices, on the surface, where the voxels' cells
straddle inside and outside; on thin shells and at slits a vertex can take values a voxel or
more off its neighbours'. Such a jump is not noise a user ever sees in a volume ratio, but the
kernel turns it into a single stretched edge (the corpus's spots and streaks,
docs/benchmarks.md).

An interior distance is 1-Lipschitz along a mesh edge (the edge's chord lies in the closed
shape), and so is the straight distance; their difference, the *detour*, changes by at most 2
edge lengths along an edge. Rows that break that bound by :data:`LIPSCHITZ_SLACK` are no
distance: those vertices, and :data:`REPAIR_RINGS` rings around them, take a screened smoothing
of their detours (time ``(REPAIR_SPACINGS * voxel)^2 / 2``, every other vertex fixed). Rows
that keep the bound are left exactly as they are, and so are the rows near a slit barrier
(:func:`near_slits`): there the grid's sharp change is what keeps touching parts apart.

An open surface has no inside to step into, so its rows are all sampled on the sheet, where
every cell straddles it: there every row is smoothed. A closed surface's rows are sampled a
little inside (``surface_inset``), and smoothing them all would blur the sharp changes that
keep touching parts apart (docs/distances.md).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from ..topology import unique_edges

#: The detour of a distance changes by at most 2 edge lengths along an edge; a row that
#: changes by more than this many is repaired (1.5x the bound: grid rows are a voxel off).
LIPSCHITZ_SLACK = 3.0
#: Rings of neighbours around a vertex that breaks the bound that are repaired with it.
REPAIR_RINGS = 3
#: Smoothing length of the repair, in voxel spacings.
REPAIR_SPACINGS = 2.0
#: Vertices within this many voxels of a slit barrier keep their rows as sampled.
SLIT_KEEP = 1
#: Edges per chunk when the rows' jumps are measured (bounds the (chunk, m) temporaries).
EDGE_CHUNK = 32768


@dataclass
class RowRepair:
    """What :func:`repair_vertex_rows` did.

    Attributes
    ----------
    repaired : (n,) bool array
        The vertices whose rows were smoothed.
    breaking : (n,) bool array
        The vertices on an edge that breaks the bound (a subset of ``repaired``).
    """

    repaired: np.ndarray
    breaking: np.ndarray


def cotangent_laplacian(V, F):
    """The cotangent Laplacian with negative weights clipped to zero (an M-matrix, so that
    smoothing never overshoots) and the barycentric vertex areas.

    Parameters
    ----------
    V : (n, 3) float64 array
    F : (f, 3) int64 array

    Returns
    -------
    L : (n, n) scipy.sparse.csr_matrix
        Positive semidefinite: ``sum_ij w_ij (x_i - x_j)^2 / 2 = x^T L x``.
    area : (n,) float64 array
        A third of the area of the triangles around each vertex, at least 1e-12 of the mean.
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    n = V.shape[0]
    rows, cols, weights = [], [], []
    for k in range(3):  # the angle at corner k weighs the opposite edge
        o, i, j = F[:, k], F[:, (k + 1) % 3], F[:, (k + 2) % 3]
        a, b = V[i] - V[o], V[j] - V[o]
        cross = np.linalg.norm(np.cross(a, b), axis=1)
        cot = np.einsum("ij,ij->i", a, b) / np.maximum(cross, 1e-300)
        w = np.clip(0.5 * cot, 0.0, 1e6)  # a degenerate triangle weighs its edge, not infinity
        rows += [i, j]
        cols += [j, i]
        weights += [w, w]
    W = sp.csr_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n, n))
    L = (sp.diags(np.asarray(W.sum(axis=1)).ravel()) - W).tocsr()
    double_area = np.linalg.norm(np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]), axis=1)
    area = np.bincount(F.reshape(-1), weights=np.repeat(double_area / 6.0, 3), minlength=n)
    return L, np.maximum(area, 1e-12 * max(float(area.mean()), 1e-300))


def lipschitz_breaks(V, edges, detours, slack=LIPSCHITZ_SLACK, unreachable=np.inf):
    """(n,) bool: the vertices on an edge along which some column of ``detours`` (n, m)
    changes by more than ``slack`` edge lengths (columns where either end is at or above
    ``unreachable``, a centre that cannot reach it, do not count)."""
    lengths = np.linalg.norm(V[edges[:, 0]] - V[edges[:, 1]], axis=1)
    bad = np.zeros(edges.shape[0], dtype=bool)
    for s in range(0, edges.shape[0], EDGE_CHUNK):
        e = edges[s:s + EDGE_CHUNK]
        a, b = detours[e[:, 0]], detours[e[:, 1]]
        jump = np.max(np.where((a < unreachable) & (b < unreachable), np.abs(a - b), 0.0), axis=1)
        bad[s:s + EDGE_CHUNK] = jump > slack * np.maximum(lengths[s:s + EDGE_CHUNK], 1e-12)
    out = np.zeros(V.shape[0], dtype=bool)
    out[edges[bad].reshape(-1)] = True
    return out


def grow_rings(mask, edges, rings):
    """``mask`` (n,) bool grown by ``rings`` rings of edge neighbours."""
    mask = mask.copy()
    for _ in range(int(rings)):
        grown = mask.copy()
        grown[edges[mask[edges[:, 0]], 1]] = True
        grown[edges[mask[edges[:, 1]], 0]] = True
        mask = grown
    return mask


def near_slits(domain, points, voxels=SLIT_KEEP):
    """(n,) bool: the points within ``voxels`` voxels of a slit barrier of ``domain`` (inside
    voxels that are not usable, :func:`~irbf_core.distances.grid.slit_barriers`)."""
    from scipy import ndimage

    g = domain.grid
    barrier = g.inside & ~domain.usable
    if not barrier.any():
        return np.zeros(len(points), dtype=bool)
    near = ndimage.binary_dilation(barrier, iterations=int(voxels))
    ijk = np.rint((np.asarray(points, dtype=np.float64) - g.origin) / g.spacing).astype(np.int64)
    ijk = np.clip(ijk, 0, np.array(g.shape) - 1)
    return near[tuple(ijk.T)]


def repair_vertex_rows(V, F, detours, spacing, everywhere=False, keep=None, unreachable=np.inf,
                       slack=LIPSCHITZ_SLACK, rings=REPAIR_RINGS, spacings=REPAIR_SPACINGS):
    """Smooth the detours of the vertices whose rows break the Lipschitz bound (see the
    module docstring), or of every vertex, in place.

    Parameters
    ----------
    V : (n, 3) float64 array
        Vertices (unit frame).
    F : (f, 3) int64 array
    detours : (n, m) float array
        ``d(v, c_j) - |v - c_j|`` per vertex and centre; repaired rows are overwritten (kept
        non-negative, as detours are).
    spacing : float
        The grid's voxel size.
    everywhere : bool
        Smooth every row: an open surface, whose rows are all sampled on the sheet itself.
    keep : (n,) bool array or None
        Rows kept as sampled whatever they do (:func:`near_slits`: a slit's sharp change is
        the grid keeping two parts apart, not a sampling error).
    unreachable : float
        Detours at or above it mark a centre that cannot reach the vertex (another part):
        they stay as they are and weigh nothing in their neighbours' smoothing (normalised
        smoothing: ``S(w x) / S(w)`` with ``w`` 1 where reached).

    Returns
    -------
    RowRepair
    """
    V = np.asarray(V, dtype=np.float64)
    edges = unique_edges(F)
    breaking = lipschitz_breaks(V, edges, detours, slack, unreachable)
    repaired = np.ones_like(breaking) if everywhere else grow_rings(breaking, edges, rings)
    if keep is not None:
        repaired &= ~np.asarray(keep, dtype=bool)
    if repaired.any():
        L, area = cotangent_laplacian(V, F)
        t = 0.5 * (spacings * spacing) ** 2
        inner, fixed = np.flatnonzero(repaired), np.flatnonzero(~repaired)
        L_inner = L[inner]
        A = (sp.diags(area[inner]) + t * L_inner[:, inner]).tocsc()
        reached = detours < unreachable
        lu = sla.splu(A)

        def smooth(X):
            return lu.solve(area[inner, None] * X[inner] - t * (L_inner[:, fixed] @ X[fixed]))

        smoothed = smooth(np.where(reached, detours, 0.0))
        weight = np.ones_like(smoothed)  # S(w) is 1 in a column every vertex is reached in
        split = np.flatnonzero(~reached.all(axis=0))
        weight[:, split] = smooth(reached[:, split].astype(np.float64))
        ok = reached[inner] & (weight > 1e-3)
        value = np.maximum(smoothed / np.where(ok, weight, 1.0), 0.0)
        detours[inner] = np.where(ok, value, detours[inner])
    return RowRepair(repaired=repaired, breaking=breaking)
