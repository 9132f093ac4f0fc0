"""Every setting of the pipeline, and the one rule for what a change of each invalidates.

The pipeline's derived data, from the most to the least work to redo::

    precompute  grid, spheres, centres, interior distances (and the on-disk cache entry)
    basis       the IRBF rows of the structure points and vertices
    weights     the rigidity weights of the spheres
    solver      the factored global matrix
    nothing     read at every solve

A parameter invalidates its own stage and every stage after it.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np

from .errors import IRBFError

#: The stages of derived data, in the order they are built.
STAGES = ("precompute", "basis", "weights", "solver", "nothing")

#: The first stage a change of each parameter invalidates.
INVALIDATES = {
    "distance": "precompute", "n_centers": "precompute", "sampling": "precompute",
    "sphere_method": "precompute", "grid_resolution": "precompute",
    "radius_factor": "precompute", "max_overlap": "precompute",
    "min_sphere_radius": "precompute", "max_spheres": "precompute", "min_spheres": "precompute",
    "sphere_coverage": "precompute", "seed": "precompute",
    "proxy_threshold": "precompute", "proxy_size": "precompute",
    "kernel": "basis", "h": "basis", "rank_tol": "basis", "fine_width": "basis", "fine_gap": "basis",
    "rim_weight": "weights", "weight_power": "weights",
    "lam": "solver", "fine_lambda": "solver", "constraint_weight": "solver", "constraint_mode": "solver",
    "iterations": "nothing",
}


def invalidated_stage(changed):
    """The earliest stage that a change of the parameters ``changed`` (names) invalidates,
    or None when nothing changed."""
    stages = [STAGES.index(INVALIDATES[name]) for name in changed]
    return STAGES[min(stages)] if stages else None


def parameters_of(stage):
    """Names of the parameters whose change invalidates ``stage`` exactly (not earlier)."""
    return tuple(name for name, first in INVALIDATES.items() if first == stage)


@dataclass
class IRBFParams:
    """Every setting of the pipeline; lengths are in the unit frame (bounding-box diagonal 1).

    The defaults were chosen by measurement (``docs/parameters.md``): sweeps on the survey
    (``benchmarks/sweep.py``), part isolation (``benchmarks/isolation.py``). Meshes of more
    than ``proxy_threshold`` vertices are displayed through about ``proxy_size`` proxies
    (:mod:`irbf_core.proxy`), and those of more than 200k triangles run the geometric steps on
    a decimated copy (:func:`irbf_core.precompute.support_surface`); 0 turns both off.
    :data:`INVALIDATES` says what a change of each one redoes.
    """

    distance: str = "euclidean"
    n_centers: int = 150
    sampling: str = "fps"
    sphere_method: str = "packing"
    grid_resolution: int = 64
    radius_factor: float = 0.9
    max_overlap: float = 0.5
    min_sphere_radius: float = 0.0015
    max_spheres: int = 20_000
    min_spheres: int = 300
    sphere_coverage: float = 0.5
    kernel: str = "gaussian"
    rim_weight: float = 0.25
    h: float = 0.17
    lam: float = 1e-8
    rank_tol: float = 1e-5
    fine_width: float = 0.0
    fine_lambda: float = 1e-4
    fine_gap: float = 0.25
    weight_power: float = 1.0
    constraint_weight: float = 1e4
    constraint_mode: str = "auto"
    iterations: int = 10
    seed: int = 0
    proxy_threshold: int = 300_000
    proxy_size: int = 25_000

    #: Parameters that shape the precomputation (and the cache key).
    PRECOMPUTE_KEYS = parameters_of("precompute")

    def check(self):
        """Raise IRBFError on a value the pipeline cannot use; returns self."""
        from .basis import KERNELS
        from .distances import DISTANCE_METHODS
        from .sampling import SAMPLING_METHODS
        from .solver import CONSTRAINT_MODES
        from .spheres import SPHERE_METHODS

        choices = {"distance": tuple(DISTANCE_METHODS), "sampling": SAMPLING_METHODS,
                   "sphere_method": SPHERE_METHODS, "constraint_mode": CONSTRAINT_MODES,
                   "kernel": KERNELS}
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise IRBFError(f"{name} '{getattr(self, name)}' is not one of: {', '.join(allowed)}")
        positive = ("n_centers", "grid_resolution", "radius_factor", "max_spheres", "h", "lam",
                    "rank_tol", "constraint_weight", "sphere_coverage")
        for name in positive:
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise IRBFError(f"{name} must be positive (got {value})")
        if not (np.isfinite(self.rim_weight) and self.rim_weight >= 0):
            raise IRBFError(f"rim_weight must be >= 0 (0: the paper's three diameters; got {self.rim_weight})")
        if self.proxy_threshold < 0 or self.proxy_size < 1:
            raise IRBFError(f"proxy_threshold must be >= 0 (0: never) and proxy_size >= 1 "
                            f"(got {self.proxy_threshold}, {self.proxy_size})")
        if not (np.isfinite(self.fine_width) and 0 <= self.fine_width < 1):
            raise IRBFError(f"fine_width must be in [0, 1) (0: one kernel width; got {self.fine_width})")
        if not (np.isfinite(self.fine_lambda) and self.fine_lambda >= 0):
            raise IRBFError(f"fine_lambda must be >= 0 (got {self.fine_lambda})")
        if not (np.isfinite(self.fine_gap) and self.fine_gap >= 0):
            raise IRBFError(f"fine_gap must be >= 0 (0: a fine function at every centre; got {self.fine_gap})")
        if self.min_spheres < 0:
            raise IRBFError(f"min_spheres must be >= 0 (got {self.min_spheres})")
        if self.iterations < 0:
            raise IRBFError(f"iterations must be >= 0 (got {self.iterations})")
        return self

    def to_dict(self):
        return asdict(self)

    @staticmethod
    def from_dict(d):
        """Parameters from a dict (a saved session); unknown names are an error."""
        known = {f.name for f in fields(IRBFParams)}
        unknown = set(d) - known
        if unknown:
            raise IRBFError(f"unknown parameters: {', '.join(sorted(unknown))}")
        return IRBFParams(**d).check()

    def precompute_settings(self):
        """The values of :attr:`PRECOMPUTE_KEYS` as a dict (what the cache key is made of)."""
        return {name: getattr(self, name) for name in self.PRECOMPUTE_KEYS}


assert set(INVALIDATES) == {f.name for f in fields(IRBFParams)}, "every parameter has a stage"
