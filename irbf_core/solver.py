"""Local/global solver of the sphere ARAP energy in the IRBF coefficients (precompute/solve).

Energy in the unknowns X (K x 3) and rotations M_b::

    E = sum_b sum_i w_ib || M_b S_b e_ib - (G X)_ib ||^2  +  lambda sum_j ||a_j||^2
        (+ sum_l v_l || (D X)_l ||^2  for a rotation-free term, e.g. bending)
        (+ c / n_c * sum_k || B_k X - q_k ||^2  for soft constraints)

subject, for hard constraints, to ``B X = Q``. The local step fits every M_b at once (batched
3x3 SVD); the global step is one linear solve whose matrix depends only on the spheres, the
constrained points and the weights, so it is factored once in :func:`solver_precompute` and
every iteration is a back-substitution with a new right-hand side.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numba
import numpy as np
import scipy.linalg

from .basis import AFFINE_ROWS
from .errors import IRBFError
from .rotations import _local_step, fit_rotations_svd, identity_quaternions, local_step, quaternions_to_matrices

CONSTRAINT_MODES = ("auto", "soft", "hard")

#: Tikhonov weight pulling the affine part towards the identity. Translation is otherwise free
#: when nothing is constrained; 1e-9 is far below any term that matters (energies are O(1e-3)).
AFFINE_GAUGE = 1e-9


@dataclass
class SolverData:
    """What :func:`solver_precompute` factors; pass it to :func:`solver_solve`.

    Attributes
    ----------
    G : (E nb, K) float64 array
        Deformed edge ``(b, i)`` is row ``E b + i`` of ``G @ X`` (E edges per sphere).
    weights : (nb, E) float64 array
    GtW : (K, E nb) float64 array
        ``G^T diag(w)``, the right-hand side operator.
    G32, GtW32 : float32 arrays
        ``G`` and ``GtW`` for the steps of the iterations' products (:class:`_RunningProduct`).
    B : (nc, K) float64 array
        Basis rows of the constrained points.
    mode : {"soft", "hard"}
    lam : float
    constraint_weight : float
    factor : tuple
        Cholesky factor (soft) or LU factor of the KKT matrix (hard).
    rest_edges : (nb, E, 3) float64 array
        ``G @ X_id``, the undeformed edges.
    rest_points : (nc, 3) float64 array
        ``B @ X_id``, the constrained points at rest.
    Q_free : (K, K) float64 array or None
        ``D^T diag(v) D`` of the rotation-free term (its rows vanish at the identity).
    BtB : (K, K) float64 array
        ``B^T B``, for the soft constraint energy.
    H_inv : (K, K) float64 array or None
        Inverse of the soft system matrix from its Cholesky factor: for K of a few hundred one
        small matrix product per iteration is several times cheaper than a LAPACK call.
    Q_energy : (K, K) float64 array
        Every quadratic term of the energy in the displacement Y but the spheres' (lambda,
        the rotation-free term, soft constraints): one product evaluates them all.
    """

    G: np.ndarray
    weights: np.ndarray
    GtW: np.ndarray
    G32: np.ndarray
    GtW32: np.ndarray
    B: np.ndarray
    mode: str
    lam: float
    constraint_weight: float
    factor: tuple
    rest_edges: np.ndarray
    rest_points: np.ndarray
    BtB: np.ndarray
    H_inv: np.ndarray = None
    Q_free: np.ndarray = None
    Q_energy: np.ndarray = None

    @property
    def K(self):
        return self.G.shape[1]


@dataclass
class RigiditySystem:
    """The part of the global matrix that does not depend on the handles (:func:`rigidity_system`):
    built once per basis and weights, shared by every handle set.

    Attributes
    ----------
    G : (E nb, K) float64 array
    weights : (nb, E) float64 array
    GtW : (K, E nb) float64 array
    G32, GtW32 : float32 arrays
    H : (K, K) float64 array
        ``G^T diag(w) G + Q_free + lambda (on the RBF rows) + a tiny affine gauge``.
    Q_free : (K, K) float64 array or None
    lam : float
    Q_energy : (K, K) float64 array
        The quadratic energy terms that do not depend on the handles (lambda, ``Q_free``).
    rest_edges : (nb, E, 3) float64 array
        ``G @ X_id``, the undeformed edges.
    """

    G: np.ndarray
    weights: np.ndarray
    GtW: np.ndarray
    G32: np.ndarray
    GtW32: np.ndarray
    H: np.ndarray
    Q_free: np.ndarray
    lam: float
    Q_energy: np.ndarray
    rest_edges: np.ndarray


def rigidity_system(G, weights, lam, free_rows=None, free_weights=None):
    """The handle-independent part of the global step (see :func:`solver_precompute` for the
    arguments). Its products over every sphere (``G^T W G`` is K x 3 nb times 3 nb x K) are the
    bulk of a factorisation's cost, so a new handle set reuses it."""
    if not lam > 0:
        raise IRBFError("lambda must be positive: without it translation is represented twice "
                        "(t and equal a_j) and the system is singular")
    G = np.ascontiguousarray(G, dtype=np.float64)
    K = G.shape[1]
    weights = np.asarray(weights, dtype=np.float64)
    nb, n_edges = weights.shape
    if G.shape[0] != nb * n_edges:
        raise IRBFError(f"{G.shape[0]} edge rows for {nb} spheres of {n_edges} edges")
    w = np.ascontiguousarray(weights).reshape(-1)
    GtW = (G * w[:, None]).T.copy()
    affine = np.zeros(K)
    affine[:AFFINE_ROWS] = 1.0
    H = GtW @ G
    Q_free = None
    if free_rows is not None and len(free_rows):
        D = np.asarray(free_rows, dtype=np.float64).reshape(-1, K)
        Q_free = (D * np.asarray(free_weights, dtype=np.float64).reshape(-1)[:, None]).T @ D
        H += Q_free
    H[np.diag_indices(K)] += lam * (1.0 - affine) + AFFINE_GAUGE * affine
    Q_energy = np.diag(lam * (1.0 - affine))
    if Q_free is not None:
        Q_energy += Q_free
    return RigiditySystem(G=G, weights=w.reshape(nb, n_edges), GtW=GtW, G32=G.astype(np.float32),
                          GtW32=GtW.astype(np.float32), H=H, Q_free=Q_free, lam=float(lam),
                          Q_energy=Q_energy, rest_edges=G[:, :3].reshape(nb, n_edges, 3).copy())


def solver_precompute(G, weights, B, lam, constraint_weight=1e4, mode="auto", max_hard=None,
                      free_rows=None, free_weights=None, system=None, BtB=None):
    """Build and factor the global step.

    Parameters
    ----------
    G : (E nb, K) float64 array
        Edge rows of the rigidity structures, E per sphere.
    weights : (nb, E) float64 array
        Edge weights ``w_ib``.
    B : (nc, K) float64 array
        Basis rows of the constrained points (may be empty).
    lam : float
        Weight of ``sum_j ||a_j||^2``.
    constraint_weight : float
        Soft constraint weight ``c`` (the term is ``c / n_c * sum ||B X - q||^2``).
    mode : {"auto", "soft", "hard"}
        ``hard`` meets the constraints exactly through a KKT system (needs fewer constrained
        points than unknowns per coordinate); ``auto`` uses hard when ``nc <= max_hard`` and the
        points are independent for the basis, soft otherwise.
    max_hard : int or None
        Largest constraint count for which ``auto`` picks hard; default ``(K - 4) // 4``.
    free_rows : (nl, K) float64 array or None
        Rows D of a term ``sum_l v_l ||(D X)_l||^2`` with no rotation in it, zero at the
        identity map (the spheres' bending term, :func:`irbf_core.rigidity.bending_rows`). It
        only adds to the constant matrix: nothing per iteration.
    free_weights : (nl,) float64 array or None
        Its weights v.
    system : RigiditySystem or None
        :func:`rigidity_system` of the same G, weights, lam and free term, when the caller keeps
        one (then those arguments are not read again).
    BtB : (K, K) float64 array or None
        ``B^T B`` when the caller has it (updated from the last handle set's): for thousands of
        constrained points it is the bulk of a new handle set's cost.

    Returns
    -------
    SolverData
    """
    if mode not in CONSTRAINT_MODES:
        raise IRBFError(f"unknown constraint mode '{mode}' (use one of: {', '.join(CONSTRAINT_MODES)})")
    if system is None:
        system = rigidity_system(G, weights, lam, free_rows, free_weights)
    G, GtW, Q_free, w = system.G, system.GtW, system.Q_free, system.weights
    nb, n_edges = w.shape
    K = G.shape[1]
    B = np.ascontiguousarray(B, dtype=np.float64).reshape(-1, K)
    nc = B.shape[0]
    H = system.H.copy()
    if max_hard is None:
        max_hard = max((K - AFFINE_ROWS) // 4, 1)
    auto = mode == "auto"
    if auto:
        mode = "hard" if 0 < nc <= max_hard else "soft"
    factor = None
    BtB = B.T @ B if BtB is None else np.asarray(BtB, dtype=np.float64)
    if mode == "hard":
        if nc > K - AFFINE_ROWS:
            raise IRBFError(f"{nc} constrained points are too many for hard constraints with "
                            f"{K - AFFINE_ROWS} centres; use soft constraints")
        factor = _hard_factor(H, B)
        if factor is None:
            if not auto:
                raise IRBFError("hard constraints are dependent (coinciding points?); use soft "
                                "constraints")
            mode = "soft"  # points too close for the basis to tell apart: meet them softly
    if mode == "soft":
        if nc:
            H += (constraint_weight / nc) * BtB
        try:
            factor = scipy.linalg.cho_factor(H, lower=False, check_finite=False)
        except np.linalg.LinAlgError:
            raise IRBFError("the global system is not positive definite; increase lambda") from None
    H_inv = None
    Q_energy = system.Q_energy.copy()
    if mode == "soft":
        H_inv = _inverse_from_cholesky(factor[0])
        if nc:
            Q_energy += (constraint_weight / nc) * BtB
    return SolverData(G=G, weights=w, GtW=GtW, G32=system.G32,
                      GtW32=system.GtW32, B=B, mode=mode, lam=system.lam,
                      constraint_weight=float(constraint_weight), factor=factor,
                      rest_edges=system.rest_edges,
                      rest_points=B[:, :3].copy(),
                      BtB=BtB, H_inv=H_inv, Q_free=Q_free, Q_energy=Q_energy)


def _inverse_from_cholesky(U):
    """``H^-1`` (K, K) from the upper Cholesky factor U of H (``H = U^T U``), by LAPACK's potri:
    a third of the work of solving for the K columns of the identity."""
    inverse, info = scipy.linalg.lapack.dpotri(U, lower=0)
    if info != 0:
        raise IRBFError("the global system is not positive definite; increase lambda")
    inverse = np.ascontiguousarray(inverse)
    _mirror_upper(inverse)
    return inverse


@numba.njit(cache=True)
def _mirror_upper(A):
    """Copy the upper triangle of square ``A`` onto its lower one, in place (potri fills only
    the upper one; np.triu's masks took 0.3 ms of a new handle set for K = 139)."""
    n = A.shape[0]
    for i in range(n):
        for j in range(i + 1, n):
            A[j, i] = A[i, j]


def _hard_factor(H, B):
    """LU factors of the KKT matrix [[H, B^T], [B, 0]], or None when B's rows are dependent."""
    K, nc = H.shape[0], B.shape[0]
    KKT = np.zeros((K + nc, K + nc))
    KKT[:K, :K] = H
    KKT[:K, K:] = B.T
    KKT[K:, :K] = B
    with warnings.catch_warnings():  # a singular KKT matrix is the answer sought, not news
        warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
        factor = scipy.linalg.lu_factor(KKT, check_finite=False)
    pivots = np.abs(np.diag(factor[0]))
    if not np.all(np.isfinite(factor[0])) or pivots.min() < 1e-14 * np.abs(factor[0]).max():
        return None
    return factor


def fit_rotations(deformed, targets, weights):
    """Batched weighted Procrustes (exact, by SVD): the rotation of each sphere that best maps
    its target edges onto its deformed edges.

    Parameters
    ----------
    deformed : (nb, E, 3) float64 array
        ``deformed[b, i]`` is the deformed edge ``e'_ib``.
    targets : (nb, E, 3) float64 array
        ``targets[b, i]`` is the prescribed edge ``S_b e_ib``.
    weights : (nb, E) float64 array

    Returns
    -------
    (nb, 3, 3) float64 array
        ``M_b`` in SO(3) minimising ``sum_i w_ib ||M_b targets[b, i] - deformed[b, i]||^2``.
    """
    return fit_rotations_svd(np.einsum("bi,bij,bik->bjk", weights, deformed, targets))


@dataclass
class GroupMoments:
    """Per group of constrained points moved by one affine map (a handle): the moments that
    give the soft constraint terms without touching the points again.

    Attributes
    ----------
    rows : list of (k_g,) int arrays
        Rows of ``B`` in each group.
    M : (ng, K, 4) float64 array
        ``B_g^T [P_g, 1]``.
    S : (ng, 4, 4) float64 array
        ``[P_g, 1]^T [P_g, 1]``.
    """

    rows: list
    M: np.ndarray
    S: np.ndarray


@dataclass
class ConstraintTerms:
    """Soft constraint data of one frame: ``B^T D`` (K, 3) and ``|D|^2`` with D = Q - rest."""

    BtD: np.ndarray
    DtD: float


def group_moments(data, rows):
    """Moments (:class:`GroupMoments`) of the groups ``rows`` (list of row-index arrays; each
    constrained point in one group at most)."""
    K, nc = data.K, data.B.shape[0]
    rows = [np.asarray(r, dtype=np.int64) for r in rows]
    group_of_row = np.full(nc, -1, dtype=np.int64)
    for g, r in enumerate(rows):
        group_of_row[r] = g
    M_T = np.zeros((len(rows), 4, K))
    S = np.zeros((len(rows), 4, 4))
    _accumulate_moments(data.B, data.rest_points, group_of_row, M_T, S)
    return GroupMoments(rows=rows, M=M_T.transpose(0, 2, 1).copy(), S=S)


@numba.njit(cache=True, fastmath={"contract"})
def _accumulate_moments(B, P, group_of_row, M_T, S):
    """``M_T[g] += ([p_i, 1] B_i)`` (4, K) and ``S[g] += [p_i, 1]^T [p_i, 1]`` for every row i
    of group ``g = group_of_row[i]`` (rows of no group, -1, skipped): one pass over B, where
    gathering each group's rows first copied thousands of rows per new handle set. Four
    contiguous K-vectors per group let the updates run in vector lanes."""
    K = B.shape[1]
    for i in range(B.shape[0]):
        g = group_of_row[i]
        if g < 0:
            continue
        x, y, z = P[i, 0], P[i, 1], P[i, 2]
        m0, m1, m2, m3 = M_T[g, 0], M_T[g, 1], M_T[g, 2], M_T[g, 3]
        for k in range(K):
            b = B[i, k]
            m0[k] += b * x
            m1[k] += b * y
            m2[k] += b * z
            m3[k] += b
        p = (x, y, z, 1.0)
        for a in range(4):
            for c in range(4):
                S[g, a, c] += p[a] * p[c]


def group_constraint_terms(moments, transforms):
    """Soft constraint terms when group g's points go to ``transforms[g] @ [p, 1]``.

    Parameters
    ----------
    moments : GroupMoments
    transforms : (ng, 4, 4) float64 array
        Affine maps in the frame of the solver (the unit frame).

    Returns
    -------
    ConstraintTerms
    """
    E = np.asarray(transforms, dtype=np.float64)[:, :3, :].transpose(0, 2, 1).copy()  # (ng, 4, 3)
    E[:, :3, :] -= np.eye(3)  # displacement map: D_g = [P_g, 1] (E_g - [I; 0])
    BtD = np.einsum("gkl,glj->kj", moments.M, E)
    DtD = float(np.einsum("glj,glm,gmj->", E, moments.S, E))
    return ConstraintTerms(BtD=BtD, DtD=DtD)


def group_targets(data, moments, transforms):
    """Explicit targets Q (nc, 3) of the groups (hard constraints need them)."""
    Q = np.zeros((data.B.shape[0], 3))
    for r, T in zip(moments.rows, np.asarray(transforms, dtype=np.float64)):
        Q[r] = data.rest_points[r] @ T[:3, :3].T + T[:3, 3]
    return Q


class _SoftTerm:
    """The soft constraint energy ``c/nc ||B Y - D||^2`` (D = Q - rest points) as a quadratic
    in Y through the K x K matrix B^T B: evaluating it costs nothing next to the (nc, K) B."""

    def __init__(self, data, Q):
        self.active = data.mode == "soft" and data.B.shape[0] > 0
        self.scale = data.constraint_weight / max(data.B.shape[0], 1)
        if self.active:
            if isinstance(Q, ConstraintTerms):
                self.BtD, self.DtD = Q.BtD, Q.DtD
            else:
                D = Q - data.rest_points
                self.BtD = data.B.T @ D
                self.DtD = float(np.sum(D * D))
            self.BtD_T = np.ascontiguousarray(self.BtD.T)

    def rhs(self, K):
        return self.scale * self.BtD if self.active else np.zeros((K, 3))


def _global_step(data, rhs, Q):
    if data.mode == "hard":
        sol = scipy.linalg.lu_solve(data.factor, np.vstack([rhs, Q - data.rest_points]),
                                    check_finite=False)
        return sol[:data.K]
    out = np.empty_like(rhs)
    _times_three_columns(data.H_inv, np.ascontiguousarray(rhs.T), out)
    return out


@numba.njit(cache=True, fastmath=True)
def _times_three_columns(M, x_T, out):
    """``out = M @ x_T.T`` for float64 ``M`` (n, k) and ``x_T`` (3, k): the global step's
    ``H^-1 rhs`` (139 x 139 by 139 x 3 on the armadillo) in 4.6-5.4 us against OpenBLAS's
    13.5-15.5, ten times a frame."""
    for i in range(M.shape[0]):
        a = 0.0
        b = 0.0
        c = 0.0
        for j in range(M.shape[1]):
            m = M[i, j]
            a += m * x_T[0, j]
            b += m * x_T[1, j]
            c += m * x_T[2, j]
        out[i, 0] = a
        out[i, 1] = b
        out[i, 2] = c


def energy(data, X, targets, Q, R=None):
    """Value of the energy at ``X`` (with the best rotations unless ``R`` is given).

    Parameters
    ----------
    data : SolverData
    X : (K, 3) float64 array
    targets : (nb, E, 3) float64 array
        Prescribed edges ``S_b e_ib``.
    Q : (nc, 3) float64 array
        Constraint targets.
    R : (nb, 3, 3) float64 array or None

    Returns
    -------
    float
    """
    deformed = (data.G @ X).reshape(data.weights.shape + (3,))
    if R is None:
        R = fit_rotations(deformed, targets, data.weights)
    residual = np.einsum("bjk,bik->bij", R, targets) - deformed
    e = float(np.sum(data.weights[..., None] * residual ** 2))
    e += data.lam * float(np.sum(X[AFFINE_ROWS:] ** 2)) + _free_energy(data, X)
    if data.mode == "soft" and data.B.shape[0]:
        e += data.constraint_weight / data.B.shape[0] * float(np.sum((data.B @ X - Q) ** 2))
    return e


def _free_energy(data, Y):
    """The rotation-free term at X or at the displacement Y (equal: its rows vanish at the
    identity, which differs from X by the affine rows only)."""
    if data.Q_free is None:
        return 0.0
    return float(np.sum(Y * (data.Q_free @ Y)))


class _RunningProduct:
    """``M @ x`` for a sequence of x, each from the last by a small step: exact in float64 for
    the first, then the last product plus the float32 product of the step.

    The iterations' two products with a matrix of E nb x K (G and G^T W: 2.6 MB each on the
    armadillo, out of a core's cache in float64) take half the time in float32. Whole
    products rounded to float32 would stall Anderson's extrapolation, which fits residuals
    far below 1e-7 of the displacement (docs/changelog.md, 2026-12-17). Rounding only the
    steps keeps the error near 1e-7 of the path walked in one solve, which shrinks as the
    iterations converge (``tests/test_solver.py``).
    """

    def __init__(self, M, M32):
        self.M, self.M32 = M, M32
        self.x = self.value = None

    def __call__(self, x):
        if self.x is None:
            self.value = self.M @ x
        elif self.M32.dtype == np.float32:
            value = np.empty_like(self.value)
            _add_step_product(self.M32, np.ascontiguousarray((x - self.x).T, dtype=np.float32),
                              self.value, value)
            self.value = value
        else:  # steps in another precision (the tests' float64 reference)
            self.value = self.value + self.M32 @ (x - self.x).astype(self.M32.dtype, copy=False)
        self.x = x
        return self.value


@numba.njit(cache=True, fastmath=True)
def _add_step_product(M, step_T, value, out):
    """``out = value + M @ step_T.T`` for ``M`` (n, k) float32, ``step_T`` (3, k) float32 and
    ``value`` (n, 3) float64: each row of M against the three contiguous columns of the step
    at once, which vectorises along k. OpenBLAS's product with a (k, 3) right side takes 2.9x as
    long (2,319 x 139, one thread: 116 against 41 us; docs/changelog.md, 2026-12-25)."""
    for i in range(M.shape[0]):
        a = numba.float32(0.0)
        b = numba.float32(0.0)
        c = numba.float32(0.0)
        for j in range(M.shape[1]):
            m = M[i, j]
            a += m * step_T[0, j]
            b += m * step_T[1, j]
            c += m * step_T[2, j]
        out[i, 0] = value[i, 0] + a
        out[i, 1] = value[i, 1] + b
        out[i, 2] = value[i, 2] + c


#: Solves in a row that may start from the last one's products (:class:`SolveCarry`) before
#: they are computed exactly in float64 again: each carries the float32 steps' rounding, about
#: 1e-7 of the path walked, into the next. Never refreshed over 120 frames of a drag, the poses
#: stayed within 2e-6 (armadillo) and 6e-6 (elephant) of the diagonal of those with fresh
#: products every frame, without growing; refreshing costs one frame's two products.
CARRY_SOLVES = 20


class SolveCarry:
    """What a solve leaves for the next one that starts from its result, when the caller keeps
    one and passes it to every :func:`solver_solve` (a drag: one solve per frame). None of it
    depends on the handles: the running products with G and G^T W, the rotated targets and
    the spheres' energy at the result. So the next solve from that point, with the same
    rigidity system, targets and rotations, starts from them instead of two float64 products
    and a local step, after a new handle set too. It is used only when ``X0``, G, G^T W, the
    targets and the quaternions are the very objects the last solve used and returned; anything
    else (sphere transforms, new weights or basis, coefficients set from outside, a reset) starts
    afresh, and so does every ``CARRY_SOLVES``-th solve."""

    def __init__(self):
        self.key = None  # (G, G^T W, targets, returned X, quaternions) of the last solve
        self.edges = self.rhs = self.rotated = None
        self.spheres_energy = 0.0
        self.solves = 0

    def matches(self, data, targets, X0, quaternions):
        return (self.key is not None and self.solves < CARRY_SOLVES
                and all(a is b for a, b in zip(self.key, (data.G, data.GtW, targets, X0,
                                                           quaternions))))


def _other_terms(data, soft, Y):
    """The energy at displacement Y but the spheres': lambda, the rotation-free term and the
    soft constraints. One compiled pass instead of four numpy calls: it runs once or twice an
    iteration, and their call overhead is 0.36 ms of a 2.8 ms solve on the armadillo."""
    Y_T = np.ascontiguousarray(Y.T)
    if not soft.active:
        return _quadratic_energy(data.Q_energy, Y_T, np.zeros_like(Y_T), 0.0)
    return _quadratic_energy(data.Q_energy, Y_T, soft.BtD_T, soft.scale) + soft.scale * soft.DtD


def warm_solver_kernels():
    """Compile (or load from numba's cache) the iterations' own kernels on tiny inputs of the
    types a solve passes (:func:`irbf_core.warm_kernels` calls it)."""
    M = np.zeros((6, 5), np.float32)
    _add_step_product(M, np.zeros((3, 5), np.float32), np.zeros((6, 3)), np.empty((6, 3)))
    _quadratic_energy(np.eye(5), np.zeros((3, 5)), np.zeros((3, 5)), 0.0)
    _times_three_columns(np.eye(5), np.zeros((3, 5)), np.empty((5, 3)))
    nb, n_edges = 2, 3
    edges = np.zeros((nb, n_edges, 3))
    _soft_iterations(np.eye(5), np.zeros((6, 5), np.float32), np.zeros((5, 6), np.float32), edges,
                     edges, np.ones((nb, n_edges)), np.eye(5), np.zeros((3, 5)), 0.0, 0.0,
                     np.zeros((5, 3)), np.zeros((5, 3)), edges, 0.0, identity_quaternions(nb),
                     np.zeros((6, 3)), np.zeros((5, 3)), np.zeros((5, 3)), edges, True, 2, 3,
                     np.empty(3))


@numba.njit(cache=True, fastmath=True)
def _quadratic_energy(Q, Y_T, L_T, scale):
    """``sum(Y * (Q @ Y)) - 2 scale sum(Y * L)`` for Y and L given transposed, (3, K)."""
    QY = np.empty((Q.shape[0], 3))
    _times_three_columns(Q, Y_T, QY)
    total = 0.0
    for k in range(Q.shape[0]):
        for c in range(3):
            total += Y_T[c, k] * (QY[k, c] - 2.0 * scale * L_T[c, k])
    return total


def _local(data, targets, soft, Y, GY, quaternions):
    """Local step at displacement Y with edge displacements ``GY = G Y``: rotated targets
    (E nb, 3) for the right-hand side, and the energy of Y with those (optimal) rotations."""
    rotated, e = local_step(GY.reshape(data.weights.shape + (3,)), data.rest_edges, targets,
                            data.weights, quaternions)
    return rotated.reshape(-1, 3), e + _other_terms(data, soft, Y)


class AndersonHistory:
    """Anderson acceleration (type II) of a fixed-point map ``Y -> g(Y)`` (Peng et al. 2018):
    the last ``depth`` differences of the residuals ``f = g(Y) - Y`` and of the images ``g``.

    The accelerated point is a combination of the recorded images, so any linear image of them
    (the edges ``G g``, recorded beside each ``g``) follows by the same combination: the
    accelerated point's edges cost no product with G.

    :meth:`extrapolate` returns the accelerated point and its linear image, or None while there
    is no history (or the least-squares problem is singular); the caller decides whether to take
    it. The differences live in ring buffers: nothing is allocated per step but the result.
    """

    def __init__(self, depth=5):
        self.depth = int(depth)
        self.count = 0  # differences recorded so far
        self.dF = self.dG = self.dL = None
        self.f_prev = self.g_prev = self.l_prev = None

    def extrapolate(self, g, f, image):
        """Record the image ``g`` (k,), residual ``f`` (k,) and linear image ``image`` (m,) of
        ``g`` of this step; returns ``(point (k,), its image (m,))`` or None."""
        if not self.depth:
            return None
        if self.f_prev is not None:
            if self.dF is None:
                self.dF = np.empty((self.depth, f.size))
                self.dG = np.empty((self.depth, g.size))
                self.dL = np.empty((self.depth, image.size))
            row = self.count % self.depth
            np.subtract(f, self.f_prev, out=self.dF[row])
            np.subtract(g, self.g_prev, out=self.dG[row])
            np.subtract(image, self.l_prev, out=self.dL[row])
            self.count += 1
        self.f_prev, self.g_prev, self.l_prev = f, g, image
        n = min(self.count, self.depth)
        if not n:
            return None
        point, point_image = np.empty_like(g), np.empty_like(image)
        if not _anderson_combine(self.dF, self.dG, self.dL, n, f, g, image, point, point_image):
            return None
        return point, point_image


@numba.njit(cache=True, error_model="numpy")
def _anderson_combine(dF, dG, dL, n, f, g, image, point, point_image):
    """Anderson's least squares ``min |f - dF[:n]^T theta|`` (normal equations, Cholesky, a
    1e-12 relative ridge), then ``point = g - dG[:n]^T theta`` and ``point_image = image -
    dL[:n]^T theta``. Returns False where the Gram matrix is singular. Compiled because on
    5 x 5 arrays numpy's call overhead costs about as much as a product with G."""
    k = dF.shape[1]
    gram = np.empty((n, n))
    rhs = np.empty(n)
    trace = 0.0
    for a in range(n):
        s = 0.0
        for i in range(k):
            s += dF[a, i] * f[i]
        rhs[a] = s
        for b in range(a + 1):
            s = 0.0
            for i in range(k):
                s += dF[a, i] * dF[b, i]
            gram[a, b] = s
            gram[b, a] = s
        trace += gram[a, a]
    ridge = 1e-12 * (trace + 1e-300)
    L = np.zeros((n, n))
    for a in range(n):
        for b in range(a + 1):
            s = gram[a, b] + (ridge if a == b else 0.0)
            for c in range(b):
                s -= L[a, c] * L[b, c]
            if a == b:
                if not s > 0.0:
                    return False
                L[a, a] = np.sqrt(s)
            else:
                L[a, b] = s / L[b, b]
    y = np.empty(n)
    for a in range(n):
        s = rhs[a]
        for c in range(a):
            s -= L[a, c] * y[c]
        y[a] = s / L[a, a]
    theta = np.empty(n)
    for a in range(n - 1, -1, -1):
        s = y[a]
        for c in range(a + 1, n):
            s -= L[c, a] * theta[c]
        theta[a] = s / L[a, a]
        if not np.isfinite(theta[a]):
            return False
    for i in range(point.shape[0]):  # element loops: slice assignments compile seconds slower
        point[i] = g[i]
    for i in range(point_image.shape[0]):
        point_image[i] = image[i]
    for a in range(n):
        t = theta[a]
        for i in range(point.shape[0]):
            point[i] -= t * dG[a, i]
        for i in range(point_image.shape[0]):
            point_image[i] -= t * dL[a, i]
    return True


def _iterations(data, targets, soft, rhs0, Q, Y, rotated, e, quaternions, edges, rhs, iterations,
                anderson, energies):
    """The iterations of :func:`solver_solve` from displacement Y, its rotated targets and
    energy e, the running products ``edges`` and ``rhs`` and ``quaternions`` updated in place;
    the reference for :func:`_soft_iterations` and the loop for hard constraints. Returns Y,
    rotated, e."""
    history = AndersonHistory(anderson)
    for _ in range(iterations):
        g = _global_step(data, rhs(rotated) + rhs0, Q)
        Gg = edges(g)
        accelerated = history.extrapolate(g.reshape(-1), (g - Y).reshape(-1), Gg.reshape(-1))
        accepted = False
        if accelerated is not None:
            Y_acc, GY_acc = accelerated[0].reshape(Y.shape), accelerated[1].reshape(Gg.shape)
            q_try = quaternions.copy()
            rotated_acc, e_acc = _local(data, targets, soft, Y_acc, GY_acc, q_try)
            if e_acc < e:  # the safeguard: an accelerated step must lower the energy
                Y, rotated, e = Y_acc, rotated_acc, e_acc
                quaternions[:] = q_try
                accepted = True
        if not accepted:
            Y = g
            rotated, e = _local(data, targets, soft, Y, Gg, quaternions)
        if energies is not None:
            energies.append(e)
    return Y, rotated, e


def _compiled_iterations_apply(data, edges, rhs):
    """Whether :func:`_soft_iterations` runs the iterations: soft constraints (the global step
    is a product with ``H_inv``) and float32 steps (not the tests' float64 reference)."""
    return (data.mode == "soft" and data.H_inv is not None and edges.x is not None
            and data.G32.dtype == np.float32 and data.GtW32.dtype == np.float32)


def _compiled_iterations(data, targets, soft, rhs0, Q, Y, rotated, e, quaternions, edges, rhs,
                         iterations, anderson, energies):
    """:func:`_iterations` through :func:`_soft_iterations` (soft constraints: ``Q`` is not
    needed), the running products ``edges`` and ``rhs`` left as their own calls would leave
    them. Returns Y, rotated, e."""
    if rhs.x is None:
        rhs(rotated)  # its first product is float64, as the loop's first call would make it
    out = np.empty(max(iterations, 1))
    nb, n_edges = data.weights.shape
    L_T = soft.BtD_T if soft.active else np.zeros((3, data.K))
    scale = soft.scale if soft.active else 0.0
    constant = soft.scale * soft.DtD if soft.active else 0.0
    Y, rotated, e, edges.value, edges.x, rhs.value, rhs.x = _soft_iterations(
        data.H_inv, data.G32, data.GtW32, data.rest_edges, np.ascontiguousarray(targets, dtype=np.float64),
        data.weights, data.Q_energy, L_T, scale, constant, rhs0, Y,
        rotated.reshape(nb, n_edges, 3), e, quaternions, edges.value, edges.x, rhs.value,
        rhs.x.reshape(nb, n_edges, 3), rhs.x is rotated, anderson, iterations, out)
    if energies is not None:
        energies.extend(out[:iterations].tolist())
    return Y, rotated.reshape(-1, 3), e


@numba.njit(cache=True)
def _float32_step(x, previous):
    """``float32(x - previous).T`` (3, k) of float64 (k, 3) arrays: a running product's step."""
    step = np.empty((3, x.shape[0]), np.float32)
    for i in range(x.shape[0]):
        for c in range(3):
            step[c, i] = np.float32(x[i, c] - previous[i, c])
    return step


@numba.njit(cache=True, error_model="numpy")
def _soft_iterations(H_inv, G32, GtW32, rest, targets, weights, Q_energy, L_T, scale, constant,
                     rhs0, Y, rotated, e, quaternions, edges_value, edges_x, rhs_value, rhs_x,
                     rhs_current, depth, iterations, energies):
    """The iterations of :func:`solver_solve` with soft constraints, compiled: the same
    operations in the same order as its Python loop (:class:`_RunningProduct`,
    :func:`_global_step`, :class:`AndersonHistory`, :func:`_local`), so the same result to the
    bit (``tests/test_solver.py``), without the loop's few dozen numpy and dispatch calls an
    iteration (0.2-0.3 ms of the armadillo's 1.7-2.0 ms solve of 10 iterations). ``rhs_current``: ``rhs_value``
    already holds the product of ``rotated``. Returns Y, rotated, e and the running products'
    values and points."""
    K = Y.shape[0]
    nb, n_edges = weights.shape[0], weights.shape[1]
    n = nb * n_edges
    dF = np.empty((max(depth, 1), 3 * K))
    dG = np.empty((max(depth, 1), 3 * K))
    dL = np.empty((max(depth, 1), 3 * n))
    count = 0
    f_prev = g_prev = l_prev = np.empty(0)
    have_prev = False
    for it in range(iterations):
        if not (it == 0 and rhs_current):
            value = np.empty((K, 3))
            _add_step_product(GtW32, _float32_step(rotated.reshape(n, 3), rhs_x.reshape(n, 3)),
                              rhs_value, value)
            rhs_value, rhs_x = value, rotated
        b_T = np.empty((3, K))
        for k in range(K):
            for c in range(3):
                b_T[c, k] = rhs_value[k, c] + rhs0[k, c]
        g = np.empty((K, 3))
        _times_three_columns(H_inv, b_T, g)
        Gg = np.empty((n, 3))
        _add_step_product(G32, _float32_step(g, edges_x), edges_value, Gg)
        edges_value, edges_x = Gg, g
        accepted = False
        if depth > 0:
            g_flat, Gg_flat = g.reshape(3 * K), Gg.reshape(3 * n)
            f = (g - Y).reshape(3 * K)
            if have_prev:
                row = count % depth
                for i in range(3 * K):
                    dF[row, i] = f[i] - f_prev[i]
                    dG[row, i] = g_flat[i] - g_prev[i]
                for i in range(3 * n):
                    dL[row, i] = Gg_flat[i] - l_prev[i]
                count += 1
            f_prev, g_prev, l_prev, have_prev = f, g_flat, Gg_flat, True
            m = min(count, depth)
            if m:
                point, point_image = np.empty(3 * K), np.empty(3 * n)
                if _anderson_combine(dF, dG, dL, m, f, g_flat, Gg_flat, point, point_image):
                    Y_acc = point.reshape(K, 3)
                    q_try = quaternions.copy()
                    rotated_acc = np.empty((nb, n_edges, 3))
                    e_acc = _local_step(point_image.reshape(nb, n_edges, 3), rest, targets, weights,
                                        q_try, rotated_acc)
                    e_acc += _quadratic_energy(Q_energy, np.ascontiguousarray(Y_acc.T), L_T, scale) + constant
                    if e_acc < e:  # the safeguard: an accelerated step must lower the energy
                        Y, rotated, e = Y_acc, rotated_acc, e_acc
                        for b in range(nb):
                            for c in range(4):
                                quaternions[b, c] = q_try[b, c]
                        accepted = True
        if not accepted:
            Y = g
            rotated = np.empty((nb, n_edges, 3))
            e = _local_step(Gg.reshape(nb, n_edges, 3), rest, targets, weights, quaternions, rotated)
            e += _quadratic_energy(Q_energy, np.ascontiguousarray(Y.T), L_T, scale) + constant
        energies[it] = e
    return Y, rotated, e, edges_value, edges_x, rhs_value, rhs_x.reshape(n, 3)


def solver_solve(data, targets, Q, X0, iterations=10, quaternions=None, energies=None,
                 anderson=5, seed_rotations=False, carry=None):
    """Run local/global iterations from ``X0``.

    Parameters
    ----------
    data : SolverData
    targets : (nb, E, 3) float64 array
        Prescribed edges ``S_b e_ib`` (``S_b = I`` gives plain ARAP).
    Q : (nc, 3) float64 array or ConstraintTerms
        Target positions of the constrained points, rows matching ``data.B``; or, for soft
        constraints, the terms from :func:`group_constraint_terms` (no per-point work).
    X0 : (K, 3) float64 array
        Starting coefficients (warm start: the previous frame's solution).
    iterations : int
        Global solves.
    quaternions : (nb, 4) float64 array or None
        The spheres' rotations from the last solve (warm start of the local step), updated in
        place; ``None`` starts from the identity.
    energies : list or None
        When a list, the energy after each iteration is appended.
    seed_rotations : bool
        When True, the first global step uses the rotations in ``quaternions`` as given (an
        initial guess, e.g. blended from the handles) instead of the best ones for ``X0``; the
        energy is monotone from the result of that step on.
    anderson : int
        History length of Anderson acceleration of the fixed-point map X -> global(local(X))
        (Peng et al. 2018); 0 gives plain local/global. An accelerated step is kept only when
        it lowers the energy, so the energy still never rises.
    carry : SolveCarry or None
        Kept by the caller across solves: read when this solve starts from the last one's
        result, and updated with this one's.

    Returns
    -------
    X : (K, 3) float64 array
    """
    nb = data.weights.shape[0]
    if isinstance(Q, ConstraintTerms):
        if data.mode == "hard":
            raise IRBFError("hard constraints need explicit target positions")
    else:
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, 3)
        if Q.shape[0] != data.B.shape[0]:
            raise IRBFError(f"{Q.shape[0]} targets for {data.B.shape[0]} constrained points")
    if quaternions is None:
        quaternions = identity_quaternions(nb)
    soft = _SoftTerm(data, Q)
    rhs0 = soft.rhs(data.K)
    # Displacement form X = X_id + Y: the rest edges G X_id are kept exactly, and the
    # iterations only multiply displacements.
    Y = np.array(X0, dtype=np.float64, copy=True)
    Y[:3, :3] -= np.eye(3)
    seeding = seed_rotations and iterations > 0
    if seeding:
        R0 = quaternions_to_matrices(quaternions)
        seeded = np.einsum("bjk,bik->bij", R0, targets) - data.rest_edges
        Y = _global_step(data, data.GtW @ seeded.reshape(-1, 3) + rhs0, Q)
    if carry is not None and not seeding and carry.matches(data, targets, X0, quaternions):
        edges, rhs, rotated = carry.edges, carry.rhs, carry.rotated
        e = carry.spheres_energy + _other_terms(data, soft, Y)
        carry.solves += 1
    else:
        edges = _RunningProduct(data.G, data.G32)     # G Y of the iterates
        rhs = _RunningProduct(data.GtW, data.GtW32)   # G^T W of the rotated targets
        rotated, e = _local(data, targets, soft, Y, edges(Y), quaternions)
        if carry is not None:
            carry.solves = 0
    iterate = _compiled_iterations if _compiled_iterations_apply(data, edges, rhs) else _iterations
    Y, rotated, e = iterate(data, targets, soft, rhs0, Q, Y, rotated, e, quaternions, edges, rhs,
                            int(iterations), int(anderson), energies)
    X = Y.copy()  # Y itself may be the last point of a running product, kept in the carry
    X[:3, :3] += np.eye(3)
    if carry is not None:
        carry.key = (data.G, data.GtW, targets, X, quaternions)
        carry.edges, carry.rhs, carry.rotated = edges, rhs, rotated
        carry.spheres_energy = e - _other_terms(data, soft, Y)
    return X
