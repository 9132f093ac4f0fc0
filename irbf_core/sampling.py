"""IRBF centres on the surface: farthest point, random, and adaptive (density-driven) sampling."""
from __future__ import annotations

import numpy as np

from .errors import IRBFError

SAMPLING_METHODS = ("fps", "random", "adaptive")


def farthest_point_sampling(P, m, density=None, first=None):
    """Greedy farthest point sampling of ``m`` points among ``P``.

    Parameters
    ----------
    P : (n, 3) float64 array
        Candidate points (mesh vertices).
    m : int
        Number of samples, ``1 <= m <= n``.
    density : (n,) float array or None
        Relative sample density (> 0). Distances are scaled by ``sqrt(density)`` so a region of
        density 4 gets samples about half as far apart as one of density 1 (surface sampling).
    first : int or None
        Index of the first sample; by default the point farthest from the centroid, so the
        result does not depend on vertex order.

    Returns
    -------
    (m,) int64 array
        Indices into ``P``.
    """
    P = np.asarray(P, dtype=np.float64)
    n = P.shape[0]
    m = int(m)
    if not 1 <= m <= n:
        raise IRBFError(f"cannot take {m} samples from {n} points")
    scale = np.ones(n) if density is None else np.sqrt(np.asarray(density, dtype=np.float64))
    if first is None:
        first = int(np.argmax(np.einsum("ij,ij->i", P - P.mean(0), P - P.mean(0))))
    chosen = np.empty(m, dtype=np.int64)
    chosen[0] = first
    d2 = np.einsum("ij,ij->i", P - P[first], P - P[first])
    for k in range(1, m):
        chosen[k] = int(np.argmax(d2 * scale ** 2))
        diff = P - P[chosen[k]]
        np.minimum(d2, np.einsum("ij,ij->i", diff, diff), out=d2)
    return chosen


def sample_centers(V, F, m, method="fps", density=None, seed=0, max_candidates=None):
    """IRBF centres on the surface of (V, F).

    Parameters
    ----------
    V : (n, 3) float64 array
    F : (f, 3) int64 array
    m : int
        Number of centres; clipped to the number of vertices.
    method : {"fps", "random", "adaptive"}
        ``fps``: farthest point sampling of the vertices. ``random``: area-uniform random points
        of the surface. ``adaptive``: farthest point sampling driven by ``density``.
    density : (n,) float array or None
        Per-vertex density for ``adaptive`` (e.g. painted by the user); required there.
    seed : int
        Random seed for ``random`` (and for the candidate subset).
    max_candidates : int or None
        For ``fps``/``adaptive`` on huge meshes: sample among a seeded random subset of this
        many vertices.

    Returns
    -------
    C : (m, 3) float64 array
        Centre positions.
    """
    V = np.asarray(V, dtype=np.float64)
    m = min(int(m), V.shape[0])
    if m < 1:
        raise IRBFError("the number of IRBF centres must be at least 1")
    candidates = np.arange(V.shape[0])
    if max_candidates is not None and V.shape[0] > max_candidates and method != "random":
        candidates = np.sort(np.random.default_rng(seed).choice(V.shape[0], max_candidates,
                                                                replace=False))
    if method == "fps":
        return V[candidates[farthest_point_sampling(V[candidates], m)]]
    if method == "adaptive":
        if density is None:
            raise IRBFError("adaptive sampling needs a per-vertex density")
        density = np.asarray(density, dtype=np.float64)
        if density.shape != (V.shape[0],) or not np.all(np.isfinite(density)) or density.min() <= 0:
            raise IRBFError("adaptive density must be one positive finite value per vertex")
        return V[candidates[farthest_point_sampling(V[candidates], m, density=density[candidates])]]
    if method == "random":
        import igl

        _, _, X = igl.random_points_on_mesh(m, V, np.ascontiguousarray(F, dtype=np.int64),
                                            seed=int(seed))
        return np.asarray(X, dtype=np.float64)
    raise IRBFError(f"unknown sampling method '{method}' (use one of: {', '.join(SAMPLING_METHODS)})")
