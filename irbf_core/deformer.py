"""The public facade: from a mesh and handles to a posed mesh.

>>> from irbf_core import Deformer, Handle, load_mesh
>>> V, F = load_mesh("assets/octopus.obj")                      # doctest: +SKIP
>>> d = Deformer(V, F)                                           # spheres, centres, distances
>>> d.set_handles([Handle(anchor_ids), Handle(tip_ids, T)])     # doctest: +SKIP
>>> d.solve(iterations=50)                                       # doctest: +SKIP
>>> U = d.vertices()                                             # posed mesh, user frame
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from .basis import AFFINE_ROWS, evaluate, identity_coefficients, irbf_basis, normalized_rbf
from .distances import DISTANCE_METHODS, make_interior_distance
from .errors import IRBFError
from .frame import UnitFrame
from .handles import Handle, check_handles
from .mesh_io import validate_mesh
from .progress import Progress
from .rotations import identity_quaternions
from .rigidity import rest_edges, sphere_weights, structure_points
from .sampling import SAMPLING_METHODS, sample_centers
from .solver import CONSTRAINT_MODES, energy, solver_precompute, solver_solve
from .spheres import SPHERE_METHODS, fill_spheres
from .volume import voxelize_interior


@dataclass
class IRBFParams:
    """Every setting of the pipeline; lengths are in the unit frame (bounding-box diagonal 1).

    The defaults were chosen by sweeps on the deformation survey (``benchmarks/sweep.py``,
    numbers in ``docs/parameters.md``).
    """

    distance: str = "euclidean"
    n_centers: int = 150
    sampling: str = "fps"
    sphere_method: str = "packing"
    grid_resolution: int = 64
    radius_factor: float = 0.9
    max_overlap: float = 0.5
    min_sphere_radius: float = 0.004
    max_spheres: int = 1000
    h: float = 0.05
    lam: float = 1e-6
    weight_power: float = 1.0
    constraint_weight: float = 1e4
    constraint_mode: str = "auto"
    iterations: int = 10
    seed: int = 0

    def check(self):
        """Raise IRBFError on a value the pipeline cannot use."""
        choices = {"distance": tuple(DISTANCE_METHODS), "sampling": SAMPLING_METHODS,
                   "sphere_method": SPHERE_METHODS, "constraint_mode": CONSTRAINT_MODES}
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise IRBFError(f"{name} '{getattr(self, name)}' is not one of: {', '.join(allowed)}")
        positive = ("n_centers", "grid_resolution", "radius_factor", "max_spheres", "h", "lam",
                    "constraint_weight")
        for name in positive:
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise IRBFError(f"{name} must be positive (got {value})")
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
                       "radius_factor", "max_overlap", "min_sphere_radius", "max_spheres", "seed")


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

    Attributes
    ----------
    X : (K, 3) float64 array
        Current coefficients in the unit frame (warm start of the next solve).
    timings : dict
        Seconds spent in each precomputation stage and in the last factor and solve.
    """

    def __init__(self, V, F, params=None, progress=None, density=None):
        self.params = (params or IRBFParams()).check()
        self.V, self.F = validate_mesh(V, F)
        self.frame = UnitFrame.of(self.V)
        self.Vn = self.frame.to_unit(self.V)
        self.timings = {}
        self._precompute(Progress(progress, [("volume", 2), ("spheres", 2), ("centers", 1),
                                             ("distances", 4), ("basis", 1)]), density)
        self.X = identity_coefficients(self.m)
        self._quaternions = identity_quaternions(len(self.spheres))
        self.sphere_transforms = np.tile(np.eye(3), (len(self.spheres.radii), 1, 1))
        self._edge_targets = self._rest_edges.copy()
        self.handles = []
        self._constrained = None  # vertex ids whose set defines the factorisation
        self._targets = np.zeros((0, 3))
        self._solver = None

    # ----------------------------------------------------------------- precomputation
    def _precompute(self, progress, density):
        p = self.params
        clock = time.perf_counter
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
                                      density=density, seed=p.seed)
        self.timings["centers"] = clock() - t

        t = clock()
        progress.report("distances", 0.0)
        self.distance = make_interior_distance(p.distance, self.Vn, self.F, self.centers,
                                               grid=self.grid, progress=progress.sub("distances"))
        plus, minus = structure_points(self.spheres.centers, self.spheres.radii)
        D_plus = self.distance(plus.reshape(-1, 3))
        D_minus = self.distance(minus.reshape(-1, 3))
        D_vertices = self.distance(self.Vn)
        self.timings["distances"] = clock() - t

        t = clock()
        progress.report("basis", 0.0)
        self._set_basis(D_plus, D_minus, D_vertices, plus, minus)
        self.timings["basis"] = clock() - t
        progress.report("basis", 1.0)

    def _set_basis(self, D_plus, D_minus, D_vertices, plus, minus):
        h = self.params.h
        self._D_structure = (D_plus, D_minus)
        self._D_vertices = D_vertices
        self.G = irbf_basis(plus.reshape(-1, 3), D_plus, h) - irbf_basis(minus.reshape(-1, 3), D_minus, h)
        # float32 halves the per-frame memory traffic; the affine part stays float64 (exact).
        self.phi_vertices = normalized_rbf(D_vertices, h, dtype=np.float32)
        self._rest_edges = rest_edges(self.spheres.radii)
        self.weights = sphere_weights(self.spheres.radii, self.params.weight_power)

    @property
    def m(self):
        """Number of IRBF centres."""
        return self.centers.shape[0]

    # ----------------------------------------------------------------- parameters
    def set_params(self, **changes):
        """Change solve parameters (``h``, ``lam``, ``weight_power``, constraint settings,
        ``iterations``) without redoing the precomputation. The pose is kept."""
        heavy = [k for k in changes if k in IRBFParams.PRECOMPUTE_KEYS]
        if heavy:
            raise IRBFError(f"changing {', '.join(heavy)} needs a new Deformer (precomputation)")
        new = replace(self.params, **changes).check()
        if new.h != self.params.h:
            plus, minus = structure_points(self.spheres.centers, self.spheres.radii)
            self.params = new
            self._set_basis(*self._D_structure, self._D_vertices, plus, minus)
        if new.weight_power != self.params.weight_power:
            self.weights = sphere_weights(self.spheres.radii, new.weight_power)
        self.params = new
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
        changes; moving handles only changes targets."""
        handles = list(handles)
        check_handles(handles, self.V.shape[0])
        owner = np.full(self.V.shape[0], -1, dtype=np.int64)
        for k, h in enumerate(handles):
            owner[h.vertices] = k
        ids = np.flatnonzero(owner >= 0)
        targets = np.zeros((ids.size, 3))
        for k, h in enumerate(handles):
            mine = owner[ids] == k
            targets[mine] = h.targets(self.V)[np.isin(h.vertices, ids[mine])]
        self.handles = handles
        self._targets = self.frame.to_unit(targets) if ids.size else np.zeros((0, 3))
        if self._constrained is None or not np.array_equal(ids, self._constrained):
            self._constrained = ids
            self._solver = None

    def _solver_data(self):
        if self._solver is None:
            t = time.perf_counter()
            ids = self._constrained if self._constrained is not None else np.zeros(0, np.int64)
            B = np.hstack([self.Vn[ids], np.ones((ids.size, 1)), self.phi_vertices[ids]])
            p = self.params
            self._solver = solver_precompute(self.G, self.weights, B, p.lam, p.constraint_weight,
                                             p.constraint_mode)
            self.timings["factor"] = time.perf_counter() - t
        return self._solver

    @property
    def constraint_mode(self):
        """The mode in use, ``soft`` or ``hard`` (``auto`` resolved)."""
        return self._solver_data().mode

    # ----------------------------------------------------------------- solving
    def solve(self, iterations=None, energies=None):
        """Run local/global iterations from the current coefficients; returns ``X`` (K, 3)."""
        data = self._solver_data()
        iterations = self.params.iterations if iterations is None else iterations
        t = time.perf_counter()
        self.X = solver_solve(data, self._edge_targets, self._targets, self.X, iterations,
                              quaternions=self._quaternions, energies=energies)
        self.timings["solve"] = time.perf_counter() - t
        return self.X

    def energy(self):
        """Energy of the current coefficients (best rotations)."""
        return energy(self._solver_data(), self.X, self._edge_targets, self._targets)

    def reset_pose(self):
        """Back to the identity map (handles keep their transforms until changed)."""
        self.X = identity_coefficients(self.m)
        self._quaternions = identity_quaternions(len(self.spheres))

    # ----------------------------------------------------------------- evaluation
    def vertices(self, dtype=np.float64):
        """Posed mesh vertices (n, 3) in the user's frame."""
        U = evaluate(self.Vn, self.phi_vertices, self.X)
        U = U * self.frame.scale + self.frame.center
        return U.astype(dtype, copy=False)

    def evaluate(self, points, chunk=200_000):
        """Deform any points (k, 3) of the user's frame (another mesh, a point cloud) with the
        current coefficients; returns (k, 3) in the user's frame."""
        P = self.frame.to_unit(np.asarray(points, dtype=np.float64).reshape(-1, 3))
        out = np.empty_like(P)
        for s in range(0, P.shape[0], chunk):
            part = P[s:s + chunk]
            phi = normalized_rbf(self.distance(part), self.params.h)
            out[s:s + chunk] = evaluate(part, phi, self.X)
        return self.frame.from_unit(out)

    def sphere_geometry(self):
        """Sphere centres (nb, 3) and radii (nb,) in the user's frame (rest pose)."""
        return (self.frame.from_unit(self.spheres.centers), self.spheres.radii * self.frame.scale)

    def center_positions(self):
        """IRBF centres (m, 3) in the user's frame."""
        return self.frame.from_unit(self.centers)
