"""Interior distance from barycentric coordinates (Rustamov, Lipman & Funkhouser 2009).

1. A reduced boundary: the shape's own surface, decimated to about ``boundary_faces``
   triangles (twice as many where that closes a gap between parts), when it is closed and
   decimation keeps it closed with every part; otherwise the surface of the (slit-aware)
   voxel interior by marching cubes, decimated. Either is closed, which mean value
   coordinates need.
2. A boundary distance between its vertices: shortest paths in the visibility graph (two
   vertices are joined when the segment between them stays inside), i.e. interior geodesics
   restricted to the boundary.
3. Each centre's distance to every boundary vertex: to a vertex it sees, then along the
   graph's shortest paths.
4. Its extension inside with 3D mean value coordinates (Ju, Schaefer & Warren 2005).

The interpolated quantity is each centre's *detour* at the boundary vertices (its interior
distance there less the straight line), evaluated exactly (a compiled kernel over the reduced
boundary's faces) at the usable voxels and stored, like the other volume methods, as a detour
field over the exact straight line (:class:`~irbf_core.distances.grid.DetourDistance`). In a
convex solid every detour is zero: the result is exactly the Euclidean distance.
"""
from __future__ import annotations

import numba
import numpy as np
from scipy.spatial import cKDTree

from ..errors import IRBFError
from ..topology import boundary_edge_count, connected_parts, is_closed_and_oriented
from .euclidean import pairwise_distances
from .grid import (UNREACHABLE, DetourDistance, make_domain, route_through_spheres,
                   source_voxels)

_EPS = 1e-9
#: Closed, consistently oriented reduced boundaries answer many winding-number queries along
#: segments from a lattice of this many nodes a side
#: (:func:`~irbf_core.surface_queries.lattice_winding_numbers`) ...
LATTICE_RESOLUTION = 48
#: ... once there are at least this many queries (below, the lattice costs more than it saves).
LATTICE_MIN_QUERIES = 200_000


@numba.njit(cache=True, parallel=True, fastmath=True)
def _mvc_weights_kernel(P, V, F, face_edges, edges, part, face_start, part_vertices, vertex_start,
                        edge_start, out):
    """Normalised mean value weights ``out`` (n, nv) of points P: a dense row per point.

    A point's distance and unit direction to each vertex of its part, and the angle each edge
    subtends, are computed once per vertex and once per edge, then read by the faces that hold
    them (a vertex is in about six faces, an edge in two): the same values as per face, to the
    bit, for about a fifth less time."""
    nv = V.shape[0]
    for p in numba.prange(P.shape[0]):
        x0, x1, x2 = P[p, 0], P[p, 1], P[p, 2]
        total = 0.0
        done = False
        pp = part[p]
        dv = np.empty(nv)
        uv = np.empty((nv, 3))
        theta_e = np.empty(edges.shape[0])
        sn_e = np.empty(edges.shape[0])
        cs_e = np.empty(edges.shape[0])
        for k in range(vertex_start[pp], vertex_start[pp + 1]):
            vi = part_vertices[k]
            a0, a1, a2 = V[vi, 0] - x0, V[vi, 1] - x1, V[vi, 2] - x2
            dd = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
            dv[vi] = dd
            if dd < _EPS:  # the point is at this vertex (the faces below say so): no direction
                uv[vi, 0], uv[vi, 1], uv[vi, 2] = 0.0, 0.0, 0.0
            else:
                uv[vi, 0], uv[vi, 1], uv[vi, 2] = a0 / dd, a1 / dd, a2 / dd
        for e in range(edge_start[pp], edge_start[pp + 1]):
            n, q = edges[e, 0], edges[e, 1]
            l0, l1, l2 = uv[n, 0] - uv[q, 0], uv[n, 1] - uv[q, 1], uv[n, 2] - uv[q, 2]
            half = min(0.5 * np.sqrt(l0 * l0 + l1 * l1 + l2 * l2), 1.0)
            theta_e[e] = 2.0 * np.arcsin(half)
            sn_e[e] = 2.0 * half * np.sqrt(max(1.0 - half * half, 0.0))
            cs_e[e] = 1.0 - 2.0 * half * half
        d = np.empty(3)
        theta = np.empty(3)
        c = np.empty(3)
        s = np.empty(3)
        sn = np.empty(3)
        cs = np.empty(3)
        w = np.empty(3)
        for t in range(face_start[pp], face_start[pp + 1]):
            for i in range(3):
                vi = F[t, i]
                d[i] = dv[vi]
                if d[i] < _EPS:  # at a vertex: that vertex only
                    out[p, :] = 0.0
                    out[p, vi] = 1.0
                    done = True
                    break
            if done:
                break
            h = 0.0
            for i in range(3):  # side i: the edge opposite corner i
                e = face_edges[t, i]
                theta[i], sn[i], cs[i] = theta_e[e], sn_e[e], cs_e[e]
                h += 0.5 * theta[i]
            if np.pi - h < 1e-7:  # on the triangle: its barycentric weights only
                out[p, :] = 0.0
                bsum = 0.0
                for i in range(3):
                    n, q = (i + 1) % 3, (i + 2) % 3
                    bsum += sn[i] * d[q] * d[n]
                for i in range(3):
                    n, q = (i + 1) % 3, (i + 2) % 3
                    out[p, F[t, i]] += sn[i] * d[q] * d[n] / bsum
                done = True
                break
            f0, f1, f2 = F[t, 0], F[t, 1], F[t, 2]
            det = (uv[f0, 0] * (uv[f1, 1] * uv[f2, 2] - uv[f1, 2] * uv[f2, 1])
                   - uv[f0, 1] * (uv[f1, 0] * uv[f2, 2] - uv[f1, 2] * uv[f2, 0])
                   + uv[f0, 2] * (uv[f1, 0] * uv[f2, 1] - uv[f1, 1] * uv[f2, 0]))
            sign = 1.0 if det >= 0.0 else -1.0
            coplanar = False
            sin_h, cos_h = np.sin(h), np.cos(h)
            for i in range(3):
                n, q = (i + 1) % 3, (i + 2) % 3
                c[i] = 2.0 * sin_h * (sin_h * cs[i] - cos_h * sn[i]) / (sn[n] * sn[q]) - 1.0
                s[i] = sign * np.sqrt(max(1.0 - c[i] * c[i], 0.0))
                if abs(s[i]) <= _EPS:
                    coplanar = True
            if coplanar:
                continue
            ok = True
            for i in range(3):
                n, q = (i + 1) % 3, (i + 2) % 3
                w[i] = (theta[i] - c[n] * theta[q] - c[q] * theta[n]) / (d[i] * sn[n] * s[q])
                if not np.isfinite(w[i]):
                    ok = False
            if not ok:
                continue
            for i in range(3):
                total += w[i]
                out[p, F[t, i]] += w[i]
        if not done and total != 0.0:
            for j in range(out.shape[1]):
                out[p, j] /= total


def _face_ranges(n_points, F, part_of_point, part_of_face):
    """Faces sorted by part, each part's range of them, and each point's part."""
    if part_of_face is None:
        return F, np.array([0, F.shape[0]]), np.zeros(n_points, dtype=np.int64)
    order = np.argsort(part_of_face, kind="stable")
    counts = np.bincount(part_of_face, minlength=int(part_of_face.max()) + 1)
    return (np.ascontiguousarray(F[order]), np.concatenate([[0], np.cumsum(counts)]).astype(np.int64),
            np.asarray(part_of_point, dtype=np.int64))


def _part_vertices_and_edges(faces, face_start, n_vertices):
    """For faces sorted by part (``face_start`` (parts + 1,)): each face's edge opposite each
    corner (nf, 3), the edges (ne, 2) sorted by part, and each part's vertices and edges as
    ranges: ``part_vertices`` with ``vertex_start``, edges ``edge_start[k]:edge_start[k + 1]``."""
    parts = face_start.size - 1
    face_part = np.repeat(np.arange(parts), np.diff(face_start))
    sides = np.sort(np.stack([faces[:, [1, 2]], faces[:, [2, 0]], faces[:, [0, 1]]], axis=1)
                    .reshape(-1, 2), axis=1)
    edges, side_edge = np.unique(sides, axis=0, return_inverse=True)
    side_edge = side_edge.reshape(-1)
    edge_part = np.empty(edges.shape[0], dtype=np.int64)
    edge_part[side_edge] = np.repeat(face_part, 3)
    order = np.argsort(edge_part, kind="stable")
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    vertex_part = np.full(n_vertices, -1, dtype=np.int64)
    vertex_part[faces.reshape(-1)] = np.repeat(face_part, 3)
    used = np.flatnonzero(vertex_part >= 0)
    part_vertices = used[np.argsort(vertex_part[used], kind="stable")]

    def starts(of_part):
        return np.concatenate([[0], np.cumsum(np.bincount(of_part, minlength=parts))]).astype(np.int64)

    return (np.ascontiguousarray(rank[side_edge].reshape(-1, 3)), np.ascontiguousarray(edges[order]),
            part_vertices, starts(vertex_part[used]), starts(edge_part))


def mvc_weights(P, V, F, part_of_point=None, part_of_face=None):
    """Mean value coordinates (n, nv) of points P (n, 3) with respect to the closed mesh
    (V, F). With ``part_of_point`` (n,) and ``part_of_face`` (nf,), each point only sees the
    faces of its own part (a closed surface of several parts)."""
    P = np.ascontiguousarray(P, dtype=np.float64).reshape(-1, 3)
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    faces, start, part = _face_ranges(P.shape[0], F, part_of_point, part_of_face)
    face_edges, edges, part_vertices, vertex_start, edge_start = _part_vertices_and_edges(
        faces, start, V.shape[0])
    out = np.zeros((P.shape[0], V.shape[0]))
    _mvc_weights_kernel(P, V, faces, face_edges, edges, part, start, part_vertices, vertex_start,
                        edge_start, out)
    return out


def mean_value_coordinates(P, V, F):
    """3D mean value coordinates (n, nv) of points P (n, 3) with respect to a closed triangle
    mesh (V, F) (small meshes: a dense result). Rows sum to one and reproduce linear functions:
    ``lambda @ V == P``."""
    return mvc_weights(P, V, F)


def _closed_manifold(V, F):
    import igl

    if F.shape[0] < 4 or boundary_edge_count(F) != 0:
        return False
    return bool(igl.is_edge_manifold(np.ascontiguousarray(F, dtype=np.int64))[0])


#: A decimated boundary closes a gap (a slot, a fold) when this fraction of the surface's
#: samples have a point a quarter voxel outside the surface that the decimation covers while
#: the surface is met again within two voxels beyond it (:func:`closed_gap_fraction`).
#: Measured at 2,000 faces (2026-12-25): the family's forks 1.6-3.4%, the armadillo 0.12%, the
#: bunny 0.005%, Homer and the family's first bridge 0.
CLOSED_GAP_FRACTION = 0.0025
#: How far a boundary that closes gaps is refined: at most this many times the faces asked.
#: Twice the faces take a fork's MVC leak from 68.9% to 3.1%; the visibility graph's cost grows
#: with the square of the vertices.
MAX_REFINEMENT = 2


def closed_gap_fraction(V, F, U, G, spacing, count=20000, seed=1):
    """The fraction of area samples of (V, F) whose point a quarter of ``spacing`` off the
    surface, on its outside, is inside the closed surface (U, G) although (V, F) is met again
    within two ``spacing`` beyond it: (U, G) fills a gap of (V, F)."""
    from ..spheres import surface_samples
    from ..surface_queries import first_hits, winding_numbers

    P, N = surface_samples(V, F, count, seed)
    Q = np.vstack([P + 0.25 * spacing * N, P - 0.25 * spacing * N])
    directions = np.vstack([N, -N])
    outside = np.abs(winding_numbers(V, F, Q)) < 0.5
    covered = np.flatnonzero(outside & (np.abs(winding_numbers(U, G, Q)) > 0.5))
    face, t = first_hits(V, F, Q[covered], 2.0 * spacing * directions[covered])
    return float(np.sum((face >= 0) & (t <= 1.0)) / max(int(outside.sum()), 1))


def reduced_boundary(V, F, grid, boundary_faces):
    """A closed surface (BV, BF) of about ``boundary_faces`` triangles standing for (V, F):
    the surface itself decimated, when it is closed and stays closed with all its parts;
    otherwise the surface of the slit-aware voxel interior of ``grid``, decimated. A
    decimation that closes the surface's gaps (:data:`CLOSED_GAP_FRACTION`) is redone with
    twice the faces, up to :data:`MAX_REFINEMENT` times the faces asked."""
    from ..shapes import decimate

    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    if _closed_manifold(V, F):
        parts = lambda n, T: int(connected_parts(n, T)[np.unique(T)].max()) + 1  # noqa: E731
        whole, faces = parts(V.shape[0], F), int(boundary_faces)
        while True:
            if F.shape[0] <= faces:
                return V, F
            try:
                U, G = decimate(V, F, faces, closed=True)
            except Exception:  # decimation refuses some inputs: fall back to the voxel boundary
                break
            if boundary_edge_count(G) != 0 or parts(U.shape[0], G) != whole:
                break
            if (faces >= MAX_REFINEMENT * boundary_faces
                    or closed_gap_fraction(V, F, U, G, grid.spacing) <= CLOSED_GAP_FRACTION):
                return U, G
            faces *= 2
    return voxel_boundary(make_domain(grid, V, F), boundary_faces)


def voxel_boundary(domain, boundary_faces):
    """Closed surface (V, F) of the usable voxels, decimated to about ``boundary_faces``."""
    import igl
    from skimage.measure import marching_cubes

    g = domain.grid
    volume = np.pad(domain.usable.astype(np.float64), 1)
    mv, mf, _, _ = marching_cubes(volume, 0.5)
    mv = (mv - 1.0) * g.spacing + g.origin
    mf = mf[:, ::-1].astype(np.int64)  # outward orientation
    if mf.shape[0] > boundary_faces:
        try:
            U, G, _, _ = igl.decimate(mv, mf, int(boundary_faces))
            if G.shape[0] >= 4:
                return np.asarray(U), np.asarray(G, dtype=np.int64)
        except Exception:  # decimation refuses some non-manifold corner cases: keep the full one
            pass
    return mv, mf


def visible_between(V, F, A, B, samples=6, inside_threshold=0.4, chunk=200_000):
    """(k,) bool: whether the segments between points A (k, 3) and B (k, 3) of the surface
    (V, F) run inside it.

    Two tests, both needed: no triangle crossed between the ends (rays cast through libigl's
    AABB tree, :func:`~irbf_core.distances.grid.segments_clear`; samples along a segment can
    step over a slit), and the winding number above ``inside_threshold`` at ``samples`` points
    along it (a segment across a concavity crosses nothing yet runs outside, and a ray that
    grazes a mesh edge can miss both triangles). Segments along the surface (winding number
    1/2) count as inside. On a closed, consistently oriented surface, with at least
    :data:`LATTICE_MIN_QUERIES` segments times samples, the winding numbers come through a
    lattice (:func:`~irbf_core.surface_queries.lattice_winding_numbers`): most of them are
    looked up, and every one agrees with the computed value to libigl's accuracy, far inside
    the threshold's margin.
    """
    from ..surface_queries import lattice_winding_numbers, shared_winding_lattice, winding_numbers
    from .grid import segments_clear

    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    lattice = None
    if A.shape[0] * samples >= LATTICE_MIN_QUERIES and is_closed_and_oriented(F):
        lattice = shared_winding_lattice(V, F, LATTICE_RESOLUTION)

    def winding(Q):
        if lattice is None:
            return winding_numbers(V, F, Q)
        return lattice_winding_numbers(lattice, V, F, Q)

    ts = (np.arange(samples) + 1.0) / (samples + 1.0)
    # Middle first: a segment across a concavity is most often outside there. Each sample is
    # evaluated only for the segments that passed every test before it: the winding numbers
    # are most of the cost.
    ts = ts[np.argsort(np.abs(ts - 0.5), kind="stable")]
    out = np.zeros(A.shape[0], dtype=bool)
    eps = 1e-6
    for s in range(0, A.shape[0], chunk):
        a, b = A[s:s + chunk], B[s:s + chunk]
        d = b - a
        alive = np.flatnonzero(segments_clear(V, F, a + eps * d, b - eps * d))
        for t in ts:
            if alive.size == 0:
                break
            w = winding(a[alive] + t * d[alive])
            alive = alive[np.abs(w) > inside_threshold]
        out[s + alive] = True
    return out


def visibility_distances(BV, BF):
    """All-pairs shortest paths (nb, nb) through the segments between boundary vertices that
    run inside the surface (BV, BF) (:func:`visible_between`); ``inf`` between parts that do
    not connect."""
    n = BV.shape[0]
    I, J = np.triu_indices(n, 1)
    visible = visible_between(BV, BF, BV[I], BV[J])
    length = np.linalg.norm(BV[I] - BV[J], axis=1)
    D = np.full((n, n), np.inf)
    D[I[visible], J[visible]] = length[visible]
    D[J[visible], I[visible]] = length[visible]
    np.fill_diagonal(D, 0.0)
    # Floyd-Warshall: the graph is dense (in a convex part every pair sees the other), where
    # it beats Dijkstra from every vertex.
    _floyd_warshall(D)
    return D


@numba.njit(cache=True, parallel=True)
def _floyd_warshall(D):
    """All-pairs shortest paths of the dense symmetric length matrix ``D`` (n, n), in place
    (``inf``: no edge). The same sums and minima as scipy's Floyd-Warshall, so the same result
    to the bit, in a fifth of its time on 1,000 vertices; the rows of one pass are independent
    (row and column k do not change in pass k)."""
    n = D.shape[0]
    for k in range(n):
        through = D[k].copy()
        for i in numba.prange(n):
            d_ik = D[i, k]
            if d_ik == np.inf:
                continue
            row = D[i]
            for j in range(n):
                v = d_ik + through[j]
                if v < row[j]:
                    row[j] = v


def centre_visibility(centers, BV, BF):
    """(m, nb) bool: which boundary vertices each centre sees. A centre lies on the shape's
    surface, a little off the reduced boundary; it looks from its nearest point on the reduced
    boundary."""
    from ..surface_queries import nearest_points

    _, _, foot = nearest_points(BV, BF, centers)
    m, nb = centers.shape[0], BV.shape[0]
    I = np.repeat(np.arange(m), nb)
    J = np.tile(np.arange(nb), m)
    return visible_between(BV, BF, foot[I], BV[J]).reshape(m, nb)


def boundary_detours(centers, BV, G, visible, part_of_center, part_of_vertex):
    """Detours (nb, m): each centre's interior distance to every boundary vertex, less the
    straight line. The path leaves the centre to a vertex it sees, then follows the
    visibility graph's shortest paths ``G`` (nb, nb). Vertices of another part get
    :data:`UNREACHABLE`."""
    m, nb = centers.shape[0], BV.shape[0]
    straight = pairwise_distances(BV, centers)  # (nb, m)
    out = np.empty((nb, m))
    for j in range(m):
        seen = np.flatnonzero(visible[j])
        if seen.size == 0:  # sees nothing (a centre on a crease of the reduced boundary)
            seen = np.array([int(np.argmin(straight[:, j]))])
        reach = (straight[seen, j][:, None] + G[seen]).min(axis=0)
        detour = np.maximum(reach - straight[:, j], 0.0)
        other = part_of_vertex != part_of_center[j]
        out[:, j] = np.where(np.isfinite(detour) & ~other, detour, UNREACHABLE)
    return out


def boundary_detour_at(P, BV, BF, detours, part_of_vertex, part_of_point, chunk=2048):
    """Mean value interpolation (n, m) at points P (n, 3) of boundary detours (nb, m).

    Outside the reduced boundary (where decimation moved the surface inwards past a point)
    mean value weights extrapolate badly; there the interpolant is continued by its value at
    the nearest boundary point: the barycentric blend of that face.
    """
    import igl

    from ..surface_queries import nearest_points, winding_numbers

    part_of_face = part_of_vertex[BF[:, 0]]
    outside = np.abs(winding_numbers(BV, BF, P)) < 0.5
    out = np.empty((P.shape[0], detours.shape[1]))
    inside = np.flatnonzero(~outside)
    for s in range(0, inside.size, chunk):
        rows = inside[s:s + chunk]
        out[rows] = mvc_weights(P[rows], BV, BF, part_of_point[rows], part_of_face) @ detours
    rows = np.flatnonzero(outside)
    if rows.size:
        _, face, Q = nearest_points(BV, BF, P[rows])
        T = BV[BF[face]]
        bary = igl.barycentric_coordinates(Q, T[:, 0].copy(), T[:, 1].copy(), T[:, 2].copy())
        out[rows] = np.einsum("pk,pkm->pm", bary, detours[BF[face]])
    return np.maximum(out, 0.0)


class MVCDistance(DetourDistance):
    """Interior distance by barycentric coordinates (see the module docstring), on the voxel
    grid like the other volume methods: the mean value interpolation of the centres' boundary
    detours is evaluated at the usable voxels and stored as a detour field
    (:class:`DetourDistance`), which keeps straight paths exact and slits closed.

    Parameters
    ----------
    V, F : the surface in the unit frame.
    centers : (m, 3) float64 array
    grid : InteriorGrid
    progress : callable or None
    spheres : Spheres or None
        Paths through them reach parts thinner than a voxel.
    boundary_faces : int
        Size of the reduced boundary (the cost of the interpolation grows with it).
    domain : VoxelDomain or None
        The voxels to work on, made by :meth:`make_domain` when None (a cached one from
        :func:`irbf_core.precompute.precompute_domain`).
    """

    name = "mvc"
    #: The interpolation costs voxels x boundary faces: it runs on a grid of at most about
    #: this many inside voxels, as the heat method does (the same domain, made once).
    DOMAIN_VOXELS = 20000

    def __init__(self, V, F, centers, grid=None, progress=None, spheres=None, boundary_faces=2000,
                 domain=None):
        if grid is None:
            raise IRBFError("mvc needs the interior grid")
        V = np.asarray(V, dtype=np.float64)
        F = np.asarray(F, dtype=np.int64)
        self.centers = np.asarray(centers, dtype=np.float64)
        # Parts the coarser grid does not resolve go through the spheres.
        domain = self.make_domain(grid, V, F) if domain is None else domain
        BV, BF = (np.asarray(a) for a in reduced_boundary(V, F, grid, boundary_faces))
        BV, BF = BV.astype(np.float64), BF.astype(np.int64)
        if progress is not None:
            progress(0.05)
        part_of_vertex = connected_parts(BV.shape[0], BF)
        G = visibility_distances(BV, BF)
        if progress is not None:
            progress(0.4)
        visible = centre_visibility(self.centers, BV, BF)
        nearest = cKDTree(BV)
        detours = boundary_detours(self.centers, BV, G, visible,
                                   part_of_vertex[nearest.query(self.centers)[1]], part_of_vertex)
        P = domain.usable_centers()
        values = pairwise_distances(P, self.centers) + boundary_detour_at(
            P, BV, BF, detours, part_of_vertex, part_of_vertex[nearest.query(P)[1]])
        if progress is not None:
            progress(0.9)
        _, sources = source_voxels(domain, self.centers)
        values = values.T
        if spheres is not None:
            self.routes = route_through_spheres(values, self.centers, domain, spheres, V, F)
        self._set_detour(domain, values.astype(np.float32), sources)
        if progress is not None:
            progress(1.0)
