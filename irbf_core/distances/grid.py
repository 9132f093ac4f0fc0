"""What the volume methods (FMM, Heat, MVC) share: the usable voxels, fields stored on them,
and sampling those fields at any point.

Thin gaps. Two parts of a shape that nearly touch (a slit thinner than a voxel) would be joined
by a grid whose neighbouring voxels sit on either side of the slit. A pair of neighbouring
inside voxels whose connecting segment leaves the shape (the winding number says "outside" at
one of its interior sample points) therefore marks both voxels as barriers: fronts and heat
cannot cross there. Away from slits this changes nothing, because an edge between two inside
voxels that leaves the shape only exists across a gap.
"""
from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from scipy import ndimage

from ..surface_queries import shared_trees
from ..volume import InteriorGrid, winding_number_inside, winding_number_inside_along
from .euclidean import pairwise_distances

#: Distance given to points a centre cannot reach (another part of the shape), in unit-frame
#: lengths added to the Euclidean distance: far beyond any path inside a unit-diagonal shape, yet
#: finite, so that a part without centres of its own still gets a well-defined normalised basis.
UNREACHABLE = 4.0

#: The 13 neighbour offsets of a 26-neighbourhood, one per opposite pair.
_HALF_NEIGHBOURS = np.array([(i, j, k) for i in (-1, 0, 1) for j in (-1, 0, 1) for k in (-1, 0, 1)
                             if (i, j, k) > (0, 0, 0)])


def compact_index(mask):
    """Voxel indices (k, 3) of ``mask`` in C order, and an int64 array of the mask's shape
    giving each of them its position in that order (-1 elsewhere): the map between a grid and
    the compact arrays stored on part of it."""
    ijk = np.argwhere(mask)
    index = np.full(mask.shape, -1, dtype=np.int64)
    index[tuple(ijk.T)] = np.arange(ijk.shape[0])
    return ijk, index


def _shift(a, offset, fill=False):
    """``out[x] = a[x + offset]`` with ``fill`` where ``x + offset`` leaves the array."""
    out = np.full_like(a, fill)
    src = tuple(slice(max(o, 0), a.shape[d] + min(o, 0)) for d, o in enumerate(offset))
    dst = tuple(slice(max(-o, 0), a.shape[d] + min(-o, 0)) for d, o in enumerate(offset))
    out[dst] = a[src]
    return out


def slit_barriers(grid: InteriorGrid, V, F, samples=3):
    """Inside voxels that have a neighbour across a gap of the shape (see the module doc).

    Parameters
    ----------
    grid : InteriorGrid
    V, F : the surface (unit frame).
    samples : int
        Interior points tested on each segment (at 1/4, 1/2, 3/4 for 3).

    Returns
    -------
    (nx, ny, nz) bool array
    """
    if grid.is_shell:
        return np.zeros_like(grid.inside)  # a shell has no inside/outside to test against
    inside = grid.inside
    # Only voxels near the surface can see a gap between them and a neighbour. The voxel depth
    # cannot tell: a slit thinner than a voxel holds no outside voxel, so its sides look deep.
    # The true distance to the surface can.
    from ..volume import unsigned_distance

    ijk_inside = np.argwhere(inside)
    reach = np.sqrt(3.0) * grid.spacing
    dist = unsigned_distance(V, F, grid.voxel_centers(ijk_inside), upper_bound=2.0 * reach)
    near = np.zeros_like(inside)
    near[tuple(ijk_inside[dist <= reach].T)] = True
    # On a closed surface a segment that leaves the shape meets the surface at some point p,
    # so the distances of its two ends to the surface add up to at most its length: only such
    # pairs are tested (distances capped at 2 reach only keep more pairs, never fewer). An open
    # surface's winding number also drops near its holes, away from any triangle: test all.
    from ..topology import boundary_edge_count

    closed = boundary_edge_count(F) == 0
    to_surface = np.full(inside.shape, np.inf)
    to_surface[tuple(ijk_inside.T)] = dist
    barrier = np.zeros_like(inside)
    ts = (np.arange(samples) + 1.0) / (samples + 1.0)
    starts, offsets = [], []
    for offset in _HALF_NEIGHBOURS:
        pair = near & _shift(inside, offset)
        if closed:
            length = grid.spacing * np.linalg.norm(offset)
            pair &= to_surface + _shift(to_surface, offset, np.inf) <= length * (1 + 1e-9)
        ijk = np.argwhere(pair)
        starts.append(ijk)
        offsets.append(np.broadcast_to(offset, ijk.shape))
    ijk, offset = np.concatenate(starts), np.concatenate(offsets)
    if ijk.size == 0:
        return barrier
    # One winding-number call for all 13 directions: each call builds its own tree.
    a = grid.voxel_centers(ijk)
    crosses = ~winding_number_inside_along(V, F, a, a + grid.spacing * offset, ts)
    hit, step = ijk[crosses], offset[crosses]
    barrier[tuple(hit.T)] = True
    barrier[tuple((hit + step).T)] = True
    return barrier


@dataclass
class VoxelDomain:
    """The voxels a volume method computes on, and the map to compact storage.

    Attributes
    ----------
    grid : InteriorGrid
    usable : (nx, ny, nz) bool array
        Inside and not a barrier.
    active : (nx, ny, nz) bool array
        ``usable`` dilated by two voxels: where fields are stored, so that points on the
        surface (between inside and outside voxel centres) interpolate from stored values.
    index : (nx, ny, nz) int64 array
        Position of each active voxel in the compact arrays, -1 elsewhere.
    active_ijk : (na, 3) int64 array
    nearest_usable : (na,) int64 array
        For each active voxel, the compact index of the nearest usable voxel.
    surface : (V, F) or None
        The surface (unit frame), for :meth:`sample` to tell the two sides of a slit apart.
    """

    grid: InteriorGrid
    usable: np.ndarray
    active: np.ndarray
    index: np.ndarray
    active_ijk: np.ndarray
    nearest_usable: np.ndarray
    surface: tuple = None

    @property
    def n_active(self):
        return self.active_ijk.shape[0]

    def to_arrays(self):
        """The domain as a dict of arrays (for the cache); the surface is not stored."""
        return {**self.grid.to_arrays(), "usable": self.usable,
                "active_ijk": self.active_ijk.astype(np.int32), "nearest_usable": self.nearest_usable}

    @staticmethod
    def from_arrays(arrays, surface=None):
        """Inverse of :meth:`to_arrays`; ``surface`` is the (V, F) the domain was made for."""
        grid = InteriorGrid.from_arrays(arrays)
        active_ijk = np.asarray(arrays["active_ijk"], dtype=np.int64)
        active = np.zeros(grid.shape, dtype=bool)
        active[tuple(active_ijk.T)] = True
        _, index = compact_index(active)
        return VoxelDomain(grid=grid, usable=np.asarray(arrays["usable"], dtype=bool),
                           active=active, index=index, active_ijk=active_ijk,
                           nearest_usable=np.asarray(arrays["nearest_usable"], dtype=np.int64),
                           surface=surface)

    def usable_mask_compact(self):
        """(na,) bool: which active voxels are usable."""
        return self.usable[tuple(self.active_ijk.T)]

    def active_centers(self):
        return self.grid.voxel_centers(self.active_ijk)

    def usable_centers(self):
        """Centres (nu, 3) of the usable voxels in compact usable order (``argwhere`` order),
        computed once."""
        if getattr(self, "_usable_centers", None) is None:
            self._usable_centers = self.grid.voxel_centers(np.argwhere(self.usable))
        return self._usable_centers

    def _active_tree(self):
        """KD-tree of the active voxel centres, built once (far-point fallback of sample)."""
        if getattr(self, "_tree", None) is None:
            from scipy.spatial import cKDTree

            self._tree = cKDTree(self.active_centers())
        return self._tree

    def fill_from_usable(self, values_usable):
        """Fields (k, na) on all active voxels from fields (k, nu) on the usable ones (in the
        order of ``np.argwhere(usable)``): every other active voxel, across a slit or outside,
        copies its nearest usable voxel, so a point in a gap belongs to its own side."""
        values_usable = np.atleast_2d(values_usable)
        usable = self.usable_mask_compact()
        full = np.empty((values_usable.shape[0], self.n_active), dtype=values_usable.dtype)
        full[:, usable] = values_usable
        full[:, ~usable] = full[:, self.nearest_usable[~usable]]
        return full

    def sample(self, fields, points, chunk=20000, grow=True):
        """Trilinear interpolation of compact fields at points.

        Near a slit a point's cell has voxels of both sides among its corners (the slit is
        thinner than a voxel, or a voxel sits in it and holds one side's values), and plain
        interpolation would mix the sides: a vertex on the facing side of one prong would take
        part of the other prong's distances. The fields are Lipschitz (distances, and
        embeddings of distances), so corners of one side differ by less than a few voxel
        spacings; where a cell at the surface has corners that differ by more, only the
        corners reached from the point by a segment inside the shape are interpolated.

        Parameters
        ----------
        fields : (k, na) float array
        points : (n, 3) float array
        grow : bool
            For points outside the active region: the value of the nearest active voxel plus
            the distance to it (distance fields) or just that value (``False``: coordinates).

        Returns
        -------
        (n, k) float64 array
        """
        g = self.grid
        points = np.asarray(points, dtype=np.float64)
        out = np.empty((points.shape[0], fields.shape[0]))
        shape = np.array(g.shape)
        corners = np.array([[(c >> 2) & 1, (c >> 1) & 1, c & 1] for c in range(8)])
        jump = 4.0 * g.spacing  # a detour's gradient is at most 2: 3.5 spacings over a cell
        fields_T = np.ascontiguousarray(fields.T)  # (na, k): a corner's values are contiguous
        for s in range(0, points.shape[0], chunk):
            P = points[s:s + chunk]
            u = (P - g.origin) / g.spacing
            base = np.floor(u).astype(np.int64)
            frac = u - base
            ijk = base[:, None, :] + corners[None]  # (p, 8, 3)
            w = np.prod(np.where(corners[None], frac[:, None, :], 1.0 - frac[:, None, :]), axis=2)
            valid = np.all((ijk >= 0) & (ijk < shape), axis=2)
            idx = np.full(valid.shape, -1, dtype=np.int64)
            idx[valid] = self.index[tuple(ijk[valid].T)]
            w = np.where(idx >= 0, w, 0.0)
            if self.surface is not None:
                # Cells whose corners are all usable lie on one side: usable voxels on the
                # two sides of a slit are never neighbours (those are barriers).
                edge = ~valid
                edge[valid] = ~self.usable[tuple(ijk[valid].T)]
                rows = np.flatnonzero(edge.any(axis=1))
                if rows.size:
                    spread = np.empty(rows.size)
                    _corner_spread(fields_T, np.ascontiguousarray(idx[rows]), spread)
                    rows = rows[spread > jump]
                blind = np.zeros(0, dtype=np.int64)
                if rows.size:
                    w[rows], none_seen = self._same_side_weights(P[rows], ijk[rows], w[rows])
                    blind = rows[none_seen]
                if blind.size:
                    # No corner of the cell on the point's side (a corner of a part where it
                    # meets a slit, every corner outside and filled from either side): the
                    # usable voxels near it that it reaches stand in.
                    near_idx, near_w, found = self._reachable_usable(P[blind])
                    blind_out = np.zeros((blind.size, fields.shape[0]))
                    _accumulate_corners(fields_T, near_idx, near_w, blind_out)
                    blind_out /= np.where(found, near_w.sum(axis=1), 1.0)[:, None]
                    blind, blind_out = blind[found], blind_out[found]
                    w[blind] = 0.0
            acc = np.zeros((P.shape[0], fields.shape[0]))
            _accumulate_corners(fields_T, idx, w, acc)
            wsum = w.sum(axis=1)
            missing = wsum < 1e-9
            out[s:s + chunk] = acc / np.where(missing, 1.0, wsum)[:, None]
            if self.surface is not None and blind.size:
                out[s + blind] = blind_out
                missing[blind] = False
            if missing.any():
                # Far outside: nearest active voxel plus the way there.
                dist, nearest = self._active_tree().query(P[missing])
                out[s:s + chunk][missing] = fields_T[nearest] + (dist[:, None] if grow else 0.0)
        return out

    def usable_density(self, points):
        """(n,) float: how much of the grid near each point is usable: the usable mask
        blurred by a Gaussian of one voxel, sampled trilinearly. About 1/2 at the surface of
        any part the grid resolves, near 0 in a part thinner than a voxel; smooth."""
        if getattr(self, "_density", None) is None:
            self._density = ndimage.gaussian_filter(self.usable.astype(np.float64), sigma=1.0)
        g = self.grid
        u = (np.asarray(points, dtype=np.float64).reshape(-1, 3) - g.origin) / g.spacing
        return ndimage.map_coordinates(self._density, u.T, order=1, mode="constant", cval=0.0)

    def usable_weight(self, points):
        """(n,) float: the trilinear weight of the usable corners of each point's cell, 0 in
        a part thinner than a voxel (no usable voxel near) and 1 deep inside; continuous."""
        g = self.grid
        u = (np.asarray(points, dtype=np.float64).reshape(-1, 3) - g.origin) / g.spacing
        base = np.floor(u).astype(np.int64)
        frac = u - base
        corners = np.array([[(c >> 2) & 1, (c >> 1) & 1, c & 1] for c in range(8)])
        ijk = base[:, None, :] + corners[None]
        w = np.prod(np.where(corners[None], frac[:, None, :], 1.0 - frac[:, None, :]), axis=2)
        valid = np.all((ijk >= 0) & (ijk < np.array(g.shape)), axis=2)
        hit = np.zeros(valid.shape, dtype=bool)
        hit[valid] = self.usable[tuple(ijk[valid].T)]
        return np.sum(w * hit, axis=1)

    def _same_side_weights(self, P, ijk, w, samples=(0.25, 0.5, 0.75)):
        """Corner weights (p, 8) of points ``P`` (p, 3) with the corners ``ijk`` (p, 8, 3) that
        a straight segment from the point cannot reach inside the shape set to zero; and (p,)
        bool, the points left with no corner (the caller looks further)."""
        valid = np.all((ijk >= 0) & (ijk < np.array(self.grid.shape)), axis=2)
        C = self.grid.voxel_centers(ijk.reshape(-1, 3)).reshape(-1, 8, 3)
        reach = np.zeros(valid.shape, dtype=bool)
        reach[valid] = self._reaches(np.broadcast_to(P[:, None, :], C.shape)[valid], C[valid], samples)
        kept = w * reach
        # A point on a voxel plane weighs only the corners on that plane; when those are not
        # on its side, the reachable corners of its cell stand in, nearest first.
        lost = kept.sum(axis=1) < 1e-9
        if lost.any():
            gap = np.linalg.norm(C[lost] - P[lost, None, :], axis=2)
            kept[lost] = reach[lost] / (gap + 1e-3 * self.grid.spacing)
        # A point with no corner on its side at all keeps them all; the caller looks further.
        lost = kept.sum(axis=1) < 1e-9
        kept[lost] = w[lost]
        return kept, lost

    def _reaches(self, P, C, samples=(0.25, 0.5, 0.75)):
        """(k,) bool: whether the segment from each point ``P`` (k, 3) to ``C`` (k, 3) stays
        strictly inside the shape: the winding number above 3/4 at ``samples`` of its length
        (a segment lying in the surface, between a vertex and a voxel centre on the same
        face, is no path), and a ray along it crossing no triangle (:func:`_clear_from`)."""
        V, F = self.surface
        reach = winding_number_inside_along(V, F, P, C, samples, threshold=0.75)
        reach[reach] = _clear_from(V, F, P[reach], C[reach])
        return reach

    def _reachable_usable(self, P, k=27, reach=3.0, samples=(0.25, 0.5, 0.75)):
        """The usable voxels within ``reach`` spacings of each point ``P`` (p, 3) that a
        segment from it reaches strictly inside the shape, for points none of whose cell
        corners it reaches.

        Returns
        -------
        idx : (p, k) int64 array
            Active compact indices of those voxels (-1 for none).
        w : (p, k) float64 array
            Inverse-distance weights (0 where ``idx`` is -1).
        found : (p,) bool array
            Whether any voxel was reached.
        """
        from scipy.spatial import cKDTree

        if getattr(self, "_usable_tree", None) is None:
            usable_ijk = np.argwhere(self.usable)
            self._usable_tree = (cKDTree(self.grid.voxel_centers(usable_ijk)),
                                 self.index[tuple(usable_ijk.T)])
        tree, active_of_usable = self._usable_tree
        k = min(k, tree.n)
        dist, nn = tree.query(P, k=k, distance_upper_bound=reach * self.grid.spacing)
        dist, nn = dist.reshape(P.shape[0], k), nn.reshape(P.shape[0], k)
        ok = np.isfinite(dist)
        pi, ci = np.nonzero(ok)
        seen = self._reaches(P[pi], tree.data[nn[pi, ci]], samples)
        idx = np.full((P.shape[0], k), -1, dtype=np.int64)
        w = np.zeros((P.shape[0], k))
        idx[pi[seen], ci[seen]] = active_of_usable[nn[pi[seen], ci[seen]]]
        w[pi[seen], ci[seen]] = 1.0 / (dist[pi[seen], ci[seen]] + 1e-3 * self.grid.spacing)
        return idx, w, w.sum(axis=1) > 0


def make_domain(grid: InteriorGrid, V, F, cut_slits=True, min_piece=8):
    """The :class:`VoxelDomain` of a shape's interior grid.

    Pieces of fewer than ``min_piece`` voxels (crumbs that barriers cut off) are dropped: a
    front started there could not leave them.
    """
    usable = grid.inside.copy()
    if cut_slits:
        usable &= ~slit_barriers(grid, V, F)
    labels, count = ndimage.label(usable)
    if count > 1:
        sizes = np.bincount(labels.reshape(-1))
        small = np.flatnonzero(sizes < min_piece)
        small = small[small > 0]
        if small.size and small.size < count:
            usable &= ~np.isin(labels, small)
    if not usable.any():
        usable = grid.inside.copy()
    active = ndimage.binary_dilation(usable, iterations=2)
    active_ijk, index = compact_index(active)
    # Nearest usable voxel of every voxel (exact Euclidean, in voxel units).
    nearest = ndimage.distance_transform_edt(~usable, return_distances=False, return_indices=True)
    near_ijk = np.stack([n[active] for n in nearest], axis=1)
    return VoxelDomain(grid=grid, usable=usable, active=active, index=index,
                       active_ijk=active_ijk, nearest_usable=index[tuple(near_ijk.T)],
                       surface=(np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)))


#: A sphere takes part in a route to the points within this many of its medial radii of its
#: centre that it sees (the segment stays inside the shape).
ROUTE_REACH = 2.0
#: Below the first usable density (:meth:`VoxelDomain.usable_density`) a point takes its
#: distances from the paths through the spheres, above the second from the grid: a flat
#: surface the grid resolves sits at about 0.5, a part thinner than a voxel near 0.
THIN_DENSITY = (0.02, 0.08)

#: A closed surface's vertices take their detours this many voxel spacings inside (at most half
#: the local thickness): a cell at the surface mixes usable corners with voxels filled from
#: either side of a nearby gap, and two ends of one edge could weigh different corners (an
#: elephant's edge jumped by 4.3 edge lengths there and stretched 7.1x under a bend).
SURFACE_INSET = 0.5


def smoothed_normals(V, F, radius, ids=None):
    """Unit normals (k, 3) of the faces within ``radius`` of each vertex ``ids`` (all by
    default) and of its own faces, area-weighted: an inset along them moves the two ends of a
    sliver edge alike, where the vertex normals of degenerate triangles point anywhere."""
    import scipy.sparse as sp
    from scipy.spatial import cKDTree

    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    ids = np.arange(V.shape[0]) if ids is None else np.asarray(ids, dtype=np.int64).ravel()
    twice_area = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    near = cKDTree(V[ids]).sparse_distance_matrix(cKDTree(V[F].mean(axis=1)), radius,
                                                  output_type="coo_matrix")
    W = sp.csr_matrix((np.ones(near.row.size), (near.row, near.col)), shape=(ids.size, F.shape[0]))
    own = sp.csr_matrix((np.ones(F.size), (F.ravel(), np.repeat(np.arange(F.shape[0]), 3))),
                        shape=(V.shape[0], F.shape[0]))[ids]
    W = W + own
    W.data[:] = 1.0  # a face counts once, whether near or own
    N = W @ twice_area
    return N / np.maximum(np.linalg.norm(N, axis=1, keepdims=True), 1e-300)


def surface_inset(V, F, spacing, ids=None, depth=SURFACE_INSET):
    """Where the detours of a closed surface's vertices are sampled: ``depth`` voxel spacings
    inside along the normals smoothed over one voxel, at most half the thickness there (the
    first hit of the inward ray). Open surfaces, point clouds, and vertices whose inward ray
    meets nothing or whose inset point the winding number does not place inside (at a sharp rim
    the step can slide along a face) keep their position.

    Parameters
    ----------
    V : (n, 3) float array
        Vertices (unit frame).
    F : (f, 3) int array
    spacing : float
        The grid's voxel spacing.
    ids : (k,) int array or None
        Only these vertices (all by default).

    Returns
    -------
    (k, 3) float64 array
    """
    from ..surface_queries import first_hits
    from ..topology import boundary_edge_count, connected_parts

    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64).reshape(-1, 3)
    ids = np.arange(V.shape[0]) if ids is None else np.asarray(ids, dtype=np.int64).ravel()
    P = V[ids]
    if F.shape[0] == 0 or depth <= 0 or ids.size == 0 or boundary_edge_count(F) > 0:
        return P.copy()
    N = smoothed_normals(V, F, spacing, ids)
    # Inward is against the normals of a part whose faces enclose a positive volume.
    part = connected_parts(V.shape[0], F)
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    volume = np.bincount(part[F[:, 0]], np.einsum("ij,ij->i", a, np.cross(b, c)),
                         minlength=part.max() + 1)
    inward = -N * np.where(volume[part[ids]] >= 0.0, 1.0, -1.0)[:, None]
    lift = 1e-6 * spacing
    # Two slightly different directions: a ray through a mesh vertex or edge (the antipode of
    # a vertex of a symmetric mesh) can miss every triangle there.
    thickness = np.full(ids.size, np.inf)
    for sign in (1.0, -1.0):
        face, t = first_hits(V, F, P + lift * inward, inward + sign * 1e-5 * _JITTER)
        thickness = np.minimum(thickness, np.where(face >= 0, t + lift, np.inf))
    step = np.where(np.isfinite(thickness), np.minimum(depth * spacing, 0.5 * thickness), 0.0)
    Q = P + step[:, None] * inward
    # A point the winding number does not place inside samples at the vertex: at a sharp rim
    # the averaged normal can lie in one of the faces, and the step slide along the surface
    # (at a cone's base rim, most of these steps end just outside).
    moved = np.flatnonzero(step > 0)
    outside = moved[~winding_number_inside(V, F, Q[moved])]
    Q[outside] = P[outside]
    return Q


#: A ray's hit this many jitters (1e-7 of the diagonal) before a segment's end is the end.
END_TOLERANCE = 10.0
#: A direction off every axis, for nudging rays off mesh edges and vertices.
_JITTER = np.array([0.5773, -0.3162, 0.7529])


def segments_clear(V, F, A, B, chunk=500_000):
    """(k,) bool: whether the segments from A (k, 3) to B (k, 3) cross none of the surface's
    triangles before their end: rays cast through libigl's AABB tree (exact where samples
    along a segment can step over a slit). Each segment is cast twice, with two slightly
    different directions, so that a ray through a mesh edge, which can miss both triangles,
    does not pass for clear."""
    from ..surface_queries import first_hits

    out = np.ones(A.shape[0], dtype=bool)
    if A.shape[0] == 0:
        return out
    jitter = 1e-7 * float(np.linalg.norm(np.ptp(V, axis=0)))
    for s in range(0, A.shape[0], chunk):
        alive = np.arange(s, min(s + chunk, A.shape[0]))
        for sign in (1.0, -1.0):
            # The second direction only for the segments the first found clear.
            a, b = A[alive], B[alive]
            shift = sign * jitter * _JITTER
            d = b + shift - a
            face, t = first_hits(V, F, a, d)
            # A hit at the end is B on the surface: the shifted end lies up to a jitter off
            # it, which a grazing ray turns into a few jitters along the segment.
            short = (1.0 - t) * np.linalg.norm(d, axis=1)
            clear = (face < 0) | (short <= END_TOLERANCE * jitter)
            out[alive[~clear]] = False
            alive = alive[clear]
    return out


def _clear_from(V, F, P, C, start=0.05):
    """(k,) bool: whether the segments from points ``P`` (k, 3), on or near the surface, to
    ``C`` (k, 3) cross no triangle, cast from ``start`` of the way along so that the point's
    own face does not count. Winding-number samples along a segment step over a slot
    narrower than their spacing (a third of a voxel); a ray does not."""
    return segments_clear(V, F, P + start * (C - P), C)


def sphere_contacts(sphere_centers, medial_radii, P, V, F):
    """The pairs (sphere b, point i) with point ``P[i]`` within :data:`ROUTE_REACH` medial
    radii of sphere b's centre and seen from it (no triangle in between): ``(b, i, length)``
    arrays."""
    from scipy.spatial import cKDTree

    if P.shape[0] == 0 or sphere_centers.shape[0] == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0)
    lists = cKDTree(P).query_ball_point(sphere_centers, ROUTE_REACH * medial_radii)
    b = np.repeat(np.arange(sphere_centers.shape[0]), [len(x) for x in lists])
    i = np.concatenate([np.asarray(x, dtype=np.int64) for x in lists]) if b.size else np.zeros(0, np.int64)
    keep = segments_clear(V, F, sphere_centers[b], P[i])
    b, i = b[keep], i[keep]
    return b, i, np.linalg.norm(P[i] - sphere_centers[b], axis=1)


@dataclass
class SphereRoutes:
    """Interior paths through the chain of spheres, for parts the voxel grid cannot carry.

    A part thinner than a voxel (a leg, a tail, a horn at the default resolution) holds few or
    no usable voxels, and those it holds may be cut off from the rest: a front or heat started
    in the body never reaches them (or leaves them with a neighbour's values). The spheres
    cover every part, and two overlapping medial balls are joined by a segment inside the
    shape, so shortest paths through the spheres reach where the grid does not.

    Attributes
    ----------
    centers : (nb, 3) float64 array
        Sphere centres.
    medial : (nb,) float64 array
        Their distance to the surface.
    D : (m, nb) float32 array
        Each IRBF centre's interior distance to each sphere centre.
    """

    centers: np.ndarray
    medial: np.ndarray
    D: np.ndarray

    def detours_at(self, P, V, F, origins):
        """Detours (n, m) at points P (n, 3) through the spheres that see them, for IRBF
        centres ``origins`` (m, 3): each sphere's detour (its path length less the straight
        line from the centre) blended with a weight falling smoothly to zero at
        :data:`ROUTE_REACH` medial radii, so it moves smoothly from sphere to sphere; and (n,)
        bool, whether any sphere sees the point."""
        b, i, length = sphere_contacts(self.centers, self.medial, P, V, F)
        w = np.clip(1.0 - (length / (ROUTE_REACH * self.medial[b])) ** 2, 0.0, None) ** 2 + 1e-12
        total = np.bincount(i, w, minlength=P.shape[0])
        sphere_detour = np.maximum(self.D.astype(np.float64)
                                   - pairwise_distances(self.centers, origins).T, 0.0)  # (m, nb)
        out = np.zeros((P.shape[0], self.D.shape[0]))
        np.add.at(out, i, (sphere_detour[:, b] * w[None, :]).T)
        seen = total > 0
        out[seen] /= total[seen, None]
        return out, seen & np.all(np.isfinite(out), axis=1)

    def to_arrays(self, prefix="routes_"):
        return {prefix + "centers": self.centers, prefix + "medial": self.medial, prefix + "D": self.D}

    @staticmethod
    def from_arrays(arrays, prefix="routes_"):
        if prefix + "D" not in arrays:
            return None
        return SphereRoutes(np.asarray(arrays[prefix + "centers"], dtype=np.float64),
                            np.asarray(arrays[prefix + "medial"], dtype=np.float64),
                            np.asarray(arrays[prefix + "D"], dtype=np.float32))


def route_through_spheres(values, centers, domain, spheres, V, F):
    """Shortest paths through the spheres joined to the grid's distances.

    Parameters
    ----------
    values : (m, nu) float array
        A grid method's distances from each centre to the usable voxels (updated in place
        where a path through the spheres is shorter: voxels cut off from the centre's front).
    centers : (m, 3) float64 array
    domain : VoxelDomain
    spheres : Spheres
    V, F : the surface.

    Returns
    -------
    SphereRoutes
    """
    import scipy.sparse as sp
    from scipy.sparse.csgraph import dijkstra

    from ..volume import unsigned_distance

    C = np.asarray(spheres.centers, dtype=np.float64)
    nb, m = C.shape[0], centers.shape[0]
    medial = unsigned_distance(V, F, C)
    P = domain.usable_centers()
    vb, vi, vlen = sphere_contacts(C, medial, P, V, F)              # spheres <-> voxels
    cb, ci, clen = sphere_contacts(C, medial, centers, V, F)        # spheres <-> IRBF centres
    # Spheres joined when their medial balls, grown by ROUTE_REACH, meet and the segment
    # between their centres crosses no triangle (overlapping balls always qualify).
    from scipy.spatial import cKDTree

    pairs = cKDTree(C).query_pairs(2.0 * ROUTE_REACH * float(medial.max()) + 1e-12, output_type="ndarray")
    if pairs.size:
        gap = np.linalg.norm(C[pairs[:, 0]] - C[pairs[:, 1]], axis=1)
        near = gap <= ROUTE_REACH * (medial[pairs[:, 0]] + medial[pairs[:, 1]])
        pairs, gap = pairs[near], gap[near]
        clear = segments_clear(V, F, C[pairs[:, 0]], C[pairs[:, 1]])
        pairs, gap = pairs[clear], gap[clear]
    else:
        gap = np.zeros(0)
    # Each centre's entry length into every sphere: the shortest grid path to a voxel the
    # sphere sees plus the segment from there, or the centre's own segment to the sphere.
    entry = _entry_lengths(np.ascontiguousarray(values), vb, vi, vlen, nb)
    if ci.size:
        np.minimum.at(entry, (ci, cb), clen)
    # One graph for all centres: the spheres plus one source node per centre (nb + j) whose
    # edges carry that centre's entry lengths. No edge enters a source, so no path from one
    # centre passes through another's, and one Dijkstra call gives every centre's paths.
    finite = np.isfinite(entry)
    src_j, src_b = np.nonzero(finite)
    rows = np.concatenate([pairs[:, 0], pairs[:, 1], nb + src_j])  # pairs is (0, 2) when empty
    cols = np.concatenate([pairs[:, 1], pairs[:, 0], src_b])
    weights = np.concatenate([gap, gap, entry[src_j, src_b]])
    graph = sp.csr_matrix((weights + 1e-30, (rows, cols)), shape=(nb + m, nb + m))
    D = np.full((m, nb), np.inf, dtype=np.float32)
    sources = np.flatnonzero(finite.any(axis=1))
    if sources.size:
        D[sources] = dijkstra(graph, directed=True, indices=nb + sources)[:, :nb]
    # Voxels cut off from a centre's front take the path through the spheres.
    _route_back(values, D, vb, vi, vlen)
    return SphereRoutes(C, medial, D)


@numba.njit(cache=True)
def _entry_lengths(values, vb, vi, vlen, nb):
    """``out[j, b]`` (m, nb): the least ``values[j, vi[c]] + vlen[c]`` over the contacts c of
    sphere ``b = vb[c]`` (inf for a sphere without contacts). A centre's row of ``values``
    stays in cache while its contacts are visited."""
    m = values.shape[0]
    out = np.full((m, nb), np.inf)
    for j in range(m):
        for c in range(vb.shape[0]):
            x = np.float64(values[j, vi[c]]) + vlen[c]
            if x < out[j, vb[c]]:
                out[j, vb[c]] = x
    return out


@numba.njit(cache=True)
def _route_back(values, D, vb, vi, vlen):
    """``values[j, v] = min(values[j, v], D[j, vb[c]] + vlen[c])`` over the contacts c of
    voxel ``v = vi[c]``, in place (the minimum taken in float64, then rounded once)."""
    m, nu = values.shape
    best = np.empty(nu)
    for j in range(m):
        best[:] = np.inf
        for c in range(vb.shape[0]):
            x = np.float64(D[j, vb[c]]) + vlen[c]
            if x < best[vi[c]]:
                best[vi[c]] = x
        for v in range(nu):
            if best[v] < values[j, v]:
                values[j, v] = best[v]


class DetourDistance:
    """Shared evaluation of the grid methods: ``d(p, c) = |p - c| + detour_c(p)``.

    A grid method's distance is stored as its excess over the straight line, ``detour =
    max(d_grid - |p - c|, 0)``: zero wherever the straight path stays inside, smooth where it
    grows behind an obstacle. Only that field is interpolated; the Euclidean part is exact at
    every point. Storing the whole distance instead printed the staircase of the voxel boundary
    onto posed surfaces as rings at voxel spacing (surface ARAP energy of the survey cylinder
    0.21 against 0.03 with Euclidean distances).
    """

    routes = None
    #: The method works on a grid of at most about this many inside voxels (None: the
    #: shape's grid itself); methods with the same value share one domain.
    DOMAIN_VOXELS = None

    @classmethod
    def domain_budget(cls, grid):
        """The inside-voxel budget of the coarser grid the method computes on for a shape whose
        own interior grid is ``grid``; None when it computes on ``grid`` itself (no budget, or
        ``grid`` within it). Methods with the same answer compute on the same domain."""
        if cls.DOMAIN_VOXELS is None or int(grid.inside.sum()) <= cls.DOMAIN_VOXELS:
            return None
        return cls.DOMAIN_VOXELS

    @classmethod
    def make_domain(cls, grid, V, F):
        """The :class:`VoxelDomain` the method computes on: of ``grid``, or of a coarser grid
        of the same shape (:meth:`domain_budget`, :func:`grid_with_at_most`)."""
        budget = cls.domain_budget(grid)
        if budget is not None:
            grid = grid_with_at_most(grid, V, F, budget)
        return make_domain(grid, V, F)

    def _set_detour(self, domain, values_usable, sources, sigma=1.0):
        """Store the detour fields from grid distances (m, nu) on the usable voxels.

        Where the straight segment from a centre to a voxel stays in the usable voxels, the
        detour is exactly zero (``sources`` from :func:`source_voxels` say where the centre
        enters the grid). Elsewhere it is the grid's excess over the straight line less
        the grid's own excess on those visible voxels (its median per centre). A fast marching
        front from a ball overestimates straight paths by 0.1-0.4 voxel, by direction and
        sub-voxel offset; kept, that noise changed the basis near a joint enough to let the
        fork's free prong follow by 10% instead of 2% (docs/distances.md).
        """
        P = domain.usable_centers()
        E = np.empty((self.centers.shape[0], P.shape[0]))
        _straight_distances(np.ascontiguousarray(self.centers, dtype=np.float64),
                            np.ascontiguousarray(P, dtype=np.float64), E)
        excess = np.asarray(values_usable, dtype=np.float64) - E
        seen = visible_voxels(domain, self.centers, sources)
        bias = np.array([np.median(x[s]) if s.any() else 0.0 for x, s in zip(excess, seen)])
        detour = np.where(seen, 0.0, np.maximum(excess - bias[:, None], 0.0))
        if sigma:
            detour = smooth_on_usable(domain, detour.astype(np.float32), sigma)
        self.domain = domain
        self.fields = domain.fill_from_usable(detour.astype(np.float32))

    def __call__(self, points, detour_at=None):
        """Distances (n, m) from every centre to ``points`` (n, 3). Where the grid holds no
        usable voxel next to a point (a part thinner than a voxel), the paths through the
        spheres that see it stand in (:class:`SphereRoutes`). ``detour_at`` (n, 3): where to
        sample the grid's detour field instead of at the points (:func:`surface_inset`); the
        straight part and the choice between grid and spheres stay at the points."""
        with shared_trees():  # the inside tests and ray casts below ask one surface's trees
            return self._distances(points, detour_at)

    def _distances(self, points, detour_at):
        P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        Q = P if detour_at is None else np.asarray(detour_at, dtype=np.float64).reshape(-1, 3)
        out = pairwise_distances(P, self.centers) + self.domain.sample(self.fields, Q, grow=False)
        if self.routes is not None and self.domain.surface is not None:
            # Where the grid has next to no usable voxels (a part thinner than a voxel) the
            # paths through the spheres give the distance, the grid where it is usable
            # (the surface of any part it resolves), and a smooth blend between.
            share = np.clip((self.domain.usable_density(P) - THIN_DENSITY[0])
                            / (THIN_DENSITY[1] - THIN_DENSITY[0]), 0.0, 1.0)
            candidates = np.flatnonzero(share < 1.0)
            if candidates.size:
                V, F = self.domain.surface
                detour, seen = self.routes.detours_at(P[candidates], V, F, self.centers)
                straight = pairwise_distances(P[candidates], self.centers)
                a = share[candidates]
                a = np.where(seen, a * a * (3.0 - 2.0 * a), 1.0)[:, None]
                out[candidates] = a * out[candidates] + (1.0 - a) * (straight + np.where(
                    seen[:, None], detour, 0.0))
        return out

    def to_arrays(self):
        """The distance as a dict of arrays (for the cache)."""
        arrays = {"centers": self.centers, "fields": self.fields, **self.domain.to_arrays()}
        if self.routes is not None:
            arrays.update(self.routes.to_arrays())
        return arrays

    @classmethod
    def from_arrays(cls, arrays, surface=None):
        """Inverse of :meth:`to_arrays`; ``surface`` is the (V, F) it was computed for (unit
        frame), which sampling near slits needs."""
        obj = cls.__new__(cls)
        obj.centers = np.asarray(arrays["centers"], dtype=np.float64)
        obj.domain = VoxelDomain.from_arrays(arrays, surface)
        obj.fields = np.asarray(arrays["fields"])
        obj.routes = SphereRoutes.from_arrays(arrays)
        return obj


def smooth_on_usable(domain: VoxelDomain, values, sigma=1.0):
    """Gaussian smoothing (sigma in voxels, cut at one voxel) of fields (k, nu) on the usable
    voxels, normalised by the smoothed mask so only usable voxels contribute (nothing leaks
    across a barrier: usable voxels on the two sides of a gap are at least three voxels apart).

    The kernel reaches the 26 neighbours, so it is one sparse (nu, nu) matrix applied to all
    fields at once (a filter of the whole grid per field took 0.7 s on the armadillo).
    """
    import scipy.sparse as sp

    usable = domain.usable
    ijk, order = compact_index(usable)
    rows, cols, weights = [], [], []
    for offset in np.array([(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)]):
        nb = ijk + offset
        inside = np.all((nb >= 0) & (nb < usable.shape), axis=1)
        j = np.full(ijk.shape[0], -1, dtype=np.int64)
        j[inside] = order[tuple(nb[inside].T)]
        keep = j >= 0
        rows.append(np.flatnonzero(keep))
        cols.append(j[keep])
        weights.append(np.full(int(keep.sum()), np.exp(-0.5 * float(offset @ offset) / sigma ** 2)))
    S = sp.csr_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(ijk.shape[0],) * 2, dtype=np.float64)
    total = np.asarray(S.sum(axis=1)).ravel()
    return (S @ np.asarray(values, dtype=np.float64).T / total[:, None]).T.astype(values.dtype)


def grid_with_at_most(grid: InteriorGrid, V, F, max_voxels):
    """``grid`` itself, or a coarser interior grid of the same shape with about ``max_voxels``
    inside voxels (methods whose cost grows fast with the voxel count use their own)."""
    count = int(grid.inside.sum())
    if count <= max_voxels:
        return grid
    from ..volume import voxelize_interior

    longest = float(np.max(np.ptp(np.asarray(V), axis=0)))
    resolution = int(longest / grid.spacing * (max_voxels / count) ** (1.0 / 3.0))
    return voxelize_interior(V, F, resolution=max(resolution, 16))


def source_voxels(domain: VoxelDomain, centers, candidates=64, samples=8):
    """The usable voxels each centre's front or heat starts from: those within a small ball
    around it (1.5 voxels, or enough to reach its nearest usable voxel) that a straight
    segment from the centre reaches inside the shape.

    A centre lies on the surface. On the facing side of a slit thinner than the ball, the ball
    holds usable voxels of the other side too, and a source there joins the two sides at that
    centre (fork: a centre on one prong's facing side at 0.06 from the other prong, against
    0.38 through the body). The segment test keeps only the centre's own side.

    Parameters
    ----------
    domain : VoxelDomain
    centers : (m, 3) float64 array
    candidates : int
        Nearest usable voxels examined per centre for the ball's radius.
    samples : int
        Interior points of each segment tested with the winding number.

    Returns
    -------
    radius : (m,) float64 array
    sources : list of m int64 arrays
        Indices into ``np.argwhere(domain.usable)`` (compact usable order).
    """
    from scipy.spatial import cKDTree

    centers = np.asarray(centers, dtype=np.float64)
    spacing = domain.grid.spacing
    P = domain.usable_centers()
    tree = cKDTree(P)
    k = min(candidates, P.shape[0])
    dist, nearest = tree.query(centers, k=k)
    dist, nearest = dist.reshape(len(centers), k), nearest.reshape(len(centers), k)
    seen = _sees(domain, centers, nearest, samples)
    # Radius from the nearest voxel the centre sees (its nearest of all when it sees none).
    first = np.where(seen.any(axis=1), np.argmax(seen, axis=1), 0)
    reach = dist[np.arange(len(centers)), first]
    radius = np.maximum(1.5 * spacing, reach + 0.5 * spacing)
    # The ball is the candidates within the radius, and what the centre sees of them is known
    # (one winding-number call: each builds its own tree). A ball larger than the candidates
    # (a centre far from any usable voxel) is tested on its own.
    sources = []
    for j, c in enumerate(centers):
        if dist[j, -1] >= radius[j] or k == P.shape[0]:
            within = dist[j] < radius[j]
            ball, keep = nearest[j, within], seen[j, within]
        else:
            ball = np.asarray(tree.query_ball_point(c, radius[j]), dtype=np.int64)
            keep = _sees(domain, c[None], ball[None], samples)[0]
        sources.append(ball[keep] if keep.any() else ball[[np.argmin(np.linalg.norm(P[ball] - c, axis=1))]])
    return radius, sources


def _sees(domain, centers, voxel_ids, samples):
    """(m, k) bool: the segment from centre ``j`` to usable voxel ``voxel_ids[j, i]`` stays
    inside the shape (winding number above 1/2 at ``samples`` interior points)."""
    if domain.surface is None or domain.grid.is_shell or voxel_ids.size == 0:
        return np.ones(voxel_ids.shape, dtype=bool)
    V, F = domain.surface
    P = domain.usable_centers()[voxel_ids]
    ts = (np.arange(samples) + 1.0) / (samples + 1.0)
    A = np.broadcast_to(centers[:, None, :], P.shape)
    return winding_number_inside_along(V, F, A.reshape(-1, 3), P.reshape(-1, 3), ts).reshape(
        voxel_ids.shape)


def visible_voxels(domain: VoxelDomain, centers, sources, step=0.5):
    """(m, nu) bool: which usable voxels each centre sees.

    A centre lies on the surface, its own voxel possibly outside or a barrier, so the test
    runs from its nearest source voxel (which it sees, by :func:`source_voxels`): a voxel is
    seen when the straight segment from it to that voxel stays in usable voxels (sampled every
    ``step`` voxels). Barriers block it, so nothing is seen across a slit.
    """
    P = domain.usable_centers()
    centers = np.asarray(centers, dtype=np.float64)
    entry = np.array([src[np.argmin(np.linalg.norm(P[src] - c, axis=1))] for c, src in zip(centers, sources)])
    out = np.empty((len(centers), P.shape[0]), dtype=np.bool_)
    _visible(usable_clearance(domain.usable), _safe_samples(step),
             np.asarray(domain.grid.origin, dtype=np.float64), float(domain.grid.spacing), P[entry],
             P, float(step), out)
    return out


def usable_clearance(usable):
    """(nx, ny, nz) uint8: each voxel's chessboard distance, in voxels, to the nearest voxel
    that is not usable (beyond the grid counts as not usable), at most 255; 0 where not
    usable."""
    padded = np.pad(np.asarray(usable, dtype=bool), 1)
    distance = ndimage.distance_transform_cdt(padded, metric="chessboard")[1:-1, 1:-1, 1:-1]
    return np.minimum(distance, 255).astype(np.uint8)


def _safe_samples(step):
    """(256,) int64: how many samples a walk of ``step`` voxels may advance from a usable
    sample whose voxel has clearance c (:func:`usable_clearance`) without testing the samples
    passed. A sample d voxels further on rounds to a voxel within chessboard distance d + 1 of
    this one, so it is usable when d + 1 < c: every sample within c - 1.5 voxels (half a voxel
    to spare for rounding) is, and the walk's answer is the same as testing each."""
    clearance = np.arange(256, dtype=np.float64)
    return 1 + np.floor(np.maximum(clearance - 1.5, 0.0) / step).astype(np.int64)


@numba.njit(cache=True, parallel=True)
def _straight_distances(C, P, out):
    """``out[j, i] = |P[i] - C[j]|``, summed as ``np.linalg.norm`` sums (the same values)
    without its (m, n, 3) temporary, which costs 0.6-0.9 s on a round mesh (docs/changelog.md,
    2026-12-25)."""
    for j in numba.prange(C.shape[0]):
        for i in range(P.shape[0]):
            x, y, z = P[i, 0] - C[j, 0], P[i, 1] - C[j, 1], P[i, 2] - C[j, 2]
            out[j, i] = np.sqrt(x * x + y * y + z * z)


#: Segments :func:`_visible` walks side by side for one centre: each step of a walk waits on
#: the voxel it read, so eight independent walks keep the core busy where one would stall
#: (Max Planck's bust, 150 centres: 0.9-1.2 s one walk at a time testing every sample,
#: 0.5-0.6 s in eight lanes skipping the samples the clearance proves usable; the armadillo
#: 0.28-0.38 s either way).
VISIBILITY_LANES = 8


@numba.njit(cache=True, parallel=True)
def _visible(clearance, safe, origin, spacing, entry, P, step, out):
    """``out[j, i]``: whether every sample of the segment from usable voxel centre ``P[i]``
    towards ``entry[j]``, at ``s * step`` voxels (s = 1 .. length / step), rounds to a usable
    voxel (``clearance > 0``, :func:`usable_clearance`). From a usable sample the walk moves
    ``safe[clearance]`` samples on (:func:`_safe_samples`); the samples it passes would have
    passed."""
    nx, ny, nz = clearance.shape
    count = P.shape[0]
    lanes = VISIBILITY_LANES
    for j in numba.prange(entry.shape[0]):
        cx, cy, cz = entry[j, 0], entry[j, 1], entry[j, 2]
        voxel = np.full(lanes, -1, np.int64)  # the segment each lane walks, -1: none
        sample = np.zeros(lanes, np.int64)
        last = np.zeros(lanes, np.int64)
        dx, dy, dz = np.zeros(lanes), np.zeros(lanes), np.zeros(lanes)
        length = np.zeros(lanes)
        following = 0
        while True:
            live = False
            for lane in range(lanes):
                while voxel[lane] < 0 and following < count:  # the lane takes the next segment
                    i = following
                    following += 1
                    ex, ey, ez = cx - P[i, 0], cy - P[i, 1], cz - P[i, 2]
                    norm = np.sqrt(ex * ex + ey * ey + ez * ez)
                    n = int(norm / (step * spacing)) if norm > 0.0 else 0
                    if n < 1:
                        out[j, i] = True
                    else:
                        voxel[lane], sample[lane], last[lane] = i, 1, n
                        dx[lane], dy[lane], dz[lane], length[lane] = ex, ey, ez, norm
                i = voxel[lane]
                if i < 0:
                    continue
                live = True
                t = sample[lane] * step * spacing / length[lane]
                a = int(np.floor((P[i, 0] + t * dx[lane] - origin[0]) / spacing + 0.5))
                b = int(np.floor((P[i, 1] + t * dy[lane] - origin[1]) / spacing + 0.5))
                c = int(np.floor((P[i, 2] + t * dz[lane] - origin[2]) / spacing + 0.5))
                if a < 0 or b < 0 or c < 0 or a >= nx or b >= ny or c >= nz or clearance[a, b, c] == 0:
                    out[j, i] = False
                    voxel[lane] = -1
                    continue
                sample[lane] += safe[clearance[a, b, c]]
                if sample[lane] > last[lane]:
                    out[j, i] = True
                    voxel[lane] = -1
            if not live:
                break


@numba.njit(cache=True, parallel=True)
def _corner_spread(fields_T, idx, out):
    """``out[p]``: the largest difference, over the fields, between the values at the corners
    ``idx[p]`` with ``idx >= 0`` (0 for fewer than two such corners)."""
    k = fields_T.shape[1]
    for p in numba.prange(idx.shape[0]):
        largest = 0.0
        for j in range(k):
            lo, hi = np.inf, -np.inf
            for c in range(idx.shape[1]):
                i = idx[p, c]
                if i >= 0:
                    v = fields_T[i, j]
                    lo = min(lo, v)
                    hi = max(hi, v)
            d = hi - lo
            if d > largest and d < np.inf:  # as np.isfinite: no corner gives -inf
                largest = d
        out[p] = largest


@numba.njit(cache=True, parallel=True)
def _accumulate_corners(fields_T, idx, w, out):
    """``out[p] += sum_c w[p, c] fields_T[idx[p, c]]`` over the corners with ``idx >= 0``."""
    k = fields_T.shape[1]
    for p in numba.prange(idx.shape[0]):
        for c in range(idx.shape[1]):
            i = idx[p, c]
            if i >= 0:
                wc = w[p, c]
                for j in range(k):
                    out[p, j] += wc * fields_T[i, j]
