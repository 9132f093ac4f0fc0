"""The local step: the best rotation of every sphere, fast enough for every frame.

Maximising ``tr(M^T C)`` over rotations M is Horn's problem: with the 4x4 symmetric matrix N(C),
the best rotation is the quaternion of N's largest eigenvalue (Horn 1987; the characteristic
polynomial route of Theobald's QCP, 2005). Per sphere: Newton's method on the quartic from an
upper bound gives the eigenvalue, one inverse-iteration step from the previous quaternion gives
the eigenvector. Compiled with numba because a batched LAPACK SVD costs about 1 us per 3x3
matrix here, which alone would exceed the frame budget.
``fit_rotations_svd`` is the exact reference (batched SVD), used by tests.
"""
from __future__ import annotations

import numba
import numpy as np


def fit_rotations_svd(C):
    """Exact rotations (nb, 3, 3) maximising ``tr(M_b^T C_b)`` for C (nb, 3, 3), by SVD."""
    U, _, Vt = np.linalg.svd(C)
    R = U @ Vt
    flip = np.linalg.det(R) < 0
    if flip.any():
        U[flip, :, 2] *= -1.0
        R[flip] = U[flip] @ Vt[flip]
    return R


@numba.njit(cache=True)
def _solve4(M, x):
    """Solve the 4x4 system M y = x in place (x becomes y, M is destroyed); partial pivoting."""
    for k in range(4):
        p = k
        for i in range(k + 1, 4):
            if abs(M[i, k]) > abs(M[p, k]):
                p = i
        if p != k:
            for j in range(4):
                M[k, j], M[p, j] = M[p, j], M[k, j]
            x[k], x[p] = x[p], x[k]
        if M[k, k] == 0.0:
            M[k, k] = 1e-300
        for i in range(k + 1, 4):
            f = M[i, k] / M[k, k]
            for j in range(k, 4):
                M[i, j] -= f * M[k, j]
            x[i] -= f * x[k]
    for k in range(3, -1, -1):
        acc = x[k]
        for j in range(k + 1, 4):
            acc -= M[k, j] * x[j]
        x[k] = acc / M[k, k]


@numba.njit(cache=True)
def _det4(N):
    s0 = N[0, 0] * N[1, 1] - N[1, 0] * N[0, 1]
    s1 = N[0, 0] * N[1, 2] - N[1, 0] * N[0, 2]
    s2 = N[0, 0] * N[1, 3] - N[1, 0] * N[0, 3]
    s3 = N[0, 1] * N[1, 2] - N[1, 1] * N[0, 2]
    s4 = N[0, 1] * N[1, 3] - N[1, 1] * N[0, 3]
    s5 = N[0, 2] * N[1, 3] - N[1, 2] * N[0, 3]
    c5 = N[2, 2] * N[3, 3] - N[3, 2] * N[2, 3]
    c4 = N[2, 1] * N[3, 3] - N[3, 1] * N[2, 3]
    c3 = N[2, 1] * N[3, 2] - N[3, 1] * N[2, 2]
    c2 = N[2, 0] * N[3, 3] - N[3, 0] * N[2, 3]
    c1 = N[2, 0] * N[3, 2] - N[3, 0] * N[2, 2]
    c0 = N[2, 0] * N[3, 1] - N[3, 0] * N[2, 1]
    return s0 * c5 - s1 * c4 + s2 * c3 + s3 * c2 - s4 * c1 + s5 * c0


@numba.njit(cache=True)
def _horn_one(C, q, R, b, N, v, x):
    # Horn's notation: S_xy = sum_i a_x b_y = C[y, x].
    Sxx, Sxy, Sxz = C[b, 0, 0], C[b, 1, 0], C[b, 2, 0]
    Syx, Syy, Syz = C[b, 0, 1], C[b, 1, 1], C[b, 2, 1]
    Szx, Szy, Szz = C[b, 0, 2], C[b, 1, 2], C[b, 2, 2]
    N[0, 0] = Sxx + Syy + Szz
    N[0, 1] = Syz - Szy
    N[0, 2] = Szx - Sxz
    N[0, 3] = Sxy - Syx
    N[1, 1] = Sxx - Syy - Szz
    N[1, 2] = Sxy + Syx
    N[1, 3] = Szx + Sxz
    N[2, 2] = -Sxx + Syy - Szz
    N[2, 3] = Syz + Szy
    N[3, 3] = -Sxx - Syy + Szz
    for i in range(4):
        for j in range(i):
            N[i, j] = N[j, i]
    # Characteristic polynomial of Horn's traceless N: l^4 + a2 l^2 + a1 l + a0 with
    # a2 = -2 |C|_F^2 and a1 = -8 det(C) (Theobald 2005).
    tr2 = 0.0
    for j in range(3):
        for k in range(3):
            tr2 += C[b, j, k] * C[b, j, k]
    a2 = -2.0 * tr2
    tr2 *= 4.0  # tr(N^2)
    a1 = -8.0 * (C[b, 0, 0] * (C[b, 1, 1] * C[b, 2, 2] - C[b, 1, 2] * C[b, 2, 1])
                 - C[b, 0, 1] * (C[b, 1, 0] * C[b, 2, 2] - C[b, 1, 2] * C[b, 2, 0])
                 + C[b, 0, 2] * (C[b, 1, 0] * C[b, 2, 1] - C[b, 1, 1] * C[b, 2, 0]))
    a0 = _det4(N)
    w = np.sqrt(q[b, 0] ** 2 + q[b, 1] ** 2 + q[b, 2] ** 2 + q[b, 3] ** 2)
    if not w > 0.0:
        q[b, 0], q[b, 1], q[b, 2], q[b, 3], w = 1.0, 0.0, 0.0, 0.0, 1.0
    if tr2 > 0.0:
        # Newton from sqrt(tr N^2) >= l_max, where P is convex: monotone convergence.
        # Converges quadratically; stop at 1e-11 relative, where rounding takes over (the
        # inverse iteration below tolerates an inexact shift).
        lam = np.sqrt(tr2)
        for _ in range(50):
            P = ((lam * lam + a2) * lam + a1) * lam + a0
            dP = (4.0 * lam * lam + 2.0 * a2) * lam + a1
            if not dP > 0.0:
                break
            step = P / dP
            lam -= step
            if abs(step) <= 1e-11 * lam:
                break
        # One inverse-iteration step from the warm quaternion: the shift is (nearly) exact,
        # so it lands in the top eigenspace, at the point nearest the previous rotation.
        scale = np.sqrt(tr2)
        for i in range(4):
            N[i, i] -= lam + 1e-10 * scale
            v[i] = q[b, i] / w
            x[i] = v[i]
        _solve4(N, x)
        nx = np.sqrt(x[0] ** 2 + x[1] ** 2 + x[2] ** 2 + x[3] ** 2)
        if nx > 0.0 and np.isfinite(nx):
            sgn = 1.0 if (x[0] * v[0] + x[1] * v[1] + x[2] * v[2] + x[3] * v[3]) >= 0.0 else -1.0
            for i in range(4):
                q[b, i] = sgn * x[i] / nx
    w = np.sqrt(q[b, 0] ** 2 + q[b, 1] ** 2 + q[b, 2] ** 2 + q[b, 3] ** 2)
    w0, w1, w2, w3 = q[b, 0] / w, q[b, 1] / w, q[b, 2] / w, q[b, 3] / w
    q[b, 0], q[b, 1], q[b, 2], q[b, 3] = w0, w1, w2, w3
    R[b, 0, 0] = w0 * w0 + w1 * w1 - w2 * w2 - w3 * w3
    R[b, 0, 1] = 2.0 * (w1 * w2 - w0 * w3)
    R[b, 0, 2] = 2.0 * (w1 * w3 + w0 * w2)
    R[b, 1, 0] = 2.0 * (w1 * w2 + w0 * w3)
    R[b, 1, 1] = w0 * w0 - w1 * w1 + w2 * w2 - w3 * w3
    R[b, 1, 2] = 2.0 * (w2 * w3 - w0 * w1)
    R[b, 2, 0] = 2.0 * (w1 * w3 - w0 * w2)
    R[b, 2, 1] = 2.0 * (w2 * w3 + w0 * w1)
    R[b, 2, 2] = w0 * w0 - w1 * w1 - w2 * w2 + w3 * w3


@numba.njit(cache=True)
def _local_step(GY, rest, targets, weights, q, out):
    nb = GY.shape[0]
    C = np.zeros((nb, 3, 3))
    R = np.empty((nb, 3, 3))
    N = np.empty((4, 4))
    v = np.empty(4)
    x = np.empty(4)
    energy = 0.0
    n_edges = GY.shape[1]
    for b in range(nb):
        for i in range(n_edges):
            w = weights[b, i]
            for j in range(3):
                dj = w * (rest[b, i, j] + GY[b, i, j])
                for k in range(3):
                    C[b, j, k] += dj * targets[b, i, k]
        _horn_one(C, q, R, b, N, v, x)
        for i in range(n_edges):
            w = weights[b, i]
            for j in range(3):
                acc = 0.0
                for k in range(3):
                    acc += R[b, j, k] * targets[b, i, k]
                # out = M t - rest, so out - GY is the residual M t - (rest + GY).
                out[b, i, j] = acc - rest[b, i, j]
                r = out[b, i, j] - GY[b, i, j]
                energy += w * r * r
    return energy


def local_step(GY, rest, targets, weights, quaternions):
    """One local step, fused: best rotations, rotated target edges and the ARAP energy.

    Parameters
    ----------
    GY : (nb, E, 3) float array
        Edge displacements (E edges per sphere); the deformed edges are ``rest + GY``.
    rest : (nb, E, 3) float64 array
        Rest edges.
    targets : (nb, E, 3) float64 array
        Prescribed edges ``S_b e_ib``.
    weights : (nb, E) float64 array
    quaternions : (nb, 4) float64 array
        Warm start, updated in place to the new rotations.

    Returns
    -------
    rotated : (nb, E, 3) float64 array
        ``M_b targets[b, i] - rest[b, i]`` (right-hand side of the displacement form).
    energy : float
        ``sum w_ib ||M_b targets[b, i] - (rest + GY)[b, i]||^2``.
    """
    out = np.empty(np.shape(targets))
    e = _local_step(np.ascontiguousarray(GY, dtype=np.float64),
                    np.ascontiguousarray(rest, dtype=np.float64),
                    np.ascontiguousarray(targets, dtype=np.float64),
                    np.ascontiguousarray(weights, dtype=np.float64), quaternions, out)
    return out, e


@numba.njit(cache=True)
def _horn_rotations(C, q, R):
    N = np.empty((4, 4))
    v = np.empty(4)
    x = np.empty(4)
    for b in range(C.shape[0]):
        _horn_one(C, q, R, b, N, v, x)


def fit_rotations_warm(C, quaternions):
    """Rotations (nb, 3, 3) maximising ``tr(M_b^T C_b)``, continuing from the previous ones.

    Parameters
    ----------
    C : (nb, 3, 3) float64 array
    quaternions : (nb, 4) float64 array
        Previous rotations as unit quaternions (w, x, y, z); updated in place. Where the
        optimum is not unique (C of low rank) the answer nearest the previous rotation is taken.

    Returns
    -------
    (nb, 3, 3) float64 array
    """
    C = np.ascontiguousarray(C, dtype=np.float64)
    R = np.empty_like(C)
    _horn_rotations(C, quaternions, R)
    return R


def quaternions_to_matrices(q):
    """Rotation matrices (n, 3, 3) of unit quaternions q (n, 4) in (w, x, y, z) order."""
    q = np.asarray(q, dtype=np.float64)
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([
        np.stack([w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z], -1),
    ], 1)


def matrices_to_quaternions(R):
    """Unit quaternions (n, 4) of rotation matrices R (n, 3, 3) (any 3x3 is first projected to
    its nearest rotation)."""
    R = fit_rotations_svd(np.asarray(R, dtype=np.float64).reshape(-1, 3, 3))
    q = identity_quaternions(R.shape[0])
    fit_rotations_warm(R, q)  # the rotation nearest to R is R itself
    return q


def blend_quaternions(q, weights):
    """Weighted average rotations: q (k, 4) handle quaternions, weights (n, k) -> (n, 4).

    Signs are aligned with the first quaternion before averaging (q and -q are one rotation).
    """
    q = np.asarray(q, dtype=np.float64)
    q = q * np.where(q @ q[0] < 0, -1.0, 1.0)[:, None]
    out = np.asarray(weights, dtype=np.float64) @ q
    norm = np.linalg.norm(out, axis=1, keepdims=True)
    out = np.where(norm > 0, out / np.where(norm > 0, norm, 1.0), [1.0, 0.0, 0.0, 0.0])
    return out


def identity_quaternions(nb):
    """(nb, 4) unit quaternions of the identity."""
    q = np.zeros((nb, 4))
    q[:, 0] = 1.0
    return q
