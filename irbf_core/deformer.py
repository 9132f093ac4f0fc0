"""The public facade: from a mesh and handles to a posed mesh.

>>> from irbf_core import Deformer, Handle, load_mesh
>>> V, F = load_mesh("assets/octopus.obj")                      # doctest: +SKIP
>>> d = Deformer(V, F)                                           # spheres, centres, distances
>>> d.set_handles([Handle(anchor_ids), Handle(tip_ids, T)])     # doctest: +SKIP
>>> d.solve(iterations=50)                                       # doctest: +SKIP
>>> U = d.vertices()                                             # posed mesh, user frame
"""
from __future__ import annotations

import hashlib
import time
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from .basis import (AFFINE_ROWS, KERNELS, centered_gram, directions_from_gram, evaluate,
                    identity_coefficients, normalized_rbf)
from .distances import DISTANCE_METHODS, make_interior_distance
from .errors import IRBFError
from .frame import UnitFrame
from .handles import check_handles
from .mesh_io import validate_mesh
from .progress import Progress
from .proxy import Proxy, build_proxy, display_positions, proxy_rows
from .rotations import blend_quaternions, identity_quaternions, matrices_to_quaternions
from .rigidity import bending_rows, octahedron_weights, rest_edges, structure_points
from .sampling import SAMPLING_METHODS, sample_centers
from .solver import (CONSTRAINT_MODES, energy, group_constraint_terms, group_moments,
                     group_targets, solver_precompute, solver_solve)
from .spheres import SPHERE_METHODS, fill_spheres
from .volume import vertex_normals, voxelize_interior


#: Rows per chunk when the per-vertex arrays are built (bounds the float64 temporaries).
_CHUNK = 65536
#: Farthest point sampling looks at most at this many vertices (a seeded random subset beyond):
#: 150 centres from 200k candidates are as well spread as from millions, at a tenth the cost.
_FPS_CANDIDATES = 200_000


@dataclass
class IRBFParams:
    """Every setting of the pipeline; lengths are in the unit frame (bounding-box diagonal 1).

    The defaults were chosen by sweeps on the deformation survey (``benchmarks/sweep.py``,
    numbers in ``docs/parameters.md``); ``h`` and ``rim_weight`` (the octahedron's rims, whose
    bending stiffness the paper's three diameters lack; 0 gives the paper's structure) also by
    the tuning fork's part isolation (``benchmarks/isolation.py``, docs/distances.md). Meshes of more than ``proxy_threshold`` vertices are
    displayed through about ``proxy_size`` proxies (:mod:`irbf_core.proxy`; both measured by
    ``benchmarks/proxy_error.py``); 0 turns proxies off.
    """

    distance: str = "euclidean"
    n_centers: int = 150
    sampling: str = "fps"
    sphere_method: str = "packing"
    grid_resolution: int = 64
    radius_factor: float = 0.9
    max_overlap: float = 0.5
    min_sphere_radius: float = 0.004
    max_spheres: int = 200
    kernel: str = "gaussian"
    rim_weight: float = 0.25
    h: float = 0.17
    lam: float = 1e-8
    rank_tol: float = 1e-5
    weight_power: float = 1.0
    constraint_weight: float = 1e4
    constraint_mode: str = "auto"
    iterations: int = 10
    seed: int = 0
    proxy_threshold: int = 300_000
    proxy_size: int = 25_000

    def check(self):
        """Raise IRBFError on a value the pipeline cannot use."""
        choices = {"distance": tuple(DISTANCE_METHODS), "sampling": SAMPLING_METHODS,
                   "sphere_method": SPHERE_METHODS, "constraint_mode": CONSTRAINT_MODES,
                   "kernel": KERNELS}
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise IRBFError(f"{name} '{getattr(self, name)}' is not one of: {', '.join(allowed)}")
        positive = ("n_centers", "grid_resolution", "radius_factor", "max_spheres", "h", "lam", "rank_tol",
                    "constraint_weight")
        for name in positive:
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise IRBFError(f"{name} must be positive (got {value})")
        if not (np.isfinite(self.rim_weight) and self.rim_weight >= 0):
            raise IRBFError(f"rim_weight must be >= 0 (0: the paper's three diameters; got {self.rim_weight})")
        if self.proxy_threshold < 0 or self.proxy_size < 1:
            raise IRBFError(f"proxy_threshold must be >= 0 (0: never) and proxy_size >= 1 "
                            f"(got {self.proxy_threshold}, {self.proxy_size})")
        if self.iterations < 0:
            raise IRBFError(f"iterations must be >= 0 (got {self.iterations})")
        return self

    def to_dict(self):
        return asdict(self)

    @staticmethod
    def from_dict(d):
        known = {f.name for f in fields(IRBFParams)}
        unknown = set(d) - known
        if unknown:
            raise IRBFError(f"unknown parameters: {', '.join(sorted(unknown))}")
        return IRBFParams(**d).check()

    #: Parameters that change the precomputation (the rest only change the solve).
    PRECOMPUTE_KEYS = ("distance", "n_centers", "sampling", "sphere_method", "grid_resolution",
                       "radius_factor", "max_overlap", "min_sphere_radius", "max_spheres", "seed",
                       "proxy_threshold", "proxy_size")


class Deformer:
    """IRBF deformation of one mesh: precomputation at construction, then handles and solves.

    Parameters
    ----------
    V : (n, 3) float array
        Rest vertices, in the user's frame.
    F : (f, 3) int array
    params : IRBFParams or None
    progress : callable or None
        ``progress(fraction, stage)``; returning False cancels (raises Cancelled).
    density : (n,) float array or None
        Per-vertex centre density for ``sampling="adaptive"``.
    cache : bool or path
        Reuse the precomputation stored on disk for this mesh and these settings (and store
        it after computing it). ``True`` uses the platform's cache folder (or
        ``$IRBF_CACHE_DIR``), a path another folder, ``False`` bypasses the cache.

    Attributes
    ----------
    X : (K, 3) float64 array
        Current coefficients in the unit frame (warm start of the next solve).
    timings : dict
        Seconds spent in each precomputation stage and in the last factor and solve.
    """

    def __init__(self, V, F, params=None, progress=None, density=None, cache=False):
        self.params = (params or IRBFParams()).check()
        self.V, self.F = validate_mesh(V, F)
        self.frame = UnitFrame.of(self.V)
        self.Vn = self.frame.to_unit(self.V)
        self.timings = {}
        self._precompute(Progress(progress, [("volume", 2), ("spheres", 2), ("centers", 1),
                                             ("distances", 4), ("basis", 1)]), density, cache)
        self.X = identity_coefficients(self.rank)
        self._quaternions = identity_quaternions(len(self.spheres))
        self._cold = True
        self._seeded = False  # next solve starts from the rotations given (adopt_pose)
        self.sphere_transforms = np.tile(np.eye(3), (len(self.spheres.radii), 1, 1))
        self._edge_targets = self._rest_edges.copy()
        self.handles = []
        self._constrained = None  # vertex ids whose set defines the factorisation
        self._groups = []  # rows of the constrained ids owned by each handle
        self._transforms_unit = np.zeros((0, 4, 4))
        self._solver = None
        self._Vn32 = None

    # ----------------------------------------------------------------- precomputation
    def _precompute(self, progress, density, cache):
        p = self.params
        clock = time.perf_counter
        key = None
        if cache:
            from .cache import cache_key, load_entry

            t = clock()
            settings = {k: getattr(p, k) for k in IRBFParams.PRECOMPUTE_KEYS}
            extra = None if density is None else np.asarray(density, dtype=np.float64)
            key = cache_key(self.V, self.F, {**settings, "density": None if extra is None
                                             else hashlib.sha256(extra.tobytes()).hexdigest()})
            arrays = load_entry(key, None if cache is True else cache)
            if arrays is not None and self._restore(arrays):
                self.timings = {"cache_load": clock() - t}
                self.cache_hit = True
                progress.report("basis", 1.0)
                return
        self.cache_hit = False
        t = clock()
        progress.report("volume", 0.0)
        self.grid = voxelize_interior(self.Vn, self.F, resolution=p.grid_resolution)
        self.timings["volume"] = clock() - t

        t = clock()
        progress.report("spheres", 0.0)
        self.spheres = fill_spheres(self.grid, self.Vn, self.F, method=p.sphere_method,
                                    radius_factor=p.radius_factor, max_overlap=p.max_overlap,
                                    min_radius=p.min_sphere_radius, max_spheres=p.max_spheres)
        self.timings["spheres"] = clock() - t

        t = clock()
        progress.report("centers", 0.0)
        self.centers = sample_centers(self.Vn, self.F, p.n_centers, p.sampling,
                                      density=density, seed=p.seed, max_candidates=_FPS_CANDIDATES)
        self.timings["centers"] = clock() - t

        t = clock()
        progress.report("distances", 0.0)
        self.distance = make_interior_distance(p.distance, self.Vn, self.F, self.centers,
                                               grid=self.grid, progress=progress.sub("distances"))
        plus, minus = structure_points(self.spheres.centers, self.spheres.radii)
        # One evaluation for both ends of every diameter (and below, for the vertices in chunks):
        # a grid method's sampling near slits builds a winding-number tree per call.
        D_ends = self.distance(np.vstack([plus.reshape(-1, 3), minus.reshape(-1, 3)]))
        D_plus, D_minus = D_ends[:plus.shape[0] * 3], D_ends[plus.shape[0] * 3:]
        # Distances are kept at float32 precision (1e-7 relative, far below any grid's error)
        # in this path and in the cache alike, so a cached open gives the same pose bit for bit.
        self.proxy = None
        if 0 < p.proxy_threshold < self.Vn.shape[0] and p.proxy_size < self.Vn.shape[0]:
            self.proxy = build_proxy(self.Vn, vertex_normals(self.Vn, self.F), p.proxy_size, self.F)
        # On a proxy the basis rows come from the distance itself (float64: they are
        # differenced for the Jacobian), so no per-vertex distances are stored.
        n_rows = self.Vn.shape[0] if self.proxy is None else 0
        D_vertices = np.empty((n_rows, self.m), dtype=np.float32)
        for s in range(0, n_rows, _CHUNK):
            D_vertices[s:s + _CHUNK] = self.distance(self.Vn[s:s + _CHUNK])
        D_plus, D_minus = (D.astype(np.float32).astype(np.float64) for D in (D_plus, D_minus))
        self.timings["distances"] = clock() - t

        t = clock()
        progress.report("basis", 0.0)
        self._set_basis(D_plus, D_minus, D_vertices, plus, minus)
        self.timings["basis"] = clock() - t
        if key is not None:
            from .cache import save_entry

            t = clock()
            save_entry(key, self._cache_arrays(), None if cache is True else cache)
            self.timings["cache_save"] = clock() - t
        progress.report("basis", 1.0)

    def _cache_arrays(self):
        from .distances import distance_to_arrays

        arrays = {**self.grid.to_arrays(),
                  "sphere_centers": self.spheres.centers, "sphere_radii": self.spheres.radii,
                  "centers": self.centers,
                  "D_plus": self._D_structure[0].astype(np.float32),
                  "D_minus": self._D_structure[1].astype(np.float32),
                  "D_vertices": self._D_vertices.astype(np.float32, copy=False)}
        arrays.update({"distance/" + k: v for k, v in distance_to_arrays(self.distance).items()})
        if self.proxy is not None:
            arrays.update(self.proxy.to_arrays())
        return arrays

    def _restore(self, a):
        """Set the precomputation from cached arrays; False when they do not fit this mesh."""
        from .distances import distance_from_arrays
        from .spheres import Spheres
        from .volume import InteriorGrid

        try:
            self.proxy = Proxy.from_arrays(a) if "proxy_ids" in a else None
            if self.proxy is not None and self.proxy.nearest.shape[0] != self.V.shape[0]:
                return False
            if a["D_vertices"].shape[0] != (self.V.shape[0] if self.proxy is None else 0):
                return False
            self.grid = InteriorGrid.from_arrays(a)
            self.spheres = Spheres(a["sphere_centers"], a["sphere_radii"])
            self.centers = a["centers"]
            self.distance = distance_from_arrays(
                self.params.distance,
                {k[len("distance/"):]: v for k, v in a.items() if k.startswith("distance/")},
                surface=(self.Vn, self.F))
            plus, minus = structure_points(self.spheres.centers, self.spheres.radii)
            self._set_basis(a["D_plus"].astype(np.float64), a["D_minus"].astype(np.float64),
                            a["D_vertices"].astype(np.float32, copy=False), plus, minus)
            return True
        except (KeyError, ValueError, IndexError):
            return False

    def _set_basis(self, D_plus, D_minus, D_vertices, plus, minus):
        h, kernel = self.params.h, self.params.kernel
        self._D_structure = (D_plus, D_minus)
        self._D_vertices = D_vertices  # (n, m) float32 without a proxy: the largest array we keep
        phi_plus = normalized_rbf(D_plus, h, kernel=kernel)
        phi_minus = normalized_rbf(D_minus, h, kernel=kernel)
        if self.proxy is None:
            points = self.Vn
        else:
            points = self.Vn[self.proxy.ids]
            D_vertices = self.distance(points)
        n = points.shape[0]
        chunks = [slice(s, min(s + _CHUNK, n)) for s in range(0, n, _CHUNK)]

        def phi_vertices(c):
            return normalized_rbf(D_vertices[c], h, kernel=kernel)

        # Coefficients live in the numerically expressible directions a = W z (see
        # reduced_rbf_directions); every matrix below is in z. The vertex block (on a proxy,
        # the proxies stand for the vertices) streams in chunks: no (n, m) float64 array.
        gram = sum(centered_gram(phi_vertices(c)) for c in chunks) / n
        gram = gram + centered_gram(phi_plus) / phi_plus.shape[0] \
            + centered_gram(phi_minus) / phi_minus.shape[0]
        self.rbf_directions = directions_from_gram(gram, self.params.rank_tol)
        W = self.rbf_directions
        # The three diameters carry the rotations; the octahedron's rims reduce to reweighted
        # diameters plus a rotation-free bending term on the diameters' midpoints
        # (irbf_core.rigidity), which the solver folds into its constant matrix.
        nb = plus.shape[0]
        rows_plus = np.concatenate([plus, np.ones((nb, 3, 1)), (phi_plus @ W).reshape(nb, 3, -1)], axis=2)
        rows_minus = np.concatenate([minus, np.ones((nb, 3, 1)), (phi_minus @ W).reshape(nb, 3, -1)], axis=2)
        self.G = (rows_plus - rows_minus).reshape(nb * 3, -1)
        self._bending_rows = bending_rows(rows_plus, rows_minus).reshape(nb * 3, -1)
        self._rest_edges = rest_edges(self.spheres.radii)
        self._set_weights()
        if self.proxy is not None:
            # Rows and Jacobian rows of the proxies, transposed (r, 4 n_p), float32.
            self._basis_T = None
            rows = normalized_rbf(D_vertices, h, kernel=kernel) @ W
            self._proxy_T = np.ascontiguousarray(
                proxy_rows(self._exact_rows, points, rows).T.astype(np.float32))
            return
        # float32 halves the per-frame memory traffic; the affine part stays float64 (exact).
        # The display basis, transposed: rows [x, y, z, 1, (phi W)^T] of shape (4 + r, n), float32.
        # One (3, K) x (K, n) product per frame then gives every vertex (measured 1.6 ms for
        # the armadillo against 3.2 ms for a row-major product plus a separate affine part).
        basis_T = np.empty((AFFINE_ROWS + W.shape[1], n), dtype=np.float32)
        basis_T[:3] = points.T
        basis_T[3] = 1.0
        for c in chunks:
            basis_T[AFFINE_ROWS:, c] = (phi_vertices(c) @ W).T
        self._basis_T = basis_T

    def _set_weights(self):
        p = self.params
        self.weights, bending = octahedron_weights(self.spheres.radii, p.weight_power, p.rim_weight)
        self._bending_weights = bending.reshape(-1)

    def _exact_rows(self, P, chunk=_CHUNK):
        """Reduced RBF rows (len(P), r) float64 of unit-frame points ``P``, from the distance."""
        out = np.empty((P.shape[0], self.rbf_directions.shape[1]))
        for s in range(0, P.shape[0], chunk):
            out[s:s + chunk] = normalized_rbf(self.distance(P[s:s + chunk]), self.params.h,
                                              kernel=self.params.kernel) @ self.rbf_directions
        return out

    @property
    def m(self):
        """Number of IRBF centres."""
        return self.centers.shape[0]

    @property
    def phi_vertices(self):
        """Reduced RBF rows of the vertices, (n, r) float32: a view of the display basis, or,
        on a proxy, computed for every vertex (large: n x r)."""
        if self.proxy is None:
            return self._basis_T[AFFINE_ROWS:].T
        return self.vertex_rbf_rows(np.arange(self.Vn.shape[0])).astype(np.float32)

    def vertex_rbf_rows(self, ids):
        """Exact reduced RBF rows (len(ids), r) float64 of the vertices ``ids``."""
        if self.proxy is None:
            return self._basis_T[AFFINE_ROWS:, ids].T.astype(np.float64)
        return self._exact_rows(self.Vn[np.asarray(ids)])

    @property
    def rank(self):
        """Number of RBF coefficient directions solved for (``<= m - 1``)."""
        return self.rbf_directions.shape[1]

    def rbf_coefficients(self):
        """The paper's coefficients ``a_j`` (m, 3) of the current map (``a = W z``)."""
        return self.rbf_directions @ self.X[AFFINE_ROWS:]

    # ----------------------------------------------------------------- parameters
    def set_params(self, **changes):
        """Change solve parameters (``h``, ``lam``, ``weight_power``, constraint settings,
        ``iterations``) without redoing the precomputation. The pose is kept."""
        heavy = [k for k in changes if k in IRBFParams.PRECOMPUTE_KEYS]
        if heavy:
            raise IRBFError(f"changing {', '.join(heavy)} needs a new Deformer (precomputation)")
        new = replace(self.params, **changes).check()
        if (new.h, new.rank_tol, new.kernel) != (self.params.h, self.params.rank_tol, self.params.kernel):
            plus, minus = structure_points(self.spheres.centers, self.spheres.radii)
            self.params = new
            self._set_basis(*self._D_structure, self._D_vertices, plus, minus)  # sets the weights
        else:
            self.params = new
            self._set_weights()
        self._solver = None

    def set_sphere_transforms(self, S):
        """Prescribed per-sphere transforms ``S_b`` (nb, 3, 3): local shape and volume control.

        ``S_b = s I`` asks sphere b to grow by s; a diagonal ``S_b`` scales anisotropically.
        Only the right-hand side changes: no refactorisation.
        """
        S = np.asarray(S, dtype=np.float64)
        if S.shape != self.sphere_transforms.shape:
            raise IRBFError(f"sphere transforms must have shape {self.sphere_transforms.shape}")
        if not np.all(np.isfinite(S)):
            raise IRBFError("sphere transforms contain NaN or infinity")
        self.sphere_transforms = S.copy()
        self._edge_targets = np.einsum("bjk,bik->bij", S, self._rest_edges)

    # ----------------------------------------------------------------- handles
    def set_handles(self, handles):
        """Set the handles (list of :class:`Handle`). A vertex in several handles follows the
        last one. The global matrix is refactored only when the set of constrained vertices
        changes; moving handles only changes targets (see also :meth:`set_handle_transforms`)."""
        handles = list(handles)
        check_handles(handles, self.V.shape[0])
        owner = np.full(self.V.shape[0], -1, dtype=np.int64)
        for k, h in enumerate(handles):
            owner[h.vertices] = k
        ids = np.flatnonzero(owner >= 0)
        groups = [np.flatnonzero(owner[ids] == k) for k in range(len(handles))]
        self.handles = handles
        self._transforms_unit = np.array([self.frame.transform_to_unit(h.transform) for h in handles]
                                         ).reshape(-1, 4, 4)
        if self._constrained is None or not np.array_equal(ids, self._constrained) or \
                any(not np.array_equal(a, b) for a, b in zip(groups, self._groups)) or \
                len(groups) != len(self._groups):
            self._constrained = ids
            self._groups = groups
            self._solver = None

    def set_handle_transforms(self, transforms):
        """Move the current handles: ``transforms`` (nh, 4, 4), one per handle, user frame.

        The fast path of a drag: no vertex work, no refactorisation.
        """
        transforms = np.asarray(transforms, dtype=np.float64).reshape(-1, 4, 4)
        if transforms.shape[0] != len(self.handles):
            raise IRBFError(f"{transforms.shape[0]} transforms for {len(self.handles)} handles")
        for h, T in zip(self.handles, transforms):
            h.transform = T.copy()
        check_handles(self.handles, self.V.shape[0])
        self._transforms_unit = np.array([self.frame.transform_to_unit(T) for T in transforms])

    def _solver_data(self):
        if self._solver is None:
            t = time.perf_counter()
            ids = self._constrained if self._constrained is not None else np.zeros(0, np.int64)
            B = np.hstack([self.Vn[ids], np.ones((ids.size, 1)), self.vertex_rbf_rows(ids)])
            p = self.params
            self._solver = solver_precompute(self.G, self.weights, B, p.lam, p.constraint_weight,
                                             p.constraint_mode, free_rows=self._bending_rows,
                                             free_weights=self._bending_weights)
            self._moments = group_moments(self._solver, self._groups)
            self.timings["factor"] = time.perf_counter() - t
        return self._solver

    def _constraint_targets(self):
        """This frame's constraint data for the solver: terms (soft) or positions (hard)."""
        data = self._solver_data()
        if data.mode == "soft":
            return group_constraint_terms(self._moments, self._transforms_unit)
        return group_targets(data, self._moments, self._transforms_unit)

    @property
    def constraint_mode(self):
        """The mode in use, ``soft`` or ``hard`` (``auto`` resolved)."""
        return self._solver_data().mode

    # ----------------------------------------------------------------- solving
    def solve(self, iterations=None, energies=None):
        """Run local/global iterations from the current coefficients; returns ``X`` (K, 3).

        From the rest pose (first solve, or after :meth:`reset_pose`) the spheres' rotations are
        first seeded from the handles' rotations, blended by inverse squared distance: local/
        global alone needs hundreds of iterations to discover a large rotation, and a rigid
        motion of all handles is then exact after the first step.
        """
        data = self._solver_data()
        iterations = self.params.iterations if iterations is None else iterations
        t = time.perf_counter()
        cold = self._cold and len(self.handles) > 0
        if cold:
            self._quaternions = self._seed_quaternions()
        seeded = cold or self._seeded
        self.X = solver_solve(data, self._edge_targets, self._constraint_targets(), self.X, iterations,
                              quaternions=self._quaternions, energies=energies,
                              seed_rotations=seeded)
        self._cold = self._cold and iterations == 0
        self._seeded = self._seeded and iterations == 0
        self.timings["solve"] = time.perf_counter() - t
        return self.X

    def _seed_quaternions(self):
        """Per-sphere rotations blended from the handles' rotations (nb, 4)."""
        q_handles = matrices_to_quaternions(np.array([h.transform[:3, :3] for h in self.handles]))
        d2 = np.empty((len(self.spheres), len(self.handles)))
        for k, h in enumerate(self.handles):
            P = self.Vn[h.vertices[:: max(1, h.vertices.size // 256)]]
            diff = self.spheres.centers[:, None, :] - P[None]
            d2[:, k] = np.einsum("bkj,bkj->bk", diff, diff).min(axis=1)
        w = 1.0 / (d2 + 1e-6)
        return blend_quaternions(q_handles, w / w.sum(axis=1, keepdims=True))

    def energy(self):
        """Energy of the current coefficients (best rotations)."""
        data = self._solver_data()
        return energy(data, self.X, self._edge_targets,
                      group_targets(data, self._moments, self._transforms_unit))

    def adopt_pose(self, other):
        """Take over the pose of another Deformer of the same mesh (another distance method,
        say): its handles, sphere transforms and sphere rotations. The next :meth:`solve`
        starts from those rotations, so it lands on the pose in its first step instead of
        starting again from the rest pose."""
        self.set_handles([replace(h, vertices=h.vertices.copy(), transform=h.transform.copy())
                          for h in other.handles])
        same_spheres = (len(other.spheres) == len(self.spheres)
                        and np.allclose(other.spheres.centers, self.spheres.centers)
                        and np.allclose(other.spheres.radii, self.spheres.radii))
        if same_spheres:
            self.set_sphere_transforms(other.sphere_transforms)
            self._quaternions = other._quaternions.copy()
            self.X = identity_coefficients(self.rank)
            self._cold = False
            self._seeded = not other._cold
        else:
            self.reset_pose()

    def reset_pose(self):
        """Back to the identity map (handles keep their transforms until changed)."""
        self.X = identity_coefficients(self.rank)
        self._quaternions = identity_quaternions(len(self.spheres))
        self._cold = True
        self._seeded = False

    # ----------------------------------------------------------------- evaluation
    def vertices(self):
        """Posed mesh vertices (n, 3) float64 in the user's frame, evaluated in float64."""
        if self.proxy is None:
            return self.frame.from_unit(evaluate(self.Vn, self.phi_vertices, self.X, exact=True))
        return self.evaluate(self.V)  # exact, not the proxy transfer of the display

    def display_vertices(self):
        """Posed mesh vertices (n, 3) float32 for drawing: the per-frame path, one float32
        product with the frame change folded into the coefficients (relative error about 1e-7
        of the shape's size)."""
        X = self.X * self.frame.scale
        X[3] += self.frame.center
        if self.proxy is None:
            return (X.T.astype(np.float32) @ self._basis_T).T
        if self._Vn32 is None:
            self._Vn32 = self.Vn.astype(np.float32)
        # The frame change is in X; the proxies' offsets stay in the unit frame, which is
        # where the Jacobian rows differentiate.
        return display_positions(self._Vn32, X[:3], X[3], self.proxy, self._proxy_T, X[AFFINE_ROWS:])

    def evaluate(self, points, chunk=_CHUNK):
        """Deform any points (k, 3) of the user's frame (another mesh, a point cloud) with the
        current coefficients; returns (k, 3) in the user's frame."""
        P = self.frame.to_unit(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        out = np.empty_like(P)
        for s in range(0, P.shape[0], chunk):
            part = P[s:s + chunk]
            out[s:s + chunk] = evaluate(part, self._exact_rows(part), self.X)
        return self.frame.from_unit(out)

    def point_tracker(self, points):
        """A callable giving the current positions (k, 3) of fixed points (k, 3) of the user's
        frame, with their basis rows computed once (spheres and centres that follow the pose)."""
        P = self.frame.to_unit(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        phi = self._exact_rows(P)

        def positions():
            return self.frame.from_unit(evaluate(P, phi, self.X))

        return positions

    def sphere_geometry(self):
        """Sphere centres (nb, 3) and radii (nb,) in the user's frame (rest pose)."""
        return (self.frame.from_unit(self.spheres.centers), self.spheres.radii * self.frame.scale)

    def center_positions(self):
        """IRBF centres (m, 3) in the user's frame."""
        return self.frame.from_unit(self.centers)


def warm_cache(V, F, params=None, cache=True, progress=None, density=None):
    """Compute the precomputation of (V, F) with ``params`` into the on-disk cache (a no-op
    when it is there already); for background processes that get methods ready ahead.

    Returns
    -------
    bool
        True when the entry was already in the cache.
    """
    return Deformer(V, F, params, progress=progress, density=density, cache=cache).cache_hit
