"""Filling the interior with spheres that cover every part of the shape.

Every part of a shape needs rigidity structure: a part without spheres (a leg, a tail, a horn)
is held by nothing but the regulariser and is thrown out under a bend. So the spheres are chosen
for *coverage*: every point of the surface lies within ``coverage`` times its local thickness of
some sphere, and the count follows from that rule.

* Local thickness: the radius of the largest inscribed (medial) ball that touches the point,
  found for samples of the surface by the shrinking-ball method (Ma, Bae, Choi & Nekrasov
  2012) against the exact surface, so thin parts are measured at any grid resolution.
* ``packing``: the thickest uncovered sample first, the largest medial ball near it that covers
  it becomes a sphere (radius ``radius_factor`` of its distance to the surface, 0.9 in the
  seed), preferring balls that overlap no chosen sphere by more than ``max_overlap``.
* ``skeleton``: spheres at samples of a curve skeleton of the voxel interior first (the seed's
  other way), then the same coverage rule completes them where thinning left a part empty.

Coverage alone leaves a round part with a handful of large spheres: the medial balls of all its
samples shrink to about one centre, and a sphere's rigidity acts through its few structure
points, between which the part's surface is free. So the coverage spheres are topped up to
``min_spheres`` by the seed's largest-first packing of the interior voxels (centres anywhere
inside, radius ``radius_factor`` of the distance to the surface, pairwise overlap at most
``max_overlap``), which fills round parts out to their surface.

Surfaces that enclose no volume (a shell) take their candidates from the shell's voxels.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .errors import IRBFError
from .surface_queries import nearest_points, shared_trees, winding_numbers
from .volume import InteriorGrid, unsigned_distance, winding_number_inside

SPHERE_METHODS = ("packing", "skeleton")
#: Samples of the surface whose medial balls are the candidate spheres and whose coverage is
#: checked (area-uniform, seeded).
SURFACE_SAMPLES = 20_000
#: Shrinking-ball iterations: each halves the radius or better, and a ball has converged when
#: the surface is no nearer its centre than its radius.
SHRINK_ITERATIONS = 30
#: A ball whose two touching points are seen from its centre under less than this angle is
#: noise (a bump, a crease of the triangulation), not the shape's thickness: it stops growing
#: smaller there (Ma et al.'s separation-angle criterion).
MIN_SEPARATION_DEGREES = 25.0
#: Ball centres closer than about this fraction of their radius share one nearest-point query.
MERGE_TOLERANCE = 0.01
#: Largest surface (in triangles) whose medial balls are computed on the mesh itself.
MEDIAL_FACES = 200_000
#: A ball "touches" a sample within this fraction of its radius (for the local thickness).
TOUCH_TOLERANCE = 0.1
#: A sample within this fraction of a sphere's radius beyond its surface is covered by it:
#: the surface's own detail (bumps, plates, a crease) rides on the sphere of the part beneath.
SPHERE_REACH = 0.5


@dataclass
class Spheres:
    """Spheres ``b = (s_b, r_b)``.

    Attributes
    ----------
    centers : (nb, 3) float64 array
    radii : (nb,) float64 array
    """

    centers: np.ndarray
    radii: np.ndarray

    def __len__(self):
        return int(self.radii.shape[0])


def sphere_overlap(c1, r1, c2, r2):
    """Overlap of sphere pairs: depth of interpenetration over the smaller diameter.

    0 when the spheres touch, 1 when the smaller lies inside the larger, negative when apart.
    Arrays broadcast: ``c1`` (..., 3), ``r1`` (...), and likewise for the second sphere.
    """
    d = np.linalg.norm(np.asarray(c1) - np.asarray(c2), axis=-1)
    return (r1 + r2 - d) / (2.0 * np.minimum(r1, r2))


def greedy_sphere_selection(P, R, max_overlap, min_radius, max_count):
    """Largest-first selection of candidate spheres with bounded pairwise overlap.

    Parameters
    ----------
    P : (k, 3) float64 array
        Candidate centres.
    R : (k,) float64 array
        Candidate radii.
    max_overlap : float
        No two selected spheres overlap more than this (see :func:`sphere_overlap`).
    min_radius : float
        Candidates smaller than this are never taken.
    max_count : int

    Returns
    -------
    (nb,) int64 array
        Indices of the selected candidates, largest first.
    """
    P = np.asarray(P, dtype=np.float64)
    score = np.where(np.asarray(R) >= min_radius, R, -np.inf).astype(np.float64)
    chosen = []
    while len(chosen) < max_count:
        i = int(np.argmax(score))
        if not np.isfinite(score[i]):
            break
        chosen.append(i)
        # Every candidate that would overlap the new sphere too much is out for good.
        blocked = sphere_overlap(P, R, P[i], R[i]) > max_overlap
        score[blocked] = -np.inf
    return np.asarray(chosen, dtype=np.int64)


def top_up_spheres(spheres, centers, radii, count, max_overlap, min_radius=0.0):
    """``spheres`` and, largest first, candidates (``centers`` (c, 3), ``radii`` (c,)) that
    overlap none of them, nor each other, by more than ``max_overlap``, until there are
    ``count`` spheres (or no candidate is left).

    Returns
    -------
    Spheres
    """
    if len(spheres) >= count:
        return spheres
    centers = np.asarray(centers, dtype=np.float64)
    radii = np.asarray(radii, dtype=np.float64)
    free = radii >= max(min_radius, 1e-12)
    for c, r in zip(spheres.centers, spheres.radii):
        free &= sphere_overlap(centers, radii, c, r) <= max_overlap
    ids = np.flatnonzero(free)
    pick = ids[greedy_sphere_selection(centers[ids], radii[ids], max_overlap, min_radius,
                                       count - len(spheres))]
    return Spheres(np.vstack([spheres.centers, centers[pick]]),
                   np.concatenate([spheres.radii, radii[pick]]))


def prune_spheres(spheres, max_overlap=0.5, min_radius=0.0):
    """The seed's post-processing: drop spheres below ``min_radius`` and, of any pair that
    overlaps more than ``max_overlap``, the smaller one.

    Parameters
    ----------
    spheres : Spheres
    max_overlap : float
    min_radius : float

    Returns
    -------
    Spheres
        The kept spheres, largest first.
    """
    keep = greedy_sphere_selection(spheres.centers, spheres.radii, max_overlap, min_radius,
                                   max_count=len(spheres))
    return Spheres(spheres.centers[keep].copy(), spheres.radii[keep].copy())


def _skeleton_voxels(grid: InteriorGrid):
    """Voxel indices (k, 3) of a curve skeleton of ``grid.inside``.

    3D thinning can erase a part completely (scikit-image removes bars of even width), so every
    connected part of the interior that lost its skeleton keeps its deepest voxel.
    """
    from skimage.morphology import skeletonize

    skel = skeletonize(grid.inside)
    labels, count = ndimage.label(grid.inside)
    if count:
        with_skeleton = np.unique(labels[skel])
        missing = np.setdiff1d(np.arange(1, count + 1), with_skeleton)
        if missing.size:
            deepest = ndimage.maximum_position(grid.depth, labels, missing)
            for ijk in deepest:
                skel[tuple(ijk)] = True
    return np.argwhere(skel)


@dataclass
class MedialSamples:
    """Samples of a surface with their medial balls.

    Attributes
    ----------
    points : (k, 3) float64 array
        Points on the surface.
    centers : (k, 3) float64 array
        Centre of the medial ball touching each point (inside the shape).
    radii : (k,) float64 array
        Its radius (the exact distance from the centre to the surface); 0 where none was found.
    thickness : (k,) float64 array
        Local thickness: the radius of the largest medial ball touching the point.
    """

    points: np.ndarray
    centers: np.ndarray
    radii: np.ndarray
    thickness: np.ndarray


def surface_samples(V, F, count=SURFACE_SAMPLES, seed=0):
    """Area-uniform points (k, 3) of the surface with their faces' unit normals (k, 3)."""
    import igl

    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    normals = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    normals = np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
    _, face, points = igl.random_points_on_mesh(int(count), V, F, seed=int(seed))
    return np.asarray(points, dtype=np.float64), normals[face]


def medial_samples(V, F, count=SURFACE_SAMPLES, seed=0):
    """:class:`MedialSamples` of a closed (or nearly closed) surface.

    Inward is the side of each sample whose generalised winding number is larger, so
    orientation does not matter. Each ball starts as large as the shape and shrinks to the
    ball tangent at the sample through the surface point nearest its centre, until nothing is
    nearer than its radius (or the separation angle says noise). Balls whose centre ends outside
    the shape (through a hole) are dropped.
    """
    with shared_trees():  # one nearest-point tree for every shrinking step
        return _medial_samples(V, F, count, seed)


def _medial_samples(V, F, count, seed):
    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    P, N = surface_samples(V, F, count, seed)
    diag = float(np.linalg.norm(np.ptp(V, axis=0)))
    eps = 1e-5 * diag
    w = winding_numbers(V, F, np.vstack([P - eps * N, P + eps * N]))
    inward = np.where((np.abs(w[:len(P)]) >= np.abs(w[len(P):]))[:, None], -N, N)
    start = 0.5 * diag
    r = np.full(P.shape[0], start)
    touch = P.copy()
    active = np.flatnonzero(np.linalg.norm(N, axis=1) > 0)
    d2_last = np.full(P.shape[0], np.inf)  # squared distance from each ball's last centre
    cos_min = np.cos(np.deg2rad(MIN_SEPARATION_DEGREES))
    for _ in range(SHRINK_ITERATIONS):
        if active.size == 0:
            break
        c = P[active] + r[active, None] * inward[active]
        d2, q = _nearest(V, F, c, r[active], MERGE_TOLERANCE)
        d2_last[active] = d2
        converged = np.sqrt(d2) >= r[active] * (1.0 - 1e-3)
        pq = q - P[active]
        with np.errstate(divide="ignore", invalid="ignore"):
            shrunk = np.einsum("ij,ij->i", pq, pq) / (2.0 * np.einsum("ij,ij->i", pq, inward[active]))
        bad = ~np.isfinite(shrunk) | (shrunk <= 0) | (shrunk >= r[active])
        shrunk = np.where(bad, r[active], shrunk)
        new_c = P[active] + shrunk[:, None] * inward[active]
        a, b = P[active] - new_c, q - new_c
        cos = np.einsum("ij,ij->i", a, b) / np.maximum(np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1), 1e-300)
        stop = converged | bad | (cos > cos_min)
        go = ~stop
        r[active[go]] = shrunk[go]
        touch[active[go]] = q[go]
        active = active[go]
    C = P + r[:, None] * inward
    # A ball that stopped keeps the centre of its last query; only those still shrinking
    # after the last step (and samples never queried) need one more.
    d2 = d2_last
    again = np.flatnonzero(~np.isfinite(d2_last))
    if active.size:
        again = np.union1d(again, active)
    if again.size:
        d2[again] = _nearest(V, F, C[again], r[again], MERGE_TOLERANCE)[0]
    valid = (r < start) & winding_number_inside(V, F, C)
    radii = np.where(valid, np.minimum(r, np.sqrt(d2)), 0.0)
    return MedialSamples(points=P, centers=C, radii=radii,
                         thickness=local_thickness(P, C, radii, touch))


def _nearest(V, F, points, radii, tolerance):
    """Squared distances (k,) and nearest surface points (k, 3) of ball centres ``points``
    with radii ``radii`` (k,), one query per cell of about ``tolerance`` times the radius: the
    balls of a round part all shrink towards its centre, and each query from there visits
    every triangle of the part. A centre that is not its cell's representative gets a lower
    bound of its distance (the representative's, less their offset) and the representative's
    nearest point, a point of the surface: the shrinking stays exact in kind."""
    scale = tolerance * np.exp2(np.floor(np.log2(np.maximum(radii, 1e-300))))
    key = np.column_stack([np.floor(points / scale[:, None]), np.log2(scale)]).astype(np.int64)
    _, first, inverse = np.unique(key, axis=0, return_index=True, return_inverse=True)
    d2, _, q = nearest_points(V, F, points[first])
    inverse = inverse.reshape(-1)
    shared = np.flatnonzero(first[inverse] != np.arange(points.shape[0]))
    d2, q = d2[inverse], q[inverse]
    if shared.size:
        offset = np.linalg.norm(points[shared] - points[first[inverse[shared]]], axis=1)
        d2[shared] = np.maximum(np.sqrt(d2[shared]) - offset, 0.0) ** 2
    return d2, q


def local_thickness(points, centers, radii, touch, k=16):
    """Per sample point (k, 3): the radius of the largest medial ball that touches it (within
    :data:`TOUCH_TOLERANCE` of its radius), among the balls of its ``k`` nearest samples and
    the balls whose far touching point ``touch`` is near it (a thin part's other side); and at
    least the median of that over its ``k`` nearest samples, so that a sharp crease of the
    triangulation (a ball of almost no radius) takes the thickness of the part it is on."""
    from scipy.spatial import cKDTree

    tree = cKDTree(points)
    k = min(k, points.shape[0])
    thickness = radii.copy()
    for origin in (points, touch):
        _, near = tree.query(origin, k=k)
        near = near.reshape(points.shape[0], k)  # the samples near each ball's touching point
        gap = np.linalg.norm(points[near] - centers[:, None, :], axis=2) - radii[:, None]
        touches = (gap <= TOUCH_TOLERANCE * radii[:, None]) & (radii[:, None] > 0)
        np.maximum.at(thickness, near[touches], np.broadcast_to(radii[:, None], near.shape)[touches])
    _, near = tree.query(points, k=k)
    return np.maximum(thickness, np.median(thickness[near.reshape(points.shape[0], k)], axis=1))


def cover_samples(samples, candidates, radius_factor=0.9, coverage=0.5, max_overlap=0.5,
                  min_radius=0.0, max_spheres=20_000, k=32, start=None, reach=SPHERE_REACH):
    """Greedy coverage: while a sample lies farther than ``coverage`` times its local thickness
    from every chosen sphere, and outside every chosen sphere grown by ``reach`` times its
    radius (the detail of a part's surface, a bump, rides on the part's sphere), take the
    thickest such sample and make a sphere of the largest candidate near it that covers it,
    among those overlapping no chosen sphere by more than ``max_overlap`` (or, when none does,
    the covering one that overlaps least).

    Parameters
    ----------
    samples : MedialSamples
        Points to cover, with their thickness.
    candidates : (centers (c, 3), radii (c,))
        Candidate balls (their distance to the surface); a sphere's radius is
        ``radius_factor`` times its ball's.
    start : Spheres or None
        Spheres that are kept and count for coverage (the skeleton's).

    Returns
    -------
    Spheres
    covered : (k,) bool array
        Which samples the rule is met for (samples without any covering candidate are not).
    """
    from scipy.spatial import cKDTree

    P, need = samples.points, coverage * samples.thickness
    cand_c, cand_r = candidates
    cand_r = radius_factor * np.asarray(cand_r, dtype=np.float64)
    usable = cand_r >= max(min_radius, 1e-12)
    cand_ids = np.flatnonzero(usable)
    cand_tree = cKDTree(cand_c[usable]) if cand_ids.size else None
    chosen = _GrowingSpheres(start)
    gap = np.full(P.shape[0], np.inf)       # to the nearest chosen sphere
    grown = np.full(P.shape[0], np.inf)     # to the nearest chosen sphere grown by `reach`
    # A sphere changes what the rule says only for samples it could cover: within its radius
    # plus the largest need, or within its grown radius. Only those are updated.
    sample_tree = cKDTree(P)
    need_max = float(need.max()) if need.size else 0.0

    def add(c, r):
        # padded by 1e-9 relative: the tree's test and d - r <= need round differently
        near = sample_tree.query_ball_point(c, max(r + need_max, (1.0 + reach) * r) * (1 + 1e-9))
        if len(near):
            near = np.asarray(near)
            d = np.linalg.norm(P[near] - c, axis=1)
            gap[near] = np.minimum(gap[near], d - r)
            grown[near] = np.minimum(grown[near], d - (1.0 + reach) * r)

    for c, r in zip(chosen.centers, chosen.radii):
        add(c, r)
    hopeless = np.zeros(P.shape[0], dtype=bool)
    # Thickest first; a sample once covered (or hopeless) stays so, so one pass down this order
    # finds each next open sample (ties in index order, as an argmax would take them).
    order = np.argsort(-samples.thickness, kind="stable")
    pos = 0
    k = min(k, cand_ids.size)
    while len(chosen) < max_spheres and k > 0:
        while pos < order.size and not (gap[order[pos]] > need[order[pos]]
                                        and grown[order[pos]] > 0 and not hopeless[order[pos]]):
            pos += 1
        if pos == order.size:
            break
        i = order[pos]
        _, near = cand_tree.query(P[i], k=k)
        near = cand_ids[np.atleast_1d(near)]
        covers = np.linalg.norm(P[i] - cand_c[near], axis=1) - cand_r[near] <= need[i]
        near = near[covers]
        if near.size == 0:
            hopeless[i] = True
            continue
        near = near[np.argsort(-cand_r[near], kind="stable")]
        if len(chosen):
            worst = sphere_overlap(cand_c[near][:, None], cand_r[near][:, None],
                                   chosen.centers[None], chosen.radii[None]).max(axis=1)
            fits = np.flatnonzero(worst <= max_overlap)
            j = near[fits[0]] if fits.size else near[int(np.argmin(worst))]
        else:
            j = near[0]
        chosen.append(cand_c[j], cand_r[j])
        add(cand_c[j], cand_r[j])
    spheres = Spheres(chosen.centers.copy(), chosen.radii.copy())
    return spheres, (gap <= need) | (grown <= 0)


class _GrowingSpheres:
    """Chosen spheres in arrays that grow by doubling: the greedy loop reads all of them at
    every step, which a list of rows would convert to an array every time."""

    def __init__(self, start=None):
        c = np.zeros((0, 3)) if start is None else np.asarray(start.centers, dtype=np.float64)
        r = np.zeros(0) if start is None else np.asarray(start.radii, dtype=np.float64)
        self._c = np.empty((max(64, 2 * len(r)), 3))
        self._r = np.empty(self._c.shape[0])
        self.n = len(r)
        self._c[:self.n], self._r[:self.n] = c, r

    def __len__(self):
        return self.n

    @property
    def centers(self):
        return self._c[:self.n]

    @property
    def radii(self):
        return self._r[:self.n]

    def append(self, c, r):
        if self.n == self._r.size:
            self._c = np.concatenate([self._c, np.empty_like(self._c)])
            self._r = np.concatenate([self._r, np.empty_like(self._r)])
        self._c[self.n], self._r[self.n] = c, r
        self.n += 1


def fill_spheres(grid, V, F, method="packing", radius_factor=0.9, max_overlap=0.5,
                 min_radius=0.0015, max_spheres=20_000, coverage=0.5, samples=SURFACE_SAMPLES,
                 seed=0, min_spheres=0):
    """Fill the interior of a shape with spheres that cover every part (module doc).

    Parameters
    ----------
    grid : InteriorGrid
        The voxel interior (the skeleton's, and a shell's candidates).
    V, F : arrays
        The surface.
    method : {"packing", "skeleton"}
    radius_factor : float
        A sphere's radius as a fraction of its centre's distance to the surface.
    max_overlap : float
        Largest overlap between two spheres (:func:`sphere_overlap`) where coverage allows.
    min_radius : float
        Smallest sphere, in the units of V.
    max_spheres : int
        A safety bound on the count (the rule decides it well below).
    coverage : float
        Every surface sample lies within ``coverage`` times its local thickness of a sphere.
    samples : int
        Surface samples whose coverage is checked.
    min_spheres : int
        Fewest spheres: the coverage spheres are topped up to this count by a largest-first
        packing of the interior (module doc).

    Returns
    -------
    Spheres
        Radii exactly ``radius_factor`` times the distance of their centres to the surface.
    """
    if method not in SPHERE_METHODS:
        raise IRBFError(f"unknown sphere method '{method}' (use one of: {', '.join(SPHERE_METHODS)})")
    floor = min(min_spheres, max_spheres)
    if grid.is_shell:
        return _shell_spheres(grid, V, F, radius_factor, max_overlap, min_radius, max_spheres,
                              coverage, samples, seed, floor)
    surface = _medial_surface(V, F)
    medial = medial_samples(*surface, samples, seed)
    start = None
    if method == "skeleton":
        ijk = _skeleton_voxels(grid)
        P = grid.voxel_centers(ijk)
        R = radius_factor * unsigned_distance(V, F, P)
        keep = greedy_sphere_selection(P, R, max_overlap, min_radius, max_spheres)
        start = Spheres(P[keep], R[keep])
    spheres, _ = cover_samples(medial, (medial.centers, medial.radii), radius_factor, coverage,
                               max_overlap, min_radius, max_spheres, start=start)
    if len(spheres) < floor:  # the voxels' distances only when they are needed, on the
        # medial surface: from deep inside a round part every query visits most triangles
        P = grid.voxel_centers(grid.inside_indices())
        spheres = top_up_spheres(spheres, P, radius_factor * unsigned_distance(*surface, P),
                                 floor, max_overlap, min_radius)
    if len(spheres) == 0:
        spheres = _deepest_voxel(grid, V, F, radius_factor)
    # The rule, exactly: radius = radius_factor x the centre's distance to the surface.
    radii = radius_factor * unsigned_distance(V, F, spheres.centers)
    return Spheres(spheres.centers, radii)


def _medial_surface(V, F):
    """The surface whose medial balls place the spheres: the mesh itself, or a quadric-decimated
    copy of :data:`MEDIAL_FACES` triangles when it has more. Nearest-point queries from deep
    inside a round part visit most of its triangles; spheres are sized to parts, not to
    triangles, and their radii are measured on the mesh itself afterwards."""
    if F.shape[0] <= MEDIAL_FACES:
        return V, F
    from .shapes import decimate

    return decimate(V, F, MEDIAL_FACES)


def _deepest_voxel(grid, V, F, radius_factor):
    """One sphere at the deepest inside voxel (a shape too thin for any medial ball)."""
    ijk = grid.inside_indices()
    if ijk.shape[0] == 0:
        raise IRBFError("the shape has no interior at this grid resolution; raise the resolution")
    P = grid.voxel_centers(ijk[[int(np.argmax(grid.depth[tuple(ijk.T)]))]])
    return Spheres(P, radius_factor * unsigned_distance(V, F, P))


def _shell_spheres(grid, V, F, radius_factor, max_overlap, min_radius, max_spheres, coverage,
                   samples, seed, min_spheres=0):
    """Spheres of a shell (a surface without volume): candidates are the shell's voxels, with
    their voxel depth, and every surface sample's thickness is the shell's half-thickness;
    topped up to ``min_spheres`` (already at most ``max_spheres``) from the same voxels."""
    ijk = grid.inside_indices()
    if ijk.shape[0] == 0:
        raise IRBFError("the shape has no interior at this grid resolution; raise the resolution")
    P = grid.voxel_centers(ijk)
    R = np.maximum(grid.depth[tuple(ijk.T)] - 0.5 * grid.spacing, 0.25 * grid.spacing)
    points, _ = surface_samples(V, F, samples, seed)
    thickness = np.full(points.shape[0], max(grid.shell_thickness, grid.spacing))
    medial = MedialSamples(points=points, centers=points, radii=thickness, thickness=thickness)
    spheres, _ = cover_samples(medial, (P, R), radius_factor, coverage, max_overlap,
                               min_radius, max_spheres)
    spheres = top_up_spheres(spheres, P, radius_factor * R, min_spheres, max_overlap, min_radius)
    if len(spheres) == 0:
        spheres = Spheres(P[[0]], radius_factor * R[[0]])
    return spheres
