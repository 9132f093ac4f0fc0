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
from .rotations import fit_rotations_svd, identity_quaternions, local_step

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
    rest_edges : (nb, 3, 3) float64 array
        ``G @ X_id``, the undeformed edges.
    rest_points : (nc, 3) float64 array
        ``B @ X_id``, the constrained points at rest.
    G32, GtW32 : float32 copies of ``G`` and ``GtW`` for the per-iteration products.
    """

    G: np.ndarray
    weights: np.ndarray
    GtW: np.ndarray
    B: np.ndarray
    mode: str
    lam: float
    constraint_weight: float
    factor: tuple
    rest_edges: np.ndarray
    rest_points: np.ndarray
    G32: np.ndarray
    GtW32: np.ndarray

    @property
    def K(self):
        return self.G.shape[1]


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
    affine = np.zeros(K)
    affine[:AFFINE_ROWS] = 1.0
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
    nb = w.size // 3
    return SolverData(G=G, weights=w.reshape(-1, 3), GtW=GtW, B=B, mode=mode, lam=float(lam),
                      constraint_weight=float(constraint_weight), factor=factor,
                      rest_edges=G[:, :3].reshape(nb, 3, 3).copy(),
                      rest_points=B[:, :3].copy(),
                      G32=G.astype(np.float32), GtW32=GtW.astype(np.float32))


def fit_rotations(deformed, targets, weights):
    """Batched weighted Procrustes (exact, by SVD): the rotation of each sphere that best maps
    its target edges onto its deformed edges.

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
    return fit_rotations_svd(np.einsum("bi,bij,bik->bjk", weights, deformed, targets))


def _constant_rhs(data, Q):
    """Right-hand side terms that do not depend on the rotations, in displacement form."""
    rhs = np.zeros((data.K, 3))
    if data.mode == "soft" and data.B.shape[0]:
        rhs += (data.constraint_weight / data.B.shape[0]) * (data.B.T @ (Q - data.rest_points))
    return rhs


def _global_step(data, rhs, Q):
    if data.mode == "hard":
        sol = scipy.linalg.lu_solve(data.factor, np.vstack([rhs, Q - data.rest_points]),
                                    check_finite=False)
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


def solver_solve(data, targets, Q, X0, iterations=10, quaternions=None, energies=None):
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
    quaternions : (nb, 4) float64 array or None
        The spheres' rotations from the last solve (warm start of the local step), updated in
        place; ``None`` starts from the identity.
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
    # Displacement form X = X_id + Y: the rest edges E0 = G X_id are exact in float64, so the
    # float32 products below cost no accuracy at the rest pose and little anywhere else.
    Y = np.array(X0, dtype=np.float64, copy=True)
    Y[:3, :3] -= np.eye(3)
    E0 = data.rest_edges
    if quaternions is None:
        quaternions = identity_quaternions(nb)
    for _ in range(int(iterations)):
        deformed = E0 + (data.G32 @ Y.astype(np.float32)).reshape(nb, 3, 3)
        rotated, _ = local_step(deformed, targets, data.weights, quaternions, E0)
        Y = _global_step(data, data.GtW32 @ rotated.reshape(-1, 3).astype(np.float32) + rhs0, Q)
        if energies is not None:
            X = Y.copy()
            X[:3, :3] += np.eye(3)
            energies.append(energy(data, X, targets, Q))
    Y[:3, :3] += np.eye(3)
    return Y
