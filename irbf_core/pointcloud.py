"""Point clouds: normals, their orientation, point areas, and the surface a cloud encloses.

A cloud has no faces, so the pipeline's geometric steps (voxel interior, spheres, the
distances' inside tests) run on a *support surface* reconstructed from it: the 1/2 level set
of the fast winding number of the oriented points (Barill, Dickson, Schmidt, Levin & Jacobson,
*Fast Winding Numbers for Soups and Clouds*, 2018) on a grid, by marching cubes. The points
themselves are what is posed.

Normals, when the file has none, come from principal component analysis of each point's
nearest neighbours and are oriented in three passes: along a minimum spanning tree of the
neighbour graph (Hoppe et al. 1992) that keeps to the surface; then region by region, where an
outside test that needs no orientation (the cells reached from the border of a voxel shell of
the points) says which way they point, optimised over the tree of regions; and last each
connected part by the winding number of its normals, which is +1 inside for outward normals.
"""
from __future__ import annotations

import numba
import numpy as np
from scipy import sparse
from scipy.sparse import csgraph
from scipy.spatial import cKDTree

from .errors import IRBFError

#: Neighbours of a point for its normal (principal component analysis).
NORMAL_NEIGHBOURS = 12
#: Neighbours of a point for its area and the orientation graph.
AREA_NEIGHBOURS = 8
#: Fewer points than this cannot be given normals and an inside.
MIN_POINTS = 16
#: Grid cells along the longest side of the winding-number grid of the support surface.
SUPPORT_RESOLUTION = 96
#: Taubin smoothing iterations of the reconstructed surface: the grid's noise otherwise reads
#: as thin detail, and the spheres' coverage rule fills it with small spheres (203 spheres
#: for a capsule of 3000 points where its mesh has 51; 68 after 10 iterations).
SMOOTHING_ITERATIONS = 10
#: Fast winding number of points on the support's grid: (Taylor order, Barnes-Hut beta).
#: libigl's default (2, 2.0) is accurate to 1% on a sphere of 3000 points; (1, 2.0) to 5%
#: at the centre, in about half the time.
GRID_WINDING = (1, 2.0)
#: Points of each connected part whose winding numbers decide which way its normals point.
VOTES = 2000
#: Samples ahead of and behind each point in the outside test of :func:`outside_votes`, and the
#: most cells along the longest side of its grid.
VOTE_STEPS = 4
VOTE_MAX_CELLS = 160
#: Spanning-tree edges heavier than this split the normals into regions; a region disagreeing
#: with a neighbour costs this many votes per point of the smaller one
#: (:func:`region_orientation`). Chosen on the shared meshes' vertices (docs/objects.md).
REGION_CUT = 0.3
REGION_LINK = 6.0
#: Grid nodes within this many cells of a point get their own winding number; the rest of the
#: grid, where no surface passes, takes the value of its connected region (one query each).
BAND_CELLS = 3


def unique_points(P):
    """Distinct points of ``P`` (n, 3): ``U`` (u, 3) in order of first appearance and
    ``inverse`` (n,) with ``U[inverse] == P``."""
    P = np.asarray(P, dtype=np.float64)
    _, first, inverse = np.unique(P, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(first)
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return P[first[order]], rank[inverse.reshape(-1)]


def nearest_neighbours(P, k):
    """Distances (n, k) and indices (n, k) of each point's ``k`` nearest other points."""
    P = np.asarray(P, dtype=np.float64)
    k = min(int(k), P.shape[0] - 1)
    dist, idx = cKDTree(P).query(P, k + 1)
    return dist[:, 1:], idx[:, 1:]


def point_spacing(P, k=AREA_NEIGHBOURS):
    """Per point the distance (n,) to its ``k``-th nearest neighbour."""
    dist, _ = nearest_neighbours(P, k)
    return dist[:, -1]


def point_areas(P, k=AREA_NEIGHBOURS):
    """Area (n,) each point stands for: a disc through its ``k``-th neighbour holds about
    ``k`` points, so ``A = pi r_k^2 / k``."""
    r = point_spacing(P, k)
    return np.pi * r * r / min(k, P.shape[0] - 1)


def estimate_normals(P, k=NORMAL_NEIGHBOURS):
    """Unit normals (n, 3), unoriented: the direction of least variance of each point's
    ``k`` nearest neighbours and itself."""
    P = np.asarray(P, dtype=np.float64)
    _, idx = nearest_neighbours(P, k)
    X = np.concatenate([P[:, None, :], P[idx]], axis=1)
    X = X - X.mean(axis=1, keepdims=True)
    C = np.einsum("nki,nkj->nij", X, X)
    _, vectors = np.linalg.eigh(C)
    return vectors[:, :, 0].copy()


@numba.njit(cache=True)
def _propagate_signs(order, predecessors, flip_edge, sign):
    """``sign[v] = sign[parent] * flip_edge[v]`` along a breadth-first order of a forest."""
    for v in order:
        p = predecessors[v]
        if p >= 0:
            sign[v] = sign[p] * flip_edge[v]


def spanning_tree_orientation(P, N, k=AREA_NEIGHBOURS):
    """Normals (n, 3) turned consistently along a minimum spanning tree of the ``k``-nearest
    neighbour graph (Hoppe et al.): each normal takes the side of its parent in the tree.

    An edge weighs ``1 - |n_i . n_j|`` plus how far it leaves both tangent planes
    (``|d . n_i| + |d . n_j|`` for its unit direction d), so the tree follows the surface
    rather than jumping across a thin part, where the two sides' normals are parallel too.
    Each connected part keeps the sign of its first point.

    Returns
    -------
    N : (n, 3) float64 array
    parts : (n,) int array
        Connected part of each point.
    tree : scipy.sparse.csr_matrix
        The spanning tree, symmetric, with the edge weights.
    """
    P = np.asarray(P, dtype=np.float64)
    N = np.asarray(N, dtype=np.float64)
    n = P.shape[0]
    _, idx = nearest_neighbours(P, k)
    rows = np.repeat(np.arange(n), idx.shape[1])
    cols = idx.reshape(-1)
    d = P[cols] - P[rows]
    d /= np.maximum(np.linalg.norm(d, axis=1, keepdims=True), 1e-300)
    weight = (1.0 - np.abs(np.einsum("ij,ij->i", N[rows], N[cols])) + 1e-6
              + np.abs(np.einsum("ij,ij->i", d, N[rows])) + np.abs(np.einsum("ij,ij->i", d, N[cols])))
    graph = sparse.coo_matrix((weight, (rows, cols)), shape=(n, n)).tocsr()
    graph = graph.maximum(graph.T)
    tree = csgraph.minimum_spanning_tree(graph)
    tree = (tree + tree.T).tocsr()
    n_parts, labels = csgraph.connected_components(tree, directed=False)
    roots = np.unique(labels, return_index=True)[1]
    sign = np.ones(n)
    predecessors = np.full(n, -1, dtype=np.int64)
    orders = []
    for root in roots:
        order, pred = csgraph.breadth_first_order(tree, int(root), directed=False)
        predecessors[order[1:]] = pred[order[1:]]
        orders.append(order)
    order = np.concatenate(orders).astype(np.int64)
    has_parent = predecessors >= 0
    flip_edge = np.ones(n)
    parent = predecessors[has_parent]
    flip_edge[has_parent] = np.sign(np.einsum("ij,ij->i", N[has_parent], N[parent]) + 1e-300)
    _propagate_signs(order, predecessors, flip_edge, sign)
    return N * sign[:, None], labels, tree


def outside_votes(P, N, steps=VOTE_STEPS, max_cells=VOTE_MAX_CELLS):
    """How much each normal of ``P`` (n, 3) points out, by a test that needs no orientation:
    (n,) float, from -2 ``steps`` (in) to +2 ``steps`` (out), 0 when undecided.

    The cells a point falls in, grown by one, make a shell (cells about as large as the
    points' spacing, its 90th percentile); the cells reached from the grid's border without
    crossing it are outside. Each normal scores +1 for every sample ``t`` cells ahead of its
    point that is outside and -1 for every one behind (t = 1 .. ``steps``).
    """
    from scipy import ndimage

    P = np.asarray(P, dtype=np.float64)
    lo, hi = P.min(axis=0), P.max(axis=0)
    cell = max(float(np.quantile(point_spacing(P), 0.9)), float((hi - lo).max()) / max_cells, 1e-300)
    pad = steps + 2
    shape = np.ceil((hi - lo) / cell).astype(int) + 1 + 2 * pad
    origin = lo - pad * cell
    shell = np.zeros(tuple(shape), dtype=bool)
    shell[tuple(np.floor((P - origin) / cell).astype(np.int64).T)] = True
    shell = ndimage.binary_dilation(shell)
    labels, _ = ndimage.label(~shell)
    outside = labels == labels[0, 0, 0]
    score = np.zeros(P.shape[0])
    for t in range(1, steps + 1):
        for side in (1.0, -1.0):
            q = np.floor((P + side * t * cell * N - origin) / cell).astype(np.int64)
            q = np.clip(q, 0, shape - 1)
            score += side * outside[tuple(q.T)]
    return score


def region_orientation(N, tree, votes, cut=REGION_CUT, link=REGION_LINK):
    """Normals (n, 3) with whole regions flipped where the ``votes`` (n,) say they point in.

    The spanning tree's edges heavier than ``cut`` (a crease, a thin part's rim) split it into
    regions of smooth, consistently turned normals, themselves linked as a tree. Each region
    takes the sign that best agrees with the sum of its points' votes and with its neighbours,
    a disagreement with a neighbour costing ``link`` times the smaller region's point count:
    the exact optimum over the region tree, by dynamic programming. A flipped region (the
    spanning tree crossed a thin part once) is then turned back as a whole, and a small region
    with a few wrong votes follows its neighbours.
    """
    n = N.shape[0]
    t = tree.tocoo()
    keep = t.data <= cut
    smooth = sparse.coo_matrix((np.ones(int(keep.sum())), (t.row[keep], t.col[keep])), shape=(n, n))
    n_regions, region = csgraph.connected_components(smooth, directed=False)
    vote = np.bincount(region, weights=votes, minlength=n_regions)
    size = np.bincount(region, minlength=n_regions).astype(np.float64)
    across = ~keep & (t.row < t.col)
    a, b = region[t.row[across]], region[t.col[across]]
    links = sparse.coo_matrix((np.ones(a.size), (a, b)), shape=(n_regions, n_regions)).tocsr()
    links = links.maximum(links.T)
    sign = np.ones(n_regions)
    best = np.column_stack([vote, -vote])  # value of the subtree with sign +1, -1
    _, components = csgraph.connected_components(links, directed=False)
    for root in np.unique(components, return_index=True)[1]:
        order, pred = csgraph.breadth_first_order(links, int(root), directed=False)
        for r in order[:0:-1]:
            p = pred[r]
            bonus = link * min(size[r], size[p])
            best[p, 0] += max(best[r, 0] + bonus, best[r, 1])
            best[p, 1] += max(best[r, 1] + bonus, best[r, 0])
        sign[root] = 1.0 if best[root, 0] >= best[root, 1] else -1.0
        for r in order[1:]:
            p = pred[r]
            bonus = link * min(size[r], size[p])
            same, other = (0, 1) if sign[p] > 0 else (1, 0)
            sign[r] = sign[p] if best[r, same] + bonus >= best[r, other] else -sign[p]
    return N * sign[region][:, None]


def winding_number(P, N, A, Q, fast=False):
    """Fast winding number (q,) at ``Q`` (q, 3) of points ``P`` (n, 3) with outward unit
    normals ``N`` (n, 3) and areas ``A`` (n,): about 1 inside, 0 outside (-1 inside for
    inward normals). ``fast``: the grid's cheaper expansion (:data:`GRID_WINDING`)."""
    import igl

    order, beta = GRID_WINDING if fast else (2, 2.0)
    return igl.fast_winding_number(np.ascontiguousarray(P, dtype=np.float64),
                                   np.ascontiguousarray(N, dtype=np.float64),
                                   np.ascontiguousarray(A, dtype=np.float64),
                                   np.ascontiguousarray(Q, dtype=np.float64),
                                   expansion_order=order, beta=beta)


def orient_outwards(P, N, A=None, parts=None, step=None, votes=VOTES):
    """Normals (n, 3) of ``P`` (n, 3) turned, part by part, to point out of the shape they
    enclose.

    The winding number of the cloud with its normals as given is far from 0 inside: +1 for
    outward normals, -1 for inward ones. So the sum of its values just behind and just in
    front of the points of a connected part (``parts``, a label per point; ``votes`` points of
    each are asked) says which way that part's normals point, and a part whose sum is mostly
    negative is flipped whole. The normals must be consistent within a part: a single normal,
    or a region, turned the other way is not seen by this test (its neighbours' field turns
    with it), see :func:`region_orientation`.

    Parameters
    ----------
    A : (n,) array or None
        Point areas (:func:`point_areas` by default).
    step : (n,) array or None
        How far in front of and behind each point to look; twice its neighbour spacing by
        default.
    votes : int
        Points per part that decide its sign.
    """
    P = np.asarray(P, dtype=np.float64)
    N = np.array(N, dtype=np.float64)
    n = P.shape[0]
    A = point_areas(P) if A is None else A
    step = 2.0 * point_spacing(P) if step is None else np.asarray(step, dtype=np.float64)
    step = np.maximum(step, 1e-12)[:, None]

    def behind_and_ahead(ids):
        w = winding_number(P, N, A, np.vstack([P[ids] - step[ids] * N[ids],
                                               P[ids] + step[ids] * N[ids]]), fast=True)
        return w[:ids.size], w[ids.size:]

    parts = np.zeros(n, dtype=np.int64) if parts is None else np.asarray(parts)
    rng = np.random.default_rng(0)
    order = rng.permutation(n)
    # up to ``votes`` points of each part, drawn at random
    rank = np.empty(n, dtype=np.int64)
    ranked = order[np.argsort(parts[order], kind="stable")]
    starts = np.searchsorted(parts[ranked], parts[ranked], side="left")
    rank[ranked] = np.arange(n) - starts
    voters = np.flatnonzero(rank < votes)
    behind, ahead = behind_and_ahead(voters)
    vote = np.bincount(parts[voters], weights=np.sign(behind + ahead), minlength=int(parts.max()) + 1)
    N *= np.where(vote[parts] < 0, -1.0, 1.0)[:, None]
    return N


def oriented_normals(P, k=NORMAL_NEIGHBOURS):
    """Outward unit normals (n, 3) for a cloud without any: estimated by principal component
    analysis, turned consistently along a spanning tree, regions flipped back where a test of
    the outside says so (:func:`region_orientation`), and each connected part turned out by
    its winding number (:func:`orient_outwards`)."""
    N = estimate_normals(P, k)
    N, parts, tree = spanning_tree_orientation(P, N)
    N = region_orientation(N, tree, outside_votes(P, N))
    return orient_outwards(P, N, parts=parts)


def winding_grid(P, N, A, resolution=SUPPORT_RESOLUTION, pad=3, band=BAND_CELLS):
    """The cloud's winding number on a grid over its bounding box.

    The surface passes near the points, so only the nodes within ``band`` cells of a point
    (at least twice the points' spacing) are evaluated one by one; every connected region of the other nodes lies wholly inside or
    wholly outside and takes the (rounded) winding number of a few of its nodes.

    Returns
    -------
    origin : (3,) float64 array
        Position of node (0, 0, 0).
    spacing : float
    W : (nx, ny, nz) float64 array
    """
    from scipy import ndimage

    P = np.asarray(P, dtype=np.float64)
    lo, hi = P.min(axis=0), P.max(axis=0)
    spacing = float((hi - lo).max()) / int(resolution)
    shape = np.maximum(np.ceil((hi - lo) / spacing).astype(int), 1) + 1 + 2 * pad
    origin = 0.5 * (lo + hi) - 0.5 * spacing * (shape - 1)
    near = np.zeros(tuple(shape), dtype=bool)
    cells = np.clip(np.rint((P - origin) / spacing).astype(np.int64), 0, shape - 1)
    near[tuple(cells.T)] = True
    # The band must close over the gaps between points, whatever their spacing.
    gap = float(np.median(point_spacing(P[:: max(1, P.shape[0] // 5000)]))) if P.shape[0] > 8 else 0.0
    band = max(int(band), int(np.ceil(2.0 * gap / spacing)))
    near = ndimage.binary_dilation(near, ndimage.generate_binary_structure(3, 3), iterations=band)
    W = np.zeros(tuple(shape))
    ijk = np.argwhere(near)
    W[near] = winding_number(P, N, A, origin + spacing * ijk, fast=True)
    labels, count = ndimage.label(~near)
    if count:
        far = np.argwhere(labels > 0)
        lab = labels[tuple(far.T)]
        order = np.argsort(lab, kind="stable")
        first = np.searchsorted(lab[order], np.arange(1, count + 1))
        picks = np.concatenate([order[first[c]:(first[c + 1] if c + 1 < count else lab.size)][:8]
                                for c in range(count)])
        w = winding_number(P, N, A, origin + spacing * far[picks], fast=True)
        value = np.zeros(count + 1)
        sums = np.bincount(lab[picks], weights=w, minlength=count + 1)
        counts = np.bincount(lab[picks], minlength=count + 1)
        value[1:] = np.rint(sums[1:] / np.maximum(counts[1:], 1))
        W[~near] = value[labels[~near]]
    return origin, spacing, W


def smooth_surface(V, F, iterations=SMOOTHING_ITERATIONS):
    """Vertices (v, 3) of the surface (V, F) after Taubin's lambda/mu smoothing, which removes
    the noise of a reconstruction without shrinking it."""
    if iterations <= 0:
        return V
    import trimesh

    mesh = trimesh.Trimesh(V.copy(), F, process=False)
    trimesh.smoothing.filter_taubin(mesh, iterations=int(iterations))
    return np.asarray(mesh.vertices, dtype=np.float64)


def support_surface(P, N, A=None, resolution=SUPPORT_RESOLUTION, name="point cloud",
                    smoothing=SMOOTHING_ITERATIONS):
    """The surface a cloud encloses: the 1/2 level set of its winding number, by marching
    cubes.

    Parameters
    ----------
    P : (n, 3) float64 array
        Points (distinct).
    N : (n, 3) float64 array
        Outward unit normals.
    A : (n,) float64 array or None
        Point areas (:func:`point_areas` by default).
    resolution : int
        Grid cells along the longest side of the bounding box.
    smoothing : int
        Taubin iterations (:func:`smooth_surface`).

    Returns
    -------
    Vs : (v, 3) float64 array
    Fs : (f, 3) int64 array
        Closed where the cloud is, outward facing.
    """
    from skimage.measure import marching_cubes

    A = point_areas(P) if A is None else A
    origin, spacing, W = winding_grid(P, N, A, resolution)
    if not (W.max() > 0.5 and W.min() < 0.5):
        raise IRBFError(f"{name}: the points enclose no volume (their winding number never "
                        "reaches 1/2); the normals may be wrong or the points too sparse")
    W = np.where(np.isfinite(W), W, 0.0)
    verts, faces, _, _ = marching_cubes(W, level=0.5, spacing=(spacing,) * 3,
                                        gradient_direction="ascent")
    Vs = np.asarray(verts, dtype=np.float64) + origin
    Fs = np.asarray(faces, dtype=np.int64)
    return smooth_surface(Vs, Fs, smoothing), Fs


def check_points(P, name="point cloud"):
    """Points ``P`` (n, 3) as a float64 array, or IRBFError naming ``name``: none, or NaN."""
    P = np.ascontiguousarray(P, dtype=np.float64)
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] == 0:
        raise IRBFError(f"{name}: no points (expected an n x 3 array of positions)")
    bad = ~np.isfinite(P).all(axis=1)
    if bad.any():
        raise IRBFError(f"{name}: {int(bad.sum())} points have NaN or infinite coordinates "
                        f"(first is point {int(np.flatnonzero(bad)[0])})")
    return P


def check_cloud(P, name="point cloud"):
    """Validate the points ``P`` (n, 3) of a cloud to be filled; returns them as a float64
    array or raises IRBFError with one line naming ``name``: no points, NaN, too few distinct
    points, all on one plane (a flat cloud has no inside)."""
    P = check_points(P, name)
    distinct = np.unique(P, axis=0).shape[0]
    if distinct < MIN_POINTS:
        raise IRBFError(f"{name}: {distinct} distinct points; a cloud needs at least "
                        f"{MIN_POINTS} to have normals and an inside")
    from .flat import flat_plane

    if flat_plane(P) is not None:
        raise IRBFError(f"{name}: every point lies on one plane, so the cloud encloses no "
                        "volume; give it triangles (a flat mesh poses in its plane)")
    return P
