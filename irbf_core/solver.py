"""Local/global solver of the sphere ARAP energy in the IRBF coefficients (precompute/solve).

Energy in the unknowns X (K x 3) and rotations M_b::

    E = sum_b sum_i w_ib || M_b S_b e_ib - (G X)_ib ||^2  +  lambda sum_j ||a_j||^2
        (+ c / n_c * sum_k || B_k X - q_k ||^2  for soft constraints)

subject, for hard constraints, to ``B X = Q``. The local step fits every M_b at once (batched
3x3 SVD); the global step is one linear solve whose matrix depends only on the spheres, the
constrained points and the weights, so it is factored once in :func:`solver_precompute` and
every iteration is a back-substitution with a new right-hand side.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .basis import AFFINE_ROWS
from .errors import IRBFError

CONSTRAINT_MODES = ("auto", "soft", "hard")

#: Tikhonov weight pulling the affine part towards the identity. Translation is otherwise free
#: when nothing is constrained; 1e-9 is far below any term that matters (energies are O(1e-3)).
AFFINE_GAUGE = 1e-9


@dataclass
class SolverData:
    """What :func:`solver_precompute` factors; pass it to :func:`solver_solve`.

    Attributes
    ----------
    G : (3 nb, K) float64 array
        Deformed edge ``(b, i)`` is row ``3 b + i`` of ``G @ X``.
    weights : (nb, 3) float64 array
    GtW : (K, 3 nb) float64 array
        ``G^T diag(w)``, the right-hand side operator.
    B : (nc, K) float64 array
        Basis rows of the constrained points.
    mode : {"soft", "hard"}
    lam : float
    constraint_weight : float
    factor : tuple
        Cholesky factor (soft) or LU factor of the KKT matrix (hard).
    """

    G: np.ndarray
    weights: np.ndarray
    GtW: np.ndarray
    B: np.ndarray
    mode: str
    lam: float
    constraint_weight: float
    factor: tuple

    @property
    def K(self):
        return self.G.shape[1]


def _gauge_rows(K):
    """Diagonal weights (K,) of the regularisation: lambda-part flags and affine gauge flags."""
    affine = np.zeros(K)
    affine[:AFFINE_ROWS] = 1.0
    return affine


def solver_precompute(G, weights, B, lam, constraint_weight=1e4, mode="auto", max_hard=None):
    """Build and factor the global step.

    Parameters
    ----------
    G : (3 nb, K) float64 array
        Edge rows of the rigidity structures.
    weights : (nb, 3) float64 array
        Edge weights ``w_ib``.
    B : (nc, K) float64 array
        Basis rows of the constrained points (may be empty).
    lam : float
        Weight of ``sum_j ||a_j||^2``.
    constraint_weight : float
        Soft constraint weight ``c`` (the term is ``c / n_c * sum ||B X - q||^2``).
    mode : {"auto", "soft", "hard"}
        ``hard`` meets the constraints exactly through a KKT system (needs fewer constrained
        points than unknowns per coordinate); ``auto`` uses hard when ``nc <= max_hard``.
    max_hard : int or None
        Largest constraint count for which ``auto`` picks hard; default ``(K - 4) // 4``.

    Returns
    -------
    SolverData
    """
    if mode not in CONSTRAINT_MODES:
        raise IRBFError(f"unknown constraint mode '{mode}' (use one of: {', '.join(CONSTRAINT_MODES)})")
    if not lam > 0:
        raise IRBFError("lambda must be positive: without it translation is represented twice "
                        "(t and equal a_j) and the system is singular")
    G = np.ascontiguousarray(G, dtype=np.float64)
    B = np.ascontiguousarray(B, dtype=np.float64).reshape(-1, G.shape[1])
    K = G.shape[1]
    nc = B.shape[0]
    w = np.ascontiguousarray(weights, dtype=np.float64).reshape(-1)
    GtW = (G * w[:, None]).T.copy()
    affine = _gauge_rows(K)
    H = GtW @ G
    H[np.diag_indices(K)] += lam * (1.0 - affine) + AFFINE_GAUGE * affine
    if max_hard is None:
        max_hard = max((K - AFFINE_ROWS) // 4, 1)
    if mode == "auto":
        mode = "hard" if 0 < nc <= max_hard else "soft"
    if mode == "hard":
        if nc > K - AFFINE_ROWS:
            raise IRBFError(f"{nc} constrained points are too many for hard constraints with "
                            f"{K - AFFINE_ROWS} centres; use soft constraints")
        KKT = np.zeros((K + nc, K + nc))
        KKT[:K, :K] = H
        KKT[:K, K:] = B.T
        KKT[K:, :K] = B
        factor = scipy.linalg.lu_factor(KKT, check_finite=False)
        if not np.all(np.isfinite(factor[0])) or np.min(np.abs(np.diag(factor[0]))) < 1e-14 * np.abs(factor[0]).max():
            raise IRBFError("hard constraints are dependent (coinciding points?); use soft constraints")
    else:
        if nc:
            H += (constraint_weight / nc) * (B.T @ B)
        try:
            factor = scipy.linalg.cho_factor(H, lower=False, check_finite=False)
        except np.linalg.LinAlgError:
            raise IRBFError("the global system is not positive definite; increase lambda") from None
    return SolverData(G=G, weights=w.reshape(-1, 3), GtW=GtW, B=B, mode=mode, lam=float(lam),
                      constraint_weight=float(constraint_weight), factor=factor)


def fit_rotations(deformed, targets, weights):
    """Batched weighted Procrustes: the rotation of each sphere that best maps its target edges
    onto its deformed edges.

    Parameters
    ----------
    deformed : (nb, 3, 3) float64 array
        ``deformed[b, i]`` is the deformed edge ``e'_ib``.
    targets : (nb, 3, 3) float64 array
        ``targets[b, i]`` is the prescribed edge ``S_b e_ib``.
    weights : (nb, 3) float64 array

    Returns
    -------
    (nb, 3, 3) float64 array
        ``M_b`` in SO(3) minimising ``sum_i w_ib ||M_b targets[b, i] - deformed[b, i]||^2``.
    """
    C = np.einsum("bi,bij,bik->bjk", weights, deformed, targets)
    U, _, Vt = np.linalg.svd(C)
    R = U @ Vt
    # A reflection is fixed by flipping the axis of the smallest singular value.
    flip = np.linalg.det(R) < 0
    if flip.any():
        U[flip, :, 2] *= -1.0
        R[flip] = U[flip] @ Vt[flip]
    return R


def _constant_rhs(data, Q):
    K = data.K
    rhs = np.zeros((K, 3))
    rhs[:3, :3] = AFFINE_GAUGE * np.eye(3)
    if data.mode == "soft" and data.B.shape[0]:
        rhs += (data.constraint_weight / data.B.shape[0]) * (data.B.T @ Q)
    return rhs


def _global_step(data, rhs, Q):
    if data.mode == "hard":
        sol = scipy.linalg.lu_solve(data.factor, np.vstack([rhs, Q]), check_finite=False)
        return sol[:data.K]
    return scipy.linalg.cho_solve(data.factor, rhs, check_finite=False)


def energy(data, X, targets, Q, R=None):
    """Value of the energy at ``X`` (with the best rotations unless ``R`` is given).

    Parameters
    ----------
    data : SolverData
    X : (K, 3) float64 array
    targets : (nb, 3, 3) float64 array
        Prescribed edges ``S_b e_ib``.
    Q : (nc, 3) float64 array
        Constraint targets.
    R : (nb, 3, 3) float64 array or None

    Returns
    -------
    float
    """
    nb = data.weights.shape[0]
    deformed = (data.G @ X).reshape(nb, 3, 3)
    if R is None:
        R = fit_rotations(deformed, targets, data.weights)
    residual = np.einsum("bjk,bik->bij", R, targets) - deformed
    e = float(np.sum(data.weights[..., None] * residual ** 2))
    e += data.lam * float(np.sum(X[AFFINE_ROWS:] ** 2))
    if data.mode == "soft" and data.B.shape[0]:
        e += data.constraint_weight / data.B.shape[0] * float(np.sum((data.B @ X - Q) ** 2))
    return e


def solver_solve(data, targets, Q, X0, iterations=10, energies=None):
    """Run local/global iterations from ``X0``.

    Parameters
    ----------
    data : SolverData
    targets : (nb, 3, 3) float64 array
        Prescribed edges ``S_b e_ib`` (``S_b = I`` gives plain ARAP).
    Q : (nc, 3) float64 array
        Target positions of the constrained points, rows matching ``data.B``.
    X0 : (K, 3) float64 array
        Starting coefficients (warm start: the previous frame's solution).
    iterations : int
    energies : list or None
        When a list, the energy after each iteration is appended (costs one extra local step
        per iteration; for tests and diagnostics).

    Returns
    -------
    X : (K, 3) float64 array
    """
    nb = data.weights.shape[0]
    Q = np.asarray(Q, dtype=np.float64).reshape(-1, 3)
    if Q.shape[0] != data.B.shape[0]:
        raise IRBFError(f"{Q.shape[0]} targets for {data.B.shape[0]} constrained points")
    rhs0 = _constant_rhs(data, Q)
    X = np.array(X0, dtype=np.float64, copy=True)
    for _ in range(int(iterations)):
        deformed = (data.G @ X).reshape(nb, 3, 3)
        R = fit_rotations(deformed, targets, data.weights)
        rotated = np.einsum("bjk,bik->bij", R, targets).reshape(-1, 3)
        X = _global_step(data, data.GtW @ rotated + rhs0, Q)
        if energies is not None:
            energies.append(energy(data, X, targets, Q))
    return X
