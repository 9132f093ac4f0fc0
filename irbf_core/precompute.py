"""The precomputation of a shape, as one value: interior, spheres, centres, interior distances.

    pre = precompute(V, F, params)                 # or precompute_cached(..., cache=True)
    basis = build_basis(pre, params)               # irbf_core.basis

Everything here depends only on the mesh and :data:`~irbf_core.params.IRBFParams.PRECOMPUTE_KEYS`
(plus a density for adaptive sampling), so it is what the on-disk cache stores. It runs in two
stages: :func:`precompute_shape` (grid, spheres, centres, proxy: the same for every distance
method) and :func:`precompute_distances`. The cache keeps the first stage as an entry of its
own, so a second method of the same shape computes only its distances; and the voxel domain
a grid method works on (:func:`precompute_domain`), which Heat and MVC share.

The geometric steps (voxel interior, spheres, the distances' inside tests) run on a closed-ish
*support surface*; the basis rows are needed at the points that are posed. For a mesh both are
the mesh. A point cloud or a tetrahedral mesh passes its support surface (the surface the cloud
encloses, the tetrahedra's boundary) with ``support=(Vs, Fs)``; its points are then what is
posed. A mesh displayed through a proxy (:func:`uses_proxy`) whose triangles outnumber
:data:`SUPPORT_FACES` gets a quadric-decimated copy of itself as support
(:func:`support_surface`): spheres, grid and distances are sized to parts and voxels, not to
triangles, and on millions of triangles every nearest-point and inside query costs more. A
flat mesh is handled in a frame that turns its plane onto z = 0, with its spheres on the plane
(:mod:`irbf_core.flat`).
"""
from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, field

import numpy as np

from .distances import DISTANCE_METHODS, distance_from_arrays, make_interior_distance
from .distances.euclidean import pairwise_distances
from .distances.grid import UNREACHABLE, VoxelDomain, surface_inset
from .distances.repair import near_slits, repair_vertex_rows
from .flat import shape_frame, symmetric_spheres
from .frame import UnitFrame
from .params import IRBFParams
from .progress import Progress
from .proxy import Proxy, build_proxy
from .rigidity import structure_points
from .sampling import sample_centers
from .spheres import MEDIAL_FACES, Spheres, fill_spheres
from .surface_queries import shared_trees
from .topology import boundary_edge_count
from .volume import InteriorGrid, vertex_normals, voxelize_interior

#: Rows per chunk when the per-vertex distances are evaluated (bounds the float64 temporaries).
CHUNK = 65536
#: Farthest point sampling looks at most at this many vertices (a seeded random subset beyond):
#: 150 centres from 200k candidates are as well spread as from millions, at a tenth the cost.
FPS_CANDIDATES = 200_000
#: A mesh displayed through a proxy and of more triangles than this runs the geometric steps
#: on a decimated copy of this many (the size :data:`~irbf_core.spheres.MEDIAL_FACES` gives
#: the spheres' medial balls).
SUPPORT_FACES = MEDIAL_FACES
#: The stages of :func:`precompute` with their relative cost, for one progress bar.
STAGES = [("volume", 2), ("spheres", 2), ("centers", 1), ("distances", 4), ("basis", 1)]


@dataclass
class ShapeStage:
    """The part of the precomputation that no distance method changes, in the unit frame.

    Attributes
    ----------
    frame : UnitFrame
    Vn : (n, 3) float64 array
        Rest vertices in the unit frame.
    F : (f, 3) int64 array
    grid : InteriorGrid
    spheres : Spheres
    centers : (m, 3) float64 array
    proxy : Proxy or None
    timings : dict
        Seconds per stage (or ``shape_cache_load``).
    support_V : (s, 3) float64 array or None
        The support surface in the unit frame (given, or :func:`support_surface`); None: the
        mesh itself.
    support_F : (t, 3) int64 array or None
    """

    frame: UnitFrame
    Vn: np.ndarray
    F: np.ndarray
    grid: InteriorGrid
    spheres: Spheres
    centers: np.ndarray
    proxy: Proxy = None
    timings: dict = field(default_factory=dict)
    support_V: np.ndarray = None
    support_F: np.ndarray = None

    @property
    def surface(self):
        """The support surface ``(V, F)`` in the unit frame (the mesh itself by default)."""
        if self.support_V is None:
            return self.Vn, self.F
        return self.support_V, self.support_F

    def to_arrays(self):
        """The stage as a dict of plain arrays (its cache entry)."""
        arrays = {**self.grid.to_arrays(), "sphere_centers": self.spheres.centers,
                  "sphere_radii": self.spheres.radii, "centers": self.centers}
        if self.support_V is not None:  # so that a decimated support is not made again on load
            arrays.update(support_V=self.support_V, support_F=self.support_F)
        if self.proxy is not None:
            arrays.update(self.proxy.to_arrays())
        return arrays

    @staticmethod
    def from_arrays(arrays, V, F, support=None):
        """Inverse of :meth:`to_arrays` (also reads a whole :class:`Precomputation`'s arrays)
        for the mesh (V, F) and support ``(Vs, Fs)`` in the user's frame; raises KeyError or
        ValueError when the arrays do not fit this mesh."""
        frame = shape_frame(V)
        Vn = frame.to_unit(V)
        proxy = Proxy.from_arrays(arrays) if "proxy_ids" in arrays else None
        if proxy is not None and proxy.nearest.shape[0] != V.shape[0]:
            raise ValueError("the cached proxy is for another vertex count")
        if support is not None:
            support_V, support_F = frame.to_unit(support[0]), support[1]
        elif "support_V" in arrays:  # made by support_surface
            support_V, support_F = np.asarray(arrays["support_V"]), np.asarray(arrays["support_F"])
        else:
            support_V = support_F = None
        return ShapeStage(
            frame=frame, Vn=Vn, F=F, grid=InteriorGrid.from_arrays(arrays),
            spheres=Spheres(arrays["sphere_centers"], arrays["sphere_radii"]),
            centers=arrays["centers"], proxy=proxy, support_V=support_V, support_F=support_F)


@dataclass
class Precomputation:
    """What a shape needs before any solve, in the unit frame (bounding-box diagonal 1).

    Attributes
    ----------
    frame : UnitFrame
        The user's frame to the unit frame.
    Vn : (n, 3) float64 array
        Rest vertices in the unit frame.
    F : (f, 3) int64 array
    grid : InteriorGrid
    spheres : Spheres
    centers : (m, 3) float64 array
        IRBF centres.
    distance : callable
        The interior distance, ``distance(points (k, 3)) -> (k, m)``.
    D_plus, D_minus : (nb, 3, m) float64 arrays
        Distances from the centres to the diameters' end points ``s_b ± r_b u_i``, rounded to
        float32 precision (a cached open then gives the same pose bit for bit).
    D_vertices : (n, m) float32 array
        Distances to every vertex; (0, m) when the display goes through a proxy (the proxies'
        rows come from ``distance`` itself, in float64, since they are differenced).
    proxy : Proxy or None
    timings : dict
        Seconds per stage (or ``cache_load``).
    cache_hit : bool
    support_V : (s, 3) float64 array or None
        Vertices of the support surface in the unit frame; None: the mesh itself.
    support_F : (t, 3) int64 array or None
    """

    frame: UnitFrame
    Vn: np.ndarray
    F: np.ndarray
    grid: InteriorGrid
    spheres: Spheres
    centers: np.ndarray
    distance: object
    D_plus: np.ndarray
    D_minus: np.ndarray
    D_vertices: np.ndarray
    proxy: Proxy = None
    timings: dict = field(default_factory=dict)
    cache_hit: bool = False
    support_V: np.ndarray = None
    support_F: np.ndarray = None

    @property
    def surface(self):
        """The support surface ``(V, F)`` in the unit frame (the mesh itself by default)."""
        if self.support_V is None:
            return self.Vn, self.F
        return self.support_V, self.support_F

    @property
    def is_flat(self):
        """Whether the shape is flat (its unit frame turns its plane onto z = 0)."""
        return self.frame.rotation is not None

    @property
    def m(self):
        """Number of IRBF centres."""
        return self.centers.shape[0]

    def structure_points(self):
        """End points ``(plus, minus)``, each (nb, 3, 3), of the spheres' diameters."""
        return structure_points(self.spheres.centers, self.spheres.radii)

    @property
    def shape(self):
        """Its :class:`ShapeStage` (the part every distance method shares)."""
        return ShapeStage(frame=self.frame, Vn=self.Vn, F=self.F, grid=self.grid,
                          spheres=self.spheres, centers=self.centers, proxy=self.proxy,
                          support_V=self.support_V, support_F=self.support_F)

    def to_arrays(self):
        """The precomputation as a dict of plain arrays (the cache entry)."""
        arrays = {**self.shape.to_arrays(),
                  "D_plus": self.D_plus.astype(np.float32), "D_minus": self.D_minus.astype(np.float32),
                  "D_vertices": self.D_vertices.astype(np.float32, copy=False)}
        arrays.update({"distance/" + k: v for k, v in self.distance.to_arrays().items()})
        return arrays

    @staticmethod
    def from_arrays(arrays, V, F, distance, support=None):
        """Inverse of :meth:`to_arrays` for the mesh (V, F) in the user's frame and the
        distance method ``distance`` (and the support surface ``(Vs, Fs)`` it was computed
        with, user's frame); raises KeyError, ValueError or IndexError when the arrays do not
        fit this mesh."""
        shape = ShapeStage.from_arrays(arrays, V, F, support)
        a = arrays
        if a["D_vertices"].shape[0] != (V.shape[0] if shape.proxy is None else 0):
            raise ValueError("the cached distances are for another vertex count")
        dist = distance_from_arrays(distance, _prefixed(a, "distance/"), surface=shape.surface)
        return Precomputation(
            frame=shape.frame, Vn=shape.Vn, F=F, grid=shape.grid, spheres=shape.spheres,
            centers=shape.centers, distance=dist, D_plus=a["D_plus"].astype(np.float64),
            D_minus=a["D_minus"].astype(np.float64),
            D_vertices=a["D_vertices"].astype(np.float32, copy=False), proxy=shape.proxy,
            cache_hit=True, support_V=shape.support_V, support_F=shape.support_F)


def _prefixed(arrays, prefix):
    """The arrays whose names start with ``prefix``, under the rest of their names (an object
    stored inside another's cache entry)."""
    return {k[len(prefix):]: v for k, v in arrays.items() if k.startswith(prefix)}


@dataclass
class DomainStage:
    """The voxels a grid method computes on, and where the vertices sample its detours: what
    methods on the same grid share (Heat and MVC), a cache entry of its own.

    Attributes
    ----------
    domain : VoxelDomain
    inset : (r, 3) float64 array
        Where each vertex's row in ``D_vertices`` samples the detour: a little inside a closed
        surface (:func:`~irbf_core.distances.grid.surface_inset`). A mesh displayed through a
        proxy has no ``D_vertices`` (r = 0); its rows, the proxies' and the constraints'
        alike, come from the distance at the vertices (one rule for all of them, and no pass
        over millions of faces when a handle set changes).
    timings : dict
    """

    domain: VoxelDomain
    inset: np.ndarray
    timings: dict = field(default_factory=dict)

    def to_arrays(self):
        return {**{f"domain/{k}": v for k, v in self.domain.to_arrays().items()}, "inset": self.inset}

    @staticmethod
    def from_arrays(arrays, surface):
        """Inverse of :meth:`to_arrays`; ``surface`` is the shape stage's support surface."""
        domain = VoxelDomain.from_arrays(_prefixed(arrays, "domain/"), surface)
        return DomainStage(domain=domain, inset=np.asarray(arrays["inset"], dtype=np.float64))


def uses_domain(method):
    """Whether distance ``method`` computes on a voxel domain (the grid methods)."""
    return hasattr(DISTANCE_METHODS[method], "make_domain")


def precompute_domain(shape, method):
    """The :class:`DomainStage` of distance ``method`` (a grid method) for ``shape``
    (:class:`ShapeStage`)."""
    t = time.perf_counter()
    domain = DISTANCE_METHODS[method].make_domain(shape.grid, *shape.surface)
    n_rows = shape.Vn.shape[0] if shape.proxy is None else 0
    inset = surface_inset(shape.Vn, shape.F, domain.grid.spacing, np.arange(n_rows))
    return DomainStage(domain=domain, inset=np.asarray(inset, dtype=np.float64).reshape(-1, 3),
                       timings={"domain": time.perf_counter() - t})


def repair_grid_rows(D_vertices, Vn, F, centers, domain):
    """Repair, in place, the rows of ``D_vertices`` (n, m) float32 that a grid method sampled
    at the vertices of a closed surface where they break a distance's Lipschitz bound, or
    every row of an open surface, but for the rows near a slit barrier of ``domain``
    (:func:`~irbf_core.distances.repair.repair_vertex_rows`); every other row is kept to the
    bit. Returns the :class:`~irbf_core.distances.repair.RowRepair`."""
    straight = np.empty_like(D_vertices)
    for s in range(0, D_vertices.shape[0], CHUNK):
        straight[s:s + CHUNK] = pairwise_distances(Vn[s:s + CHUNK], centers)
    detours = D_vertices - straight
    repair = repair_vertex_rows(Vn, F, detours, domain.grid.spacing,
                                everywhere=boundary_edge_count(F) > 0, keep=near_slits(domain, Vn),
                                unreachable=0.5 * UNREACHABLE)
    rows = np.flatnonzero(repair.repaired)
    D_vertices[rows] = straight[rows] + detours[rows]
    return repair


def uses_proxy(n_vertices, params):
    """Whether a mesh of ``n_vertices`` is displayed through a proxy with these settings."""
    return 0 < params.proxy_threshold < n_vertices and params.proxy_size < n_vertices


def decimates_support(n_vertices, n_faces, params):
    """Whether a mesh of ``n_vertices`` and ``n_faces`` triangles gets a decimated support
    (:func:`support_surface`): displayed through a proxy, with more than :data:`SUPPORT_FACES`
    triangles."""
    return n_faces > SUPPORT_FACES and uses_proxy(n_vertices, params)


def support_surface(Vn, F, params):
    """The support surface a mesh gets when none is given.

    Parameters
    ----------
    Vn : (n, 3) float64 array
        Vertices in the unit frame.
    F : (f, 3) int64 array
    params : IRBFParams
        Its ``proxy_threshold`` and ``proxy_size`` decide whether the mesh uses a proxy.

    Returns
    -------
    (Vs (s, 3), Fs (t, 3)) or None
        None (the mesh itself) unless the mesh is displayed through a proxy and has more than
        :data:`SUPPORT_FACES` triangles; then its quadric decimation to that many, unit frame,
        without holes when the mesh is closed.
    """
    if not F.size or not decimates_support(Vn.shape[0], F.shape[0], params):
        return None
    from .shapes import decimate
    return decimate(Vn, F, SUPPORT_FACES, closed=boundary_edge_count(F) == 0)


def precompute(V, F, params, progress=None, density=None, support=None):
    """Fill the shape with spheres, sample the centres and compute the interior distances:
    :func:`precompute_shape`, then :func:`precompute_distances`.

    Parameters
    ----------
    V : (n, 3) float64 array
        Vertices in the user's frame (a validated mesh), or the points that are posed.
    F : (f, 3) int64 array
        The mesh's triangles ((0, 3) for a point cloud).
    params : IRBFParams
    progress : Progress, callable or None
        ``progress(fraction, stage)``; returning False cancels (raises Cancelled).
    density : (n,) float array or None
        Per-vertex centre density for ``sampling="adaptive"``.
    support : (Vs (s, 3), Fs (t, 3)) or None
        The surface the geometric steps run on, user's frame; None: the mesh (V, F), or
        :func:`support_surface` for a large mesh displayed through a proxy.

    Returns
    -------
    Precomputation
    """
    progress = progress if isinstance(progress, Progress) else Progress(progress, STAGES)
    with shared_trees():  # every geometric step asks the same surface: its trees built once
        shape = precompute_shape(V, F, params, progress, density, support)
        return precompute_distances(shape, params, progress)


def precompute_shape(V, F, params, progress=None, density=None, support=None):
    """The stages no distance method changes: the voxel interior, the spheres, the centres and
    the display proxy (arguments as :func:`precompute`). Returns :class:`ShapeStage`."""
    progress = progress if isinstance(progress, Progress) else Progress(progress, STAGES)
    p = params
    clock = time.perf_counter
    timings = {}
    frame = shape_frame(V)
    Vn = frame.to_unit(V)
    t = clock()
    progress.report("volume", 0.0)
    support_given = support is not None
    if support_given:
        support = frame.to_unit(support[0]), support[1]
    else:
        support = support_surface(Vn, F, p)
        if support is not None:
            timings["support"] = clock() - t
    Sn, SF = (Vn, F) if support is None else support
    with shared_trees():
        t = clock()
        grid = voxelize_interior(Sn, SF, resolution=p.grid_resolution,
                                 no_volume=frame.rotation is not None)
        timings["volume"] = clock() - t

        t = clock()
        progress.report("spheres", 0.0)
        spheres = fill_spheres(grid, Sn, SF, method=p.sphere_method, radius_factor=p.radius_factor,
                               max_overlap=p.max_overlap, min_radius=p.min_sphere_radius,
                               max_spheres=p.max_spheres, coverage=p.sphere_coverage, seed=p.seed,
                               min_spheres=p.min_spheres)
        if frame.rotation is not None:
            spheres = symmetric_spheres(spheres)
        timings["spheres"] = clock() - t

    t = clock()
    progress.report("centers", 0.0)
    if support_given and p.sampling == "random":
        centers = sample_centers(Sn, SF, p.n_centers, p.sampling, seed=p.seed)
    else:
        centers = sample_centers(Vn, F, p.n_centers, p.sampling, density=density, seed=p.seed,
                                 max_candidates=FPS_CANDIDATES)
    timings["centers"] = clock() - t
    proxy = None
    if uses_proxy(Vn.shape[0], p):
        t = clock()
        if F.size:
            proxy = build_proxy(Vn, vertex_normals(Vn, F), p.proxy_size, F)
        else:  # points: the nearest proxy, whatever side
            proxy = build_proxy(Vn, np.zeros_like(Vn), p.proxy_size)
        timings["proxy"] = clock() - t
    return ShapeStage(frame=frame, Vn=Vn, F=F, grid=grid, spheres=spheres, centers=centers,
                      proxy=proxy, timings=timings,
                      support_V=None if support is None else Sn,
                      support_F=None if support is None else SF)


def precompute_distances(shape, params, progress=None, domain=None):
    """The interior distances of ``params.distance`` from the centres of ``shape``
    (:class:`ShapeStage`) to the spheres' diameters' ends and to every vertex; a grid method
    works on ``domain`` (:class:`DomainStage`; :func:`precompute_domain` when None). Returns
    :class:`Precomputation`."""
    progress = progress if isinstance(progress, Progress) else Progress(progress, STAGES)
    Sn, SF = shape.surface
    spheres, centers, Vn = shape.spheres, shape.centers, shape.Vn
    timings = dict(shape.timings)
    t = time.perf_counter()
    progress.report("distances", 0.0)
    with shared_trees():
        options = {}
        if uses_domain(params.distance):
            if domain is None:
                domain = precompute_domain(shape, params.distance)
            timings.update(domain.timings)
            options["domain"] = domain.domain
        distance = make_interior_distance(params.distance, Sn, SF, centers, grid=shape.grid,
                                          progress=progress.sub("distances"), spheres=spheres,
                                          **options)
        plus, minus = structure_points(spheres.centers, spheres.radii)
        # One evaluation for both ends of every diameter (and below, for the vertices in
        # chunks): the fewer calls, the fewer Python-level passes over the grid.
        D_ends = distance(np.vstack([plus.reshape(-1, 3), minus.reshape(-1, 3)]))
        half = plus.shape[0] * 3
        D_plus, D_minus = (D.reshape(-1, 3, D.shape[1]).astype(np.float32).astype(np.float64)
                           for D in (D_ends[:half], D_ends[half:]))
        n_rows = Vn.shape[0] if shape.proxy is None else 0
        D_vertices = np.empty((n_rows, centers.shape[0]), dtype=np.float32)
        inset = Vn[:n_rows] if domain is None else domain.inset
        for s in range(0, n_rows, CHUNK):
            D_vertices[s:s + CHUNK] = distance(Vn[s:s + CHUNK], detour_at=inset[s:s + CHUNK])
        if n_rows and shape.F.size and domain is not None:
            repair_grid_rows(D_vertices, Vn, shape.F, centers, domain.domain)
    timings["distances"] = time.perf_counter() - t
    return Precomputation(frame=shape.frame, Vn=Vn, F=shape.F, grid=shape.grid, spheres=spheres,
                          centers=centers, distance=distance, D_plus=D_plus, D_minus=D_minus,
                          D_vertices=D_vertices, proxy=shape.proxy, timings=timings,
                          support_V=shape.support_V, support_F=shape.support_F)


def precompute_key(V, F, params, density=None, support=None):
    """The cache key of the precomputation of (V, F) with ``params`` (and a density, and a
    support surface ``(Vs, Fs)``)."""
    from .cache import cache_key
    from .mesh_io import mesh_hash

    extra = None if density is None else hashlib.sha256(
        np.asarray(density, dtype=np.float64).tobytes()).hexdigest()
    settings = {**params.precompute_settings(), "density": extra}
    if support is not None:
        settings["support"] = mesh_hash(*support)
    elif np.asarray(F).size and decimates_support(len(V), len(F), params):
        settings["support_faces"] = SUPPORT_FACES  # the decimated support's size
    if shape_frame(V).rotation is not None:
        settings["flat"] = 1  # the flat shape's frame and spheres on its plane
    return cache_key(V, F, settings)


def shape_key(V, F, params, density=None, support=None):
    """The cache key of :func:`precompute_shape`'s result: :func:`precompute_key` without the
    distance method, which it does not depend on."""
    from dataclasses import replace

    return precompute_key(V, F, replace(params, distance="(shape stage)"), density, support)


def domain_key(V, F, params, grid, support=None):
    """The cache key of :func:`precompute_domain`'s result for the shape whose interior grid is
    ``grid`` (:attr:`ShapeStage.grid`). It depends on the grid the method computes on, the
    support surface and whether the vertices have rows (the proxy's settings), not on the
    spheres or centres: methods on the same grid share it (FMM, Heat and MVC on a shape whose
    grid is within Heat's and MVC's voxel budget), and so do settings of the other stages."""
    from dataclasses import replace

    voxels = DISTANCE_METHODS[params.distance].domain_budget(grid)
    own = replace(IRBFParams(), distance=f"(domain of {voxels or 'the grid'})",
                  grid_resolution=params.grid_resolution, proxy_threshold=params.proxy_threshold,
                  proxy_size=params.proxy_size)
    return precompute_key(V, F, own, None, support)


def is_cached(V, F, params, density=None, cache=True, support=None):
    """Whether :func:`precompute_cached` would find an entry for these arguments (the entry is
    checked only when it is read)."""
    from .cache import has_entry

    if not cache:
        return False
    return has_entry(precompute_key(V, F, params, density, support), None if cache is True else cache)


def precompute_cached(V, F, params, progress=None, density=None, cache=True, support=None):
    """:func:`precompute`, through the on-disk cache.

    Parameters
    ----------
    cache : bool or path
        ``True``: the platform's cache folder (or ``$IRBF_CACHE_DIR``); a path: that folder;
        ``False``: no cache.
    support : (Vs, Fs) or None
        See :func:`precompute`.

    Returns
    -------
    Precomputation
        With ``cache_hit`` True when it came from the cache.
    """
    from .cache import save_entry

    progress = progress if isinstance(progress, Progress) else Progress(progress, STAGES)
    if not cache:
        return precompute(V, F, params, progress, density, support)
    folder = None if cache is True else cache
    key = precompute_key(V, F, params, density, support)
    pre = _load_stage(key, folder, "cache_load",
                      lambda a: Precomputation.from_arrays(a, V, F, params.distance, support))
    if pre is not None:
        return pre
    skey = shape_key(V, F, params, density, support)
    with shared_trees():
        shape = _shared_stage(
            skey, folder, "shape_cache_load", lambda a: ShapeStage.from_arrays(a, V, F, support),
            lambda: precompute_shape(V, F, params, progress, density, support),
            poll=lambda: progress.report("volume", 0.0))
        domain = None
        if uses_domain(params.distance):
            progress.report("distances", 0.0)
            domain = _shared_stage(
                domain_key(V, F, params, shape.grid, support), folder, "domain_cache_load",
                lambda a: DomainStage.from_arrays(a, shape.surface),
                lambda: precompute_domain(shape, params.distance),
                poll=lambda: progress.report("distances", 0.0))
        pre = precompute_distances(shape, params, progress, domain)
    t = time.perf_counter()
    save_entry(key, pre.to_arrays(), folder)
    pre.timings["cache_save"] = time.perf_counter() - t
    return pre


def _shared_stage(key, folder, label, read, compute, poll=None):
    """A stage shared by several entries (the shape's, a grid's domain): loaded from the cache
    entry ``key`` (:func:`_load_stage`), else ``compute()``-d and stored. The computation runs
    under the entry's lock (:func:`irbf_core.cache.entry_lock`, ``poll`` while waiting), and
    the entry is read again once the lock is held: a process that finds another computing it
    waits and loads it."""
    from .cache import entry_lock, save_entry

    stage = _load_stage(key, folder, label, read)
    if stage is None:
        with entry_lock(key, folder, poll=poll):
            stage = _load_stage(key, folder, label, read)
            if stage is None:
                stage = compute()
                save_entry(key, stage.to_arrays(), folder)
    return stage


def _load_stage(key, folder, label, read):
    """The stage ``read(arrays)`` makes of the cache entry ``key``, its load time in
    ``timings[label]``; None when there is no entry or it has another layout (it is then
    computed again and replaced)."""
    from .cache import load_entry

    t = time.perf_counter()
    arrays = load_entry(key, folder)
    if arrays is None:
        return None
    try:
        stage = read(arrays)
    except (KeyError, ValueError, IndexError):
        return None
    stage.timings = {label: time.perf_counter() - t}
    return stage
