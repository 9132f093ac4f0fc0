"""The public facade: from a mesh and handles to a posed mesh.

A :class:`Deformer` composes the pipeline's values and keeps only the pose::

    pre = precompute_cached(V, F, params, ...)      # grid, spheres, centres, distances
    basis = build_basis(pre, params.h, ...)         # IRBF rows
    weights = octahedron_weights(...)               # rigidity weights
    data = solver_precompute(basis.G, weights, ...) # the factored global matrix, per handle set
    X = solver_solve(data, ...)                     # every frame

>>> from irbf_core import Deformer, Handle, load_mesh
>>> V, F = load_mesh("bunny.off")                                # doctest: +SKIP
>>> d = Deformer(V, F)                                           # doctest: +SKIP
>>> d.set_handles([Handle(anchor_ids), Handle(tip_ids, T)])     # doctest: +SKIP
>>> d.solve(iterations=50)                                       # doctest: +SKIP
>>> U = d.vertices()                                             # doctest: +SKIP
"""
from __future__ import annotations

import time
from dataclasses import replace

import numba
import numpy as np

from .basis import (AFFINE_ROWS, build_basis, evaluate, exact_rows, fine_coefficient_rows,
                    identity_coefficients, normalized_rbf)
from .display import (PARALLEL_CODE_BYTES, PathChooser, _accumulate_shares, quantize_rows,
                      quantized_positions)
from .errors import IRBFError
from .handles import check_handles
from .mesh_io import validate_mesh
from .params import STAGES, IRBFParams, invalidated_stage
from .precompute import CHUNK, precompute_cached
from .precompute import STAGES as PRECOMPUTE_STAGES
from .progress import Progress
from .proxy import JACOBIAN_STEP, display_positions, jacobian_points
from .rigidity import octahedron_weights
from .rotations import blend_quaternions, identity_quaternions, matrices_to_quaternions
from .solver import (AndersonHistory, SolveCarry, energy, group_constraint_terms, group_moments,
                     group_targets, rigidity_system, solver_precompute, solver_solve,
                     warm_solver_kernels)
from .threads import numba_on_every_core, single_threaded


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
    support : (Vs (s, 3), Fs (t, 3)) or None
        The surface whose inside is filled (user's frame), when ``V`` are points that are not
        a mesh's vertices: a point cloud's reconstructed surface
        (:func:`irbf_core.objects.load_object` makes it), a tetrahedral mesh's boundary.
        ``F`` is then None (or the triangles to keep). None: the mesh (V, F) itself, or its
        decimation for a large mesh displayed through a proxy
        (:func:`irbf_core.precompute.support_surface`).

    Attributes
    ----------
    pre : Precomputation
    basis : Basis
    X : (K, 3) float64 array
        Current coefficients in the unit frame (warm start of the next solve).
    timings : dict
        Seconds spent in each precomputation stage and in the last factor and solve.
    """

    def __init__(self, V, F, params=None, progress=None, density=None, cache=False, support=None):
        self.params = (params or IRBFParams()).check()
        if support is None:
            self.V, F = validate_mesh(V, F)
        else:
            self.V, F, support = validate_points_and_support(V, F, support)
        progress = Progress(progress, PRECOMPUTE_STAGES)
        self.pre = precompute_cached(self.V, F, self.params, progress, density, cache, support)
        self.timings = dict(self.pre.timings)
        t = time.perf_counter()
        progress.report("basis", 0.0)
        self._build(STAGES[1])
        if not self.pre.cache_hit:
            self.timings["basis"] = time.perf_counter() - t
        progress.report("basis", 1.0)
        self.sphere_transforms = np.tile(np.eye(3), (len(self.spheres), 1, 1))
        self._edge_targets = self.basis.rest_edges.copy()
        self.handles = []
        self._constrained = None  # vertex ids whose set defines the factorisation
        self._groups = []  # rows of the constrained ids owned by each handle
        self._carry = SolveCarry()  # the last solve's products, for a solve from its result
        self._transforms_unit = np.zeros((0, 4, 4))
        self._Vn32 = None
        self.reset_pose()

    # ----------------------------------------------------------------- derived data
    def _build(self, stage):
        """Rebuild the derived data from ``stage`` on (:data:`irbf_core.params.STAGES`): the
        one place that says what depends on what."""
        p = self.params
        first = STAGES.index(stage)
        if first <= STAGES.index("basis"):
            self.basis = build_basis(self.pre, p.h, p.kernel, p.rank_tol, fine_width=p.fine_width,
                                     fine_gap=p.fine_gap)
            self._display_paths = PathChooser()  # its times are of these rows' size
            self._last_rows = None  # constrained ids, their rows and B^T B (this basis)
        if first <= STAGES.index("weights"):
            self.weights, bending = octahedron_weights(self.spheres.radii, p.weight_power, p.rim_weight)
            self._bending_weights = bending.reshape(-1)
        if first <= STAGES.index("solver"):
            self._system = None  # the handle-independent part of the global matrix
            self._solver = None

    def _solver_data(self):
        """The factored global step for the current handle set and settings (built on use)."""
        if self._solver is None:
            t = time.perf_counter()
            p = self.params
            with single_threaded():
                if self._system is None:
                    # The fine block's penalty is rotation-free like the bending term: both go
                    # into the constant matrix.
                    fine = fine_coefficient_rows(self.basis)
                    self._system = rigidity_system(
                        self.basis.G, self.weights, p.lam,
                        np.vstack([self.basis.bending_rows, fine]),
                        np.concatenate([self._bending_weights, np.full(fine.shape[0], p.fine_lambda)]))
                ids = self._constrained if self._constrained is not None else np.zeros(0, np.int64)
                B, BtB = self._constraint_rows(ids)
                self._solver = solver_precompute(None, None, B, p.lam, p.constraint_weight,
                                                 p.constraint_mode, system=self._system, BtB=BtB)
                self._moments = group_moments(self._solver, self._groups)
            self.timings["factor"] = time.perf_counter() - t
        return self._solver

    def _constraint_rows(self, ids):
        """Rows ``B`` (nc, K) of the constrained vertices ``ids`` (sorted) and ``B^T B``, from
        the last handle set's where the two overlap: adding, growing or removing a handle costs
        the rows that changed, not a gather and a product over every constrained vertex (half
        of a new handle set's time on the armadillo)."""
        def rows(v):
            return np.hstack([self.Vn[v], np.ones((v.size, 1)), self.vertex_rbf_rows(v)])

        last = self._last_rows
        if last is not None:
            old_ids, old_B, old_BtB = last
            # Membership through a mask over the vertices: np.isin sorted both id sets.
            member = np.zeros(self.V.shape[0], dtype=bool)
            member[old_ids] = True
            kept = member[ids]
            member[old_ids] = False
            member[ids] = True
            gone = ~member[old_ids]
        if last is None or (ids.size - kept.sum()) + gone.sum() > ids.size // 2:
            B = rows(ids)
            BtB = B.T @ B
        else:
            B = np.empty((ids.size, self.rank + AFFINE_ROWS))
            new = rows(ids[~kept])
            _merge_rows(kept, old_B, gone, new, B)
            BtB = old_BtB.copy()
            if new.shape[0]:
                BtB += new.T @ new
            if gone.any():
                BtB -= old_B[gone].T @ old_B[gone]
        self._last_rows = (ids, B, BtB)
        return B, BtB

    # ----------------------------------------------------------------- the precomputation
    @property
    def Vn(self):
        """Rest vertices (n, 3) in the unit frame."""
        return self.pre.Vn

    @property
    def F(self):
        return self.pre.F

    @property
    def frame(self):
        return self.pre.frame

    @property
    def spheres(self):
        return self.pre.spheres

    @property
    def centers(self):
        """IRBF centres (m, 3), unit frame."""
        return self.pre.centers

    @property
    def distance(self):
        return self.pre.distance

    @property
    def grid(self):
        return self.pre.grid

    @property
    def proxy(self):
        return self.pre.proxy

    @property
    def large_display(self):
        """Whether the display takes the passes of a large mesh: through proxies, or from
        :data:`~irbf_core.display.PARALLEL_CODE_BYTES` of rows up on every core when measured
        faster (:func:`warm_kernels` with ``large_display``)."""
        codes = self.basis.display_codes
        return self.proxy is not None or (codes is not None
                                          and codes.codes.nbytes >= PARALLEL_CODE_BYTES)

    @property
    def cache_hit(self):
        return self.pre.cache_hit

    @property
    def m(self):
        """Number of IRBF centres."""
        return self.pre.m

    @property
    def rank(self):
        """Number of RBF coefficient directions solved for (``<= m - 1``; ``2 m - 1`` with
        ``fine_width``)."""
        return self.basis.rank

    @property
    def rbf_directions(self):
        """``W`` (m, r), (m + s, r) with ``fine_width`` (s fine functions): the paper's
        coefficients are ``a = W z``."""
        return self.basis.directions

    @property
    def G(self):
        return self.basis.G

    @property
    def phi_vertices(self):
        """Reduced RBF rows of the vertices, (n, r) float32: a view of the display basis, or,
        on a proxy, computed for every vertex (large: n x r)."""
        if self.proxy is None:
            return self.basis.display_T[AFFINE_ROWS:].T
        return self.vertex_rbf_rows(np.arange(self.Vn.shape[0])).astype(np.float32)

    def vertex_rbf_rows(self, ids):
        """Exact reduced RBF rows (len(ids), r) float64 of the vertices ``ids``."""
        if self.proxy is None:
            return self.basis.display_T[AFFINE_ROWS:, ids].T.astype(np.float64)
        return self._exact_rows(self.Vn[np.asarray(ids)])

    def _exact_rows(self, P, chunk=CHUNK):
        """Reduced RBF rows (len(P), r) float64 of unit-frame points ``P``, from the distance."""
        return exact_rows(self.pre, self.basis, P, chunk)

    def rbf_coefficients(self):
        """The paper's coefficients ``a_j`` (m, 3) of the current map (``a = W z``); (2 m, 3),
        (m + s, 3), the wide block's first, with ``fine_width``."""
        return self.rbf_directions @ self.X[AFFINE_ROWS:]

    # ----------------------------------------------------------------- parameters
    def set_params(self, **changes):
        """Change settings that need no new precomputation (:data:`irbf_core.params.INVALIDATES`:
        ``h``, ``kernel``, ``rim_weight``, ``lam``, constraint settings, ``iterations``, ...).

        The pose is kept: after a new basis (``h``, ``kernel``, ``rank_tol``) the next solve
        starts again from the spheres' current rotations.
        """
        new = replace(self.params, **changes).check()
        changed = [k for k in changes if getattr(new, k) != getattr(self.params, k)]
        stage = invalidated_stage(changed)
        if stage == "precompute":
            heavy = [k for k in changed if k in IRBFParams.PRECOMPUTE_KEYS]
            raise IRBFError(f"changing {', '.join(heavy)} needs a new Deformer (precomputation)")
        self.params = new
        if stage is None or stage == "nothing":
            return
        self._build(stage)
        if stage == "basis":
            self.X = identity_coefficients(self.rank)
            self._seeded = not self._cold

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
        self._edge_targets = np.einsum("bjk,bik->bij", S, self.basis.rest_edges)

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
        with single_threaded():
            if cold:
                self._quaternions = self._seed_quaternions()
            self.X = solver_solve(data, self._edge_targets, self._constraint_targets(), self.X,
                                  iterations, quaternions=self._quaternions, energies=energies,
                                  seed_rotations=cold or self._seeded, carry=self._carry)
        self._cold = self._cold and iterations == 0
        self._seeded = self._seeded and iterations == 0
        self.timings["solve"] = time.perf_counter() - t
        return self.X

    def _seed_quaternions(self):
        """Per-sphere rotations blended from the handles' rotations (nb, 4)."""
        q_handles = matrices_to_quaternions(np.array([self.frame.linear_to_unit(h.transform[:3, :3])
                                                      for h in self.handles]))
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
        self._seeded = False  # next solve starts from the rotations given (adopt_pose)

    # ----------------------------------------------------------------- evaluation
    def vertices(self):
        """Posed mesh vertices (n, 3) float64 in the user's frame, evaluated in float64."""
        if self.proxy is None:
            return self.frame.from_unit(evaluate(self.Vn, self.phi_vertices, self.X, exact=True))
        return self.evaluate(self.V)  # exact, not the proxy transfer of the display

    def display_vertices(self, precise=False):
        """Posed mesh vertices (n, 3) float32 for drawing: the per-frame path, one pass over the
        16-bit rows (:mod:`irbf_core.display`) with the frame change folded into the
        coefficients (4.5e-5 of the diagonal on the armadillo bent by 60 degrees).
        ``precise=True`` reads the float32 rows instead (relative error about 1e-7, twice the
        bytes): for what measures the posed shape, such as edge stretch."""
        X = self.frame.coefficients_to_user(self.X)
        if self.proxy is None:
            with single_threaded():
                if precise:
                    return (X.T.astype(np.float32) @ self.basis.display_T).T
                return quantized_positions(self.basis.display_codes, X, self._display_paths)
        if self._Vn32 is None:
            self._Vn32 = self.Vn.astype(np.float32)
        # The frame change is in X; the proxies' offsets stay in the unit frame, which is
        # where the Jacobian rows differentiate.
        with numba_on_every_core():  # memory-bound passes over every vertex
            return display_positions(self._Vn32, X[:3], X[3], self.proxy, self.basis.proxy_T,
                                     X[AFFINE_ROWS:])

    def evaluate(self, points, chunk=CHUNK):
        """Deform any points (k, 3) of the user's frame (another mesh, a point cloud) with the
        current coefficients; returns (k, 3) in the user's frame."""
        P = self.frame.to_unit(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        out = np.empty_like(P)
        for s in range(0, P.shape[0], chunk):
            part = P[s:s + chunk]
            out[s:s + chunk] = evaluate(part, self._exact_rows(part), self.X)
        return self.frame.from_unit(out)

    def jacobians(self, points, step=JACOBIAN_STEP):
        """Jacobians (k, 3, 3) of the map at points (k, 3) of the user's frame, by central
        differences of :meth:`evaluate` (``step`` of the bounding-box diagonal): ``J[i] @ v``
        is how a small offset ``v`` at point i moves."""
        P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        k = P.shape[0]
        h = step * self.frame.scale
        moved = self.evaluate(jacobian_points(P, h))
        plus, minus = moved[:3 * k].reshape(3, k, 3), moved[3 * k:].reshape(3, k, 3)
        return np.transpose((plus - minus) / (2.0 * h), (1, 2, 0))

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


def validate_points_and_support(V, F, support, name="points"):
    """Check the posed points ``V`` (n, 3), their triangles ``F`` (None or (f, 3)) and a
    support surface ``(Vs, Fs)``; returns them as float64 / int64 arrays (F (0, 3) for
    points alone). Raises IRBFError naming ``name`` or the support surface."""
    from .pointcloud import check_points

    V = check_points(V, name)
    if F is None or np.asarray(F).size == 0:
        F = np.zeros((0, 3), dtype=np.int64)
    else:
        V, F = validate_mesh(V, F, name=name)
    Vs, Fs = validate_mesh(support[0], support[1], name="support surface")
    return V, F, (Vs, Fs)


def warm_cache(V, F, params=None, cache=True, progress=None, density=None, support=None):
    """Compute the precomputation of (V, F) with ``params`` (and a support surface, see
    :class:`Deformer`) into the on-disk cache (nothing to do when it is there already); for
    background processes that get methods ready ahead.

    Returns
    -------
    bool
        True when the entry was already in the cache.
    """
    if support is None:
        V, F = validate_mesh(V, F)
    else:
        V, F, support = validate_points_and_support(V, F, support)
    params = (params or IRBFParams()).check()
    return precompute_cached(V, F, params, progress, density, cache, support).cache_hit


@numba.njit(cache=True)
def _merge_rows(kept, old_rows, gone, new_rows, out):
    """Rows of a new sorted id set from the last one's: ``out[i]`` is the next old row not
    ``gone`` where ``kept[i]``, else the next of ``new_rows``. Both id sets are sorted, so the
    kept rows keep their order; one pass of row copies, where numpy's masked scatter took
    several times as long on thousands of rows."""
    j = 0
    t = 0
    for i in range(kept.size):
        if kept[i]:
            while gone[j]:
                j += 1
            for c in range(out.shape[1]):  # element loops: row slices compile 3 s slower
                out[i, c] = old_rows[j, c]
            j += 1
        else:
            for c in range(out.shape[1]):
                out[i, c] = new_rows[t, c]
            t += 1


def warm_kernels(progress=None, large_display=True):
    """Compile (or load from numba's on-disk cache) the compiled kernels a frame uses: the local
    step's rotations, the solver's acceleration and the display, on tiny inputs of the types a
    frame passes. Call it while something else waits anyway (the precomputation), so that the
    first drag runs at full speed instead of compiling for seconds: after an install, or an
    upgrade, compiling them takes 10-25 s on two cores; loading them from the cache 0.5 s.

    Parameters
    ----------
    progress : callable or None
        ``progress(fraction)`` after each group of kernels.
    large_display : bool
        Also the display passes only a large mesh takes (through proxies, or every core over
        :data:`~irbf_core.display.PARALLEL_CODE_BYTES` of rows and more;
        :attr:`Deformer.large_display`): 7-9 s of the compile that other meshes need not wait
        for.

    Returns
    -------
    float
        The seconds it took.
    """
    from .metrics import VertexStretch
    from .proxy import Proxy, display_positions
    from .rotations import fit_rotations_warm, local_step

    t = time.perf_counter()
    rng = np.random.default_rng(0)

    def rotations():
        edges = rng.normal(size=(2, 3, 3))
        q = identity_quaternions(2)
        local_step(edges, edges, edges, np.ones((2, 3)), q)
        fit_rotations_warm(edges, q)
        matrices_to_quaternions(np.tile(np.eye(3), (2, 1, 1)))

    def solver():
        history = AndersonHistory(2)
        for _ in range(3):
            history.extrapolate(rng.normal(size=3), rng.normal(size=3), rng.normal(size=2))
        rows = rng.normal(size=(3, 5))
        _merge_rows(np.array([True, False]), rows[:2], np.array([False, True]), rows[2:],
                    rows[:2].copy())
        data = solver_precompute(rng.normal(size=(6, 5)), np.ones((2, 3)), rows, 1.0)
        group_moments(data, [np.array([0, 1]), np.array([2])])  # a new handle set's moments
        warm_solver_kernels()  # the iterations' products and energy

    def display():
        quantized_positions(quantize_rows(np.ones((6, 4), np.float32)), np.zeros((6, 3)))
        for dtype in (np.float32, np.float64):  # a new handle set's rows, from either precision
            normalized_rbf(np.ones((2, 3), dtype), 0.2)
            VertexStretch(np.eye(3), np.array([[0, 1, 2]]))(np.eye(3, dtype=dtype))  # the heat map

    def large():
        points = rng.normal(size=(4, 3)).astype(np.float32)
        proxy = Proxy(np.array([0, 1]), np.array([0, 0, 1, 1], dtype=np.int32), points)
        display_positions(points, np.eye(3), np.zeros(3), proxy, np.zeros((2, 8), np.float32),
                          np.zeros((2, 3)))
        _accumulate_shares(np.ones((2, 4), np.int16), np.zeros((2, 3), np.float32),
                           np.zeros((3, 4), np.float32), 1)  # the display of 20 MB of codes up

    groups = [rotations, solver, display] + ([large] if large_display else [])
    for done, group in enumerate(groups, 1):
        group()
        if progress is not None:
            progress(done / len(groups))
    return time.perf_counter() - t
