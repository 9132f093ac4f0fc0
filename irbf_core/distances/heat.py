"""The heat method (Crane, Weischedel & Wardetzky 2013) on the voxel interior.

Built from our own grid operators rather than ``igl.heat_geodesics_*``, which returns wrongly
scaled distances on tetrahedral meshes in libigl 2.6.3 (max 125 on a capsule 2.8 long). Steps:
heat ``u`` from each centre for a short time ``t = (c h)^2``; the unit field ``X = -grad u /
|grad u|``; the distance ``phi`` solves ``L phi = div X``. Both linear systems are factored once
and solved for all centres at once.
"""
from __future__ import annotations

import numba
import numpy as np
import scipy.sparse as sp
from scipy.sparse import csgraph
from scipy.sparse.linalg import splu

from ..errors import IRBFError
from .grid import (UNREACHABLE, DetourDistance, compact_index, route_through_spheres, source_voxels)


def _axis_edges(domain):
    """Edges (i, j, axis) between 6-neighbour usable voxels, as compact usable indices."""
    usable = domain.usable
    ijk, order = compact_index(usable)
    I, J, A = [], [], []
    for axis in range(3):
        step = np.zeros(3, dtype=np.int64)
        step[axis] = 1
        nb = ijk + step
        ok = nb[:, axis] < usable.shape[axis]
        a, b = ijk[ok], nb[ok]
        j = order[tuple(b.T)]
        keep = j >= 0
        I.append(order[tuple(a[keep].T)])
        J.append(j[keep])
        A.append(np.full(int(keep.sum()), axis))
    return np.concatenate(I), np.concatenate(J), np.concatenate(A), ijk


#: Heat values below this fraction of their maximum are too small for a gradient direction.
UNDERFLOW = 1e-250


def _spd_factor(A):
    """LU of a symmetric positive definite sparse matrix with a symmetric fill-reducing order
    (3.5x faster than SuperLU's default on a 32k-voxel grid)."""
    return splu(sp.csc_matrix(A), permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                options=dict(SymmetricMode=True))


def _difference_operator(domain):
    """Edge difference operator D (E, n) of the usable voxels' 6-neighbour edges, ``(D u)_e =
    (u_j - u_i) / h``, with the edges' ends and axes and the voxel centres (n, 3)."""
    h = domain.grid.spacing
    I, J, A, ijk = _axis_edges(domain)
    E, n = I.size, ijk.shape[0]
    D = sp.csr_matrix((np.concatenate([-np.ones(E), np.ones(E)]) / h,
                       (np.concatenate([np.arange(E)] * 2), np.concatenate([I, J]))),
                      shape=(E, n))
    return D, I, J, A, domain.grid.voxel_centers(ijk)


def _axis_neighbours(n, I, J, A):
    """Per usable voxel and axis (n, 3, 2) int64: the voxel across its edge upwards along the
    axis (slot 0) and downwards (slot 1); -1 where there is none."""
    neighbours = np.full((n, 3, 2), -1, dtype=np.int64)
    neighbours[I, A, 0] = J
    neighbours[J, A, 1] = I
    return neighbours


@numba.njit(cache=True)
def _directions_kernel(u, neighbours, down, up, out):
    """``out`` (n, 3, k): per voxel and axis the mean of its edges' differences ``down u_i + up
    u_j`` along the axis (one-sided at the boundary), then the negated unit vector. The sums
    are those of the sparse products this replaces, in their order: the same values to the
    bit. Serial: 0.05 s on the armadillo's 17k voxels and 150 centres, and it compiles in a
    fifth of the time a parallel loop takes."""
    n, k = u.shape
    for v in range(n):
        for a in range(3):
            above, below = neighbours[v, a, 0], neighbours[v, a, 1]
            count = max(float((above >= 0) + (below >= 0)), 1.0)
            for j in range(k):
                g = 0.0
                if above >= 0:
                    g = g + (down * u[v, j] + up * u[above, j])
                if below >= 0:
                    g = g + (down * u[below, j] + up * u[v, j])
                out[v, a, j] = g / count
        for j in range(k):
            g0, g1, g2 = out[v, 0, j], out[v, 1, j], out[v, 2, j]
            # Scale before squaring: far from the source the gradient is ~1e-160, its square
            # underflows, and dividing by a zero norm gave "unit" vectors of length 1e134.
            largest = max(abs(g0), abs(g1), abs(g2))
            if largest > 0:
                g0, g1, g2 = g0 / largest, g1 / largest, g2 / largest
            norm = max(np.sqrt(g0 * g0 + g1 * g1 + g2 * g2), 1e-300)
            out[v, 0, j], out[v, 1, j], out[v, 2, j] = -g0 / norm, -g1 / norm, -g2 / norm


def _unit_directions(u, neighbours, spacing):
    """``-grad u / |grad u|`` per voxel (n, 3, k) from heat ``u`` (n, k): each axis component
    the mean of the voxel's edges along that axis (one-sided at the boundary), edge differences
    ``(u_j - u_i) / spacing`` (:func:`_axis_neighbours`). One compiled pass: the sparse
    difference and gather products it replaces took 1.2 s of the armadillo's heat distances
    in (E, k) and (3n, k) temporaries."""
    out = np.empty((u.shape[0], 3, u.shape[1]))
    _directions_kernel(u, neighbours, -1.0 / spacing, 1.0 / spacing, out)
    return out


def _directions_where_heat_underflows(X, u, delta, L, t, label, source_label, neighbours,
                                      spacing):
    """Replace, in place, the directions of ``X`` where the heat ``u`` underflowed.

    The heat decays by about 10x per voxel, so beyond ~250 voxels of path it underflows and its
    gradient has no direction (NaN distances on a 128 grid of the fork). There the direction
    comes from a solve with a 16x larger t, repeated while needed: a blunter, but defined,
    direction field far from the source. Only voxels the centre's heat can reach count:
    another connected piece never warms up.
    """
    n = u.shape[0]
    weak = (u < UNDERFLOW * u.max(axis=0, keepdims=True)) & (label[:, None] == source_label[None, :])
    scale = 1.0
    while weak.any() and scale < 16.0 ** 4:
        scale *= 16.0
        cols = np.flatnonzero(weak.any(axis=0))
        u_wide = _spd_factor(sp.identity(n, format="csc") + scale * t * L).solve(delta[:, cols])
        X_wide = _unit_directions(u_wide, neighbours, spacing)
        for k, j in enumerate(cols):
            X[weak[:, j], :, j] = X_wide[weak[:, j], :, k]
        weak[:, cols] &= u_wide < UNDERFLOW * u_wide.max(axis=0, keepdims=True)


@numba.njit(cache=True)
def _divergence_kernel(X, neighbours, down, up, out):
    """``out`` (n, k) = ``D^T flux`` with edge flux the mean of ``X`` (n, 3, k) along the edge's
    axis: per voxel its edges in the sparse product's order (axis by axis, the edge below
    before the edge above), so the same sums to the bit."""
    n, _, k = X.shape
    for v in range(n):
        for j in range(k):
            total = 0.0
            for a in range(3):
                below, above = neighbours[v, a, 1], neighbours[v, a, 0]
                if below >= 0:
                    total = total + up * (0.5 * (X[below, a, j] + X[v, a, j]))
                if above >= 0:
                    total = total + down * (0.5 * (X[v, a, j] + X[above, a, j]))
            out[v, j] = total


def _integrate_directions(X, L, neighbours, spacing, label):
    """Distances ``phi`` (n, k) solving ``L phi = div X``, up to a constant per piece."""
    # Divergence as the adjoint of D: edge flux = mean of X along the edge's axis.
    div = np.empty((X.shape[0], X.shape[2]), order="F")  # the solve's column order
    _divergence_kernel(X, neighbours, -1.0 / spacing, 1.0 / spacing, div)
    # L = D^T D is minus the Laplacian, D^T minus the divergence. L is singular on each
    # connected piece (constants): pin one voxel per piece, symmetrically.
    n = L.shape[0]
    _, pin = np.unique(label, return_index=True)
    keep = np.ones(n)
    keep[pin] = 0.0
    Kp = sp.diags(keep)
    L_pinned = Kp @ L @ Kp + sp.diags(1.0 - keep)
    div[pin] = 0.0
    return _spd_factor(L_pinned).solve(div)


def heat_grid_distances(domain, centers, time_factor=0.5, progress=None):
    """Heat-method distances from each centre to every usable voxel.

    Heat ``u`` from each centre's source voxels (:func:`source_voxels`, weighted by proximity)
    for a time ``t = (time_factor * spacing)^2``; the unit field ``X = -grad u / |grad u|``;
    the distance solves ``L phi = div X``, shifted so the source sits at its ball distance.
    Both linear systems are factored once and solved for all centres at once. Voxels of
    another connected piece get ``Euclidean + UNREACHABLE``.

    Parameters
    ----------
    domain : VoxelDomain
    centers : (m, 3) float64 array
    time_factor : float
    progress : callable or None

    Returns
    -------
    values : (m, nu) float32 array
        Distances at the usable voxels, in ``np.argwhere(domain.usable)`` order.
    sources : list of m int64 arrays
    """
    centers = np.asarray(centers, dtype=np.float64)
    D, I, J, A, P = _difference_operator(domain)
    n = P.shape[0]
    L = (D.T @ D).tocsc()
    if progress is not None:
        progress(0.05)
    t = (time_factor * domain.grid.spacing) ** 2
    heat = _spd_factor(sp.identity(n, format="csc") + t * L)
    radius, sources = source_voxels(domain, centers)
    m = centers.shape[0]
    delta = np.zeros((n, m))
    for j, c in enumerate(centers):
        near = sources[j]
        w = np.maximum(radius[j] - np.linalg.norm(P[near] - c, axis=1), 1e-12)
        delta[near, j] = w / w.sum()
    u = heat.solve(delta)
    if progress is not None:
        progress(0.4)
    neighbours = _axis_neighbours(n, I, J, A)
    X = _unit_directions(u, neighbours, domain.grid.spacing)
    pieces, label = csgraph.connected_components(L, directed=False)
    source_label = np.array([label[src[0]] for src in sources])
    _directions_where_heat_underflows(X, u, delta, L, t, label, source_label, neighbours,
                                      domain.grid.spacing)
    if progress is not None:
        progress(0.6)
    phi = _integrate_directions(X, L, neighbours, domain.grid.spacing, label)
    if progress is not None:
        progress(0.9)
    # Shift so each centre's own source region sits at its (small) ball distance.
    values = np.empty((m, n), dtype=np.float32)
    for j, c in enumerate(centers):
        near = sources[j]
        e = np.linalg.norm(P - c, axis=1)
        shift = np.mean(phi[near, j] - e[near])
        values[j] = np.where(label == source_label[j], np.maximum(phi[:, j] - shift, 0.0),
                             e + UNREACHABLE)
    return values, sources


class HeatDistance(DetourDistance):
    """Interior distance by the heat method on the usable voxels (:func:`heat_grid_distances`),
    stored as its detour over the straight line (:class:`DetourDistance`).

    Parameters
    ----------
    V, F : the surface in the unit frame.
    centers : (m, 3) float64 array
    grid : InteriorGrid
    progress : callable or None
    spheres : Spheres or None
        Paths through them reach parts thinner than a voxel.
    time_factor : float
        ``t = (time_factor * h)^2`` with h the voxel size; 0.5 by measurement against ground
        truth (docs/distances.md).
    domain : VoxelDomain or None
        The voxels to work on, made by :meth:`make_domain` when None (a cached one from
        :func:`irbf_core.precompute.precompute_domain`).
    """

    name = "heat"
    #: It runs on a grid of at most about this many inside voxels: its two sparse
    #: factorisations grow like n^2 on a 3D grid, and the heat distance is smooth.
    DOMAIN_VOXELS = 20000

    def __init__(self, V, F, centers, grid=None, progress=None, spheres=None, time_factor=0.5,
                 domain=None):
        if grid is None:
            raise IRBFError("heat needs the interior grid")
        self.centers = np.asarray(centers, dtype=np.float64)
        domain = self.make_domain(grid, V, F) if domain is None else domain
        values, sources = heat_grid_distances(domain, self.centers, time_factor, progress)
        if spheres is not None:
            self.routes = route_through_spheres(values, self.centers, domain, spheres, V, F)
        self._set_detour(domain, values, sources)
        if progress is not None:
            progress(1.0)
