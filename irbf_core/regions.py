"""Regions of a triangle surface for handles: geodesic discs, one-ring growth and shrinkage,
and whole parts (a limb) cut off at their narrowest cross-section.

Distances are shortest paths on the surface: Dijkstra on a graph of the mesh edges plus, for
every two triangles sharing an edge, the straight path across them in their unfolded plane
(between their opposite corners, when it crosses the shared edge), together with the planar
wavefront update across each triangle of fast marching, which makes them exact on flat parts
of the surface. Edges alone overestimate diagonal distances on a regular grid by
up to 15%, and a disc would come out hexagonal. Vertices at the same position (texture seams of OBJ files) are one node,
so regions cross seams.
"""
from __future__ import annotations

import heapq

import numpy as np

from .errors import IRBFError

#: Default geodesic radius of a clicked handle: this share of the bounding-box diagonal, but at
#: least this many median edge lengths (a coarse mesh still gets a patch a few rings wide).
REGION_DIAGONAL_SHARE = 0.03
REGION_MIN_EDGES = 2.5
REGION_MAX_SHARE = 0.12


def _front(P, a, b, c, da, db):
    """Distance at corner c of triangle (a, b, c) from a planar front with distances ``da``
    at a and ``db`` at b (inf when the front does not cross edge ab towards c)."""
    ex, ey, ez = P[b, 0] - P[a, 0], P[b, 1] - P[a, 1], P[b, 2] - P[a, 2]
    l = np.sqrt(ex * ex + ey * ey + ez * ez)
    if l <= 0.0:
        return np.inf
    ux, uy, uz = ex / l, ey / l, ez / l
    rx, ry, rz = P[c, 0] - P[a, 0], P[c, 1] - P[a, 1], P[c, 2] - P[a, 2]
    cx = rx * ux + ry * uy + rz * uz
    px, py, pz = rx - cx * ux, ry - cx * uy, rz - cx * uz
    cy = np.sqrt(px * px + py * py + pz * pz)
    if cy <= 0.0:
        return np.inf
    sx = (da * da - db * db + l * l) / (2.0 * l)
    sy2 = da * da - sx * sx
    if sy2 < 0.0:
        return np.inf
    sy = -np.sqrt(sy2)
    cross = sx + (cx - sx) * (-sy) / (cy - sy)
    if cross < 0.0 or cross > l:
        return np.inf
    return np.sqrt((cx - sx) ** 2 + (cy - sy) ** 2)


def _dijkstra(indptr, indices, weights, nf_indptr, nf_faces, faces, P, seeds, offsets, limit,
              dist, known):
    """Distances from seed nodes (each starting at its offset) up to ``limit``: Dijkstra over
    the CSR graph, with the fast-marching update across every triangle whose other two corners
    are known (exact for a point source on flat parts). ``dist`` (n,) must be inf and ``known``
    False everywhere; both are left so. Returns the reached nodes and their distances, nearest
    first. Compiled by numba (:func:`_dijkstra_kernel`)."""
    heap = [(0.0, np.int64(0))]
    heap.pop()
    touched = []
    for s in range(seeds.shape[0]):
        v = seeds[s]
        if offsets[s] < dist[v] and offsets[s] <= limit:
            if dist[v] == np.inf:
                touched.append(np.int64(v))
            dist[v] = offsets[s]
            heapq.heappush(heap, (offsets[s], np.int64(v)))
    out_v = []
    out_d = []
    while len(heap) > 0:
        d, v = heapq.heappop(heap)
        if known[v] or d > dist[v]:
            continue
        known[v] = True
        out_v.append(v)
        out_d.append(d)
        for e in range(indptr[v], indptr[v + 1]):
            u = indices[e]
            nd = d + weights[e]
            if not known[u] and nd < dist[u] and nd <= limit:
                if dist[u] == np.inf:
                    touched.append(np.int64(u))
                dist[u] = nd
                heapq.heappush(heap, (nd, np.int64(u)))
        for k in range(nf_indptr[v], nf_indptr[v + 1]):
            f = nf_faces[k]
            for j in range(3):
                if faces[f, j] == v:
                    x = faces[f, (j + 1) % 3]
                    y = faces[f, (j + 2) % 3]
            for pair in range(2):
                if pair == 1:
                    x, y = y, x
                if known[x] and not known[y]:
                    nd = _front(P, v, x, y, d, dist[x])
                    if nd < dist[y] and nd <= limit:
                        if dist[y] == np.inf:
                            touched.append(np.int64(y))
                        dist[y] = nd
                        heapq.heappush(heap, (nd, np.int64(y)))
    for i in range(len(touched)):
        dist[touched[i]] = np.inf
        known[touched[i]] = False
    ids = np.empty(len(out_v), dtype=np.int64)
    ds = np.empty(len(out_v), dtype=np.float64)
    for i in range(len(out_v)):
        ids[i] = out_v[i]
        ds[i] = out_d[i]
    return ids, ds


def _dijkstra_kernel():
    """:func:`_dijkstra` compiled (numba, cached on disk), built on first use."""
    global _DIJKSTRA
    if _DIJKSTRA is None:
        import numba

        global _front
        _front = numba.njit(cache=True)(_front)
        _DIJKSTRA = numba.njit(cache=True)(_dijkstra)
    return _DIJKSTRA


_DIJKSTRA = None


def _weld(V):
    """Representative node (n,) of each vertex: vertices at the same position share one."""
    _, first, rep = np.unique(np.ascontiguousarray(V), axis=0, return_index=True, return_inverse=True)
    return rep.reshape(-1), first.size


def _unfolded_across(P, a, b, c, d):
    """Length (k,) of the straight path from c to d across edge (a, b) of the two triangles
    (a, b, c) and (b, a, d) unfolded into one plane, and whether it crosses the edge (k,)."""
    e = P[b] - P[a]
    length = np.linalg.norm(e, axis=1)
    ok = length > 0
    u = e / np.where(ok, length, 1.0)[:, None]
    rc, rd = P[c] - P[a], P[d] - P[a]
    tc, td = np.einsum("ij,ij->i", rc, u), np.einsum("ij,ij->i", rd, u)
    hc = np.linalg.norm(rc - tc[:, None] * u, axis=1)
    hd = np.linalg.norm(rd - td[:, None] * u, axis=1)
    across = np.sqrt((tc - td) ** 2 + (hc + hd) ** 2)
    h = hc + hd
    crossing = tc + (td - tc) * hc / np.where(h > 0, h, 1.0)
    ok &= (h > 0) & (crossing >= 0) & (crossing <= length)
    return across, ok


class SurfaceGraph:
    """Shortest paths on a triangle surface.

    Parameters
    ----------
    V : (n, 3) float array
    F : (f, 3) int array

    Attributes
    ----------
    rep : (n,) int64 array
        Node of each vertex (coincident vertices share one).
    adjacency : scipy.sparse.csr_matrix
        (nodes, nodes) mesh-edge adjacency (one ring), for growth and components.
    """

    def __init__(self, V, F):
        from scipy import sparse
        from scipy.spatial import cKDTree

        self.V = np.asarray(V, dtype=np.float64)
        self.F = np.asarray(F, dtype=np.int64)
        self.n = self.V.shape[0]
        self.rep, self.n_nodes = _weld(self.V)
        P = np.zeros((self.n_nodes, 3))
        P[self.rep] = self.V
        self.P = P
        Fn = self.rep[self.F]
        Fn = Fn[(Fn[:, 0] != Fn[:, 1]) & (Fn[:, 1] != Fn[:, 2]) & (Fn[:, 2] != Fn[:, 0])]
        self.faces = Fn
        # Half-edges (a, b) with the opposite corner c of their triangle.
        a = Fn.reshape(-1)
        b = np.roll(Fn, -1, axis=1).reshape(-1)
        c = np.roll(Fn, -2, axis=1).reshape(-1)
        lo, hi = np.minimum(a, b), np.maximum(a, b)
        key = lo * self.n_nodes + hi
        order = np.argsort(key, kind="stable")
        key_sorted = key[order]
        starts = np.flatnonzero(np.r_[True, key_sorted[1:] != key_sorted[:-1]])
        counts = np.diff(np.r_[starts, key_sorted.size])
        ue_lo, ue_hi = lo[order[starts]], hi[order[starts]]
        edge_len = np.linalg.norm(P[ue_lo] - P[ue_hi], axis=1)
        self.edge_lengths = edge_len
        # Manifold interior edges: exactly two triangles; the path across them.
        pair = counts == 2
        first, second = order[starts[pair]], order[starts[pair] + 1]
        across, ok = _unfolded_across(P, a[first], b[first], c[first], c[second])
        rows = [ue_lo, c[first][ok]]
        cols = [ue_hi, c[second][ok]]
        w = [edge_len, across[ok]]
        rows, cols, w = np.concatenate(rows), np.concatenate(cols), np.concatenate(w)
        keep = rows != cols
        rows, cols, w = rows[keep], cols[keep], w[keep]
        # A pair of nodes linked twice keeps the shorter path.
        W = _min_duplicates(np.r_[rows, cols], np.r_[cols, rows], np.r_[w, w], self.n_nodes)
        self._indptr = W.indptr.astype(np.int64)
        self._indices = W.indices.astype(np.int64)
        self._weights = W.data.astype(np.float64)
        A = sparse.coo_matrix((np.ones(2 * ue_lo.size), (np.r_[ue_lo, ue_hi], np.r_[ue_hi, ue_lo])),
                              shape=(self.n_nodes, self.n_nodes)).tocsr()
        A.data[:] = 1.0
        self.adjacency = A
        self._dist = np.full(self.n_nodes, np.inf)
        self._known = np.zeros(self.n_nodes, dtype=np.bool_)
        self._tree = cKDTree(P)
        # Triangles around each node (for the wavefront refinement of a region).
        corner_nodes = Fn.reshape(-1)
        order = np.argsort(corner_nodes, kind="stable")
        self._nf_faces = (order // 3).astype(np.int64)
        self._nf_indptr = np.searchsorted(corner_nodes[order], np.arange(self.n_nodes + 1))
        # Area around each node (a third of its triangles'), for part sizes.
        area = 0.5 * np.linalg.norm(np.cross(P[Fn[:, 1]] - P[Fn[:, 0]], P[Fn[:, 2]] - P[Fn[:, 0]]), axis=1)
        self.node_area = np.bincount(Fn.reshape(-1), np.repeat(area / 3.0, 3), minlength=self.n_nodes)

    # ------------------------------------------------------------------ conversions
    def nodes_to_vertices(self, nodes):
        """Vertex ids (sorted) of a set of nodes."""
        mask = np.zeros(self.n_nodes, dtype=bool)
        mask[np.asarray(nodes, dtype=np.int64)] = True
        return np.flatnonzero(mask[self.rep])

    def vertices_to_mask(self, vertices):
        """Node mask (nodes,) of a set of vertex ids."""
        mask = np.zeros(self.n_nodes, dtype=bool)
        mask[self.rep[np.asarray(vertices, dtype=np.int64)]] = True
        return mask

    def nearest_node(self, point):
        return int(self._tree.query(np.asarray(point, dtype=np.float64).reshape(3))[1])

    def diagonal(self):
        return float(np.linalg.norm(np.ptp(self.V, axis=0)))

    # ------------------------------------------------------------------ distances
    def distances_from_point(self, point, limit=np.inf):
        """Geodesic distances from a point on (or near) the surface.

        The walk starts at the corners of the triangles around the nearest vertex, each at
        its straight-line distance from the point.

        Returns
        -------
        nodes : (k,) int64 array
            Nodes within ``limit``, nearest first.
        distances : (k,) float64 array
        """
        point = np.asarray(point, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(point)):
            raise IRBFError("a region needs a finite point")
        v = self.nearest_node(point)
        ring = np.r_[v, self._indices[self._indptr[v]:self._indptr[v + 1]]]
        offsets = np.linalg.norm(self.P[ring] - point, axis=1)
        return self.distances_from_nodes(ring, offsets, limit)

    def distances_from_nodes(self, seeds, offsets=None, limit=np.inf):
        """Geodesic distances from seed nodes (each starting at its offset, default 0)."""
        seeds = np.asarray(seeds, dtype=np.int64).reshape(-1)
        offsets = np.zeros(seeds.size) if offsets is None else np.asarray(offsets, dtype=np.float64)
        return _dijkstra_kernel()(self._indptr, self._indices, self._weights, self._nf_indptr,
                                  self._nf_faces, self.faces, self.P, seeds, offsets, float(limit),
                                  self._dist, self._known)

    def distance_field(self, seeds):
        """Distances (nodes,) from seed nodes to every node (inf where unreachable)."""
        ids, d = self.distances_from_nodes(seeds)
        out = np.full(self.n_nodes, np.inf)
        out[ids] = d
        return out


def _min_duplicates(rows, cols, w, n):
    """CSR matrix of (rows, cols) -> w keeping the smallest weight of duplicate entries."""
    from scipy import sparse

    key = rows * n + cols
    order = np.lexsort((w, key))
    key, rows, cols, w = key[order], rows[order], cols[order], w[order]
    first = np.r_[True, key[1:] != key[:-1]]
    return sparse.csr_matrix((w[first], (rows[first], cols[first])), shape=(n, n))


# ---------------------------------------------------------------------- regions
def default_region_radius(graph, point=None):
    """A clicked handle's geodesic radius: :data:`REGION_DIAGONAL_SHARE` of the diagonal, at
    least :data:`REGION_MIN_EDGES` median edge lengths, and, at a ``point``, enough to take the
    whole ring of triangles around its nearest vertex (a closed patch on a coarse mesh), at
    most :data:`REGION_MAX_SHARE` of the diagonal."""
    median_edge = float(np.median(graph.edge_lengths)) if graph.edge_lengths.size else 0.0
    r = max(REGION_DIAGONAL_SHARE * graph.diagonal(), REGION_MIN_EDGES * median_edge)
    if point is not None:
        v = graph.nearest_node(point)
        ring = graph.adjacency.indices[graph.adjacency.indptr[v]:graph.adjacency.indptr[v + 1]]
        if ring.size:
            reach = np.linalg.norm(graph.P[ring] - np.asarray(point, dtype=np.float64), axis=1)
            r = max(r, 1.05 * float(reach.max()))
    return min(r, REGION_MAX_SHARE * graph.diagonal())


def geodesic_disc(graph, point, radius):
    """Vertex ids (sorted) within geodesic ``radius`` of ``point`` (at least its nearest)."""
    if not np.isfinite(radius) or radius < 0:
        raise IRBFError("a region needs a non-negative radius")
    nodes, _ = graph.distances_from_point(point, radius)
    if nodes.size == 0:
        nodes = np.array([graph.nearest_node(point)])
    return graph.nodes_to_vertices(nodes)


def grow_region(graph, vertices, rings=1):
    """The region and its neighbours, ``rings`` times (vertex ids, sorted)."""
    mask = graph.vertices_to_mask(vertices)
    for _ in range(int(rings)):
        mask = mask | (graph.adjacency @ mask.astype(np.float64) > 0)
    return np.flatnonzero(mask[graph.rep])


def shrink_region(graph, vertices, rings=1):
    """The region without its outer ring, ``rings`` times (vertex ids, sorted; may be empty)."""
    mask = graph.vertices_to_mask(vertices)
    for _ in range(int(rings)):
        outside = (~mask).astype(np.float64)
        mask = mask & ~(graph.adjacency @ outside > 0)
    return np.flatnonzero(mask[graph.rep])


# ---------------------------------------------------------------------- whole parts
#: Candidate cuts tried between the click and the body.
PART_LEVELS = 64
#: A part covers less than this share of the surface (what is left is the body).
PART_MAX_SHARE = 1.0 / 3.0
#: A part is longer than it is wide: its cut's ``length**2 / area`` is below this (a cylinder
#: of radius r and length L with a cap gives 2 pi r / (L + r), a lone cap 2 pi).
PART_MAX_RATIO = np.pi


def body_node(graph, seed):
    """The middle of the component of ``seed``: the node whose larger distance to the two ends
    of a longest path (found by a double sweep) is smallest."""
    d0 = graph.distance_field([seed])
    reach = np.isfinite(d0)
    a = int(np.argmax(np.where(reach, d0, -1.0)))
    da = graph.distance_field([a])
    b = int(np.argmax(np.where(reach, da, -1.0)))
    db = graph.distance_field([b])
    return int(np.argmin(np.where(reach, np.maximum(da, db), np.inf)))


def tip_node(graph, start, values):
    """Climb ``values`` (the distance from the body) from ``start`` to a local maximum: the tip
    of the limb the start lies on."""
    indptr, indices = graph.adjacency.indptr, graph.adjacency.indices
    v = int(start)
    while True:
        ring = indices[indptr[v]:indptr[v + 1]]
        if ring.size == 0:
            return v
        u = int(ring[np.argmax(values[ring])])
        if values[u] <= values[v]:
            return v
        v = u


def _level_cut(graph, values, t, region_nodes):
    """Length of the level set {values = t} on the triangles that touch ``region_nodes``."""
    F = graph.faces
    fv = values[F]
    above = fv > t
    crossing = above.any(axis=1) & ~above.all(axis=1)
    touches = region_nodes[F].any(axis=1)
    faces = F[crossing & touches]
    if faces.size == 0:
        return 0.0
    fv = values[faces]
    P = graph.P
    points = []
    for i, j in ((0, 1), (1, 2), (2, 0)):
        vi, vj = fv[:, i], fv[:, j]
        cut = (vi > t) != (vj > t)
        s = np.where(cut, (t - vi) / np.where(vj != vi, vj - vi, 1.0), np.nan)
        points.append(P[faces[:, i]] + s[:, None] * (P[faces[:, j]] - P[faces[:, i]]))
    points = np.stack(points, axis=1)  # (k, 3 edges, 3); exactly two edges are cut
    valid = ~np.isnan(points[:, :, 0])
    two = points[valid].reshape(-1, 2, 3)
    return float(np.linalg.norm(two[:, 0] - two[:, 1], axis=1).sum())


def part_at(graph, point, body=None):
    """The part of the surface (a limb, the tail, the head) that ``point`` lies on, cut off
    where it is narrowest for its size.

    From the click, climbing the geodesic distance from the body (the middle of the surface,
    :func:`body_node`, unless given) leads to the tip of the part. Level sets of the distance
    from the tip are rings across the part; the piece inside a ring holds the tip (and must
    hold the click). Of the rings between the click and the body whose piece covers less than
    :data:`PART_MAX_SHARE` of the surface, the cut is the one with the smallest ``length**2 / area`` of its piece:
    it falls along a uniform limb (the piece lengthens, the ring does not) and jumps where the
    limb meets the body (the ring widens), while near the tip it is large (a small cap). A
    piece is only a part when that ratio is below :data:`PART_MAX_RATIO` (longer than wide).

    Parameters
    ----------
    graph : SurfaceGraph
    point : (3,) array
        On (or near) the surface.
    body : (3,) array or None

    Returns
    -------
    (k,) int64 array
        Vertex ids of the part, sorted.

    Raises
    ------
    IRBFError
        When no part stands out between the point and the body (a click on the body).
    """
    from scipy import sparse
    from scipy.sparse.csgraph import connected_components

    click = graph.nearest_node(point)
    center = body_node(graph, click) if body is None else graph.nearest_node(body)
    from_body = graph.distance_field([center])
    tip = tip_node(graph, click, from_body)
    from_tip = graph.distance_field([tip])
    reach = np.isfinite(from_tip)
    total_area = graph.node_area[reach].sum()
    lo, hi = from_tip[click], from_tip[center]
    if not np.isfinite(hi) or hi <= lo:
        raise IRBFError("no part stands out here: click on a limb, away from the body")
    A = graph.adjacency.tocoo()
    best = None
    for t in np.linspace(lo, hi, PART_LEVELS + 2)[1:-1]:
        inside = reach & (from_tip < t)
        keep = inside[A.row] & inside[A.col]
        sub = sparse.csr_matrix((np.ones(int(keep.sum())), (A.row[keep], A.col[keep])),
                                shape=A.shape)
        _, labels = connected_components(sub, directed=False)
        region = inside & (labels == labels[tip])
        area = graph.node_area[region].sum()
        if area >= PART_MAX_SHARE * total_area:
            break  # further rings only cut off more
        if not region[click]:
            continue
        length = _level_cut(graph, -from_tip, -t, region)
        if length <= 0 or area <= 0:
            continue
        score = length ** 2 / area
        if best is None or score < best[0]:
            best = (score, region)
    if best is None or best[0] >= PART_MAX_RATIO:
        raise IRBFError("no part stands out here: click on a limb, away from the body")
    return graph.nodes_to_vertices(np.flatnonzero(best[1]))
