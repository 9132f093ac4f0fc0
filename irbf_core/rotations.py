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
def _horn_rotations(C, q, R):
    nb = C.shape[0]
    N = np.empty((4, 4))
    N2 = np.empty((4, 4))
    v = np.empty(4)
    x = np.empty(4)
    for b in range(nb):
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
        # Characteristic polynomial of the traceless N: l^4 + a2 l^2 + a1 l + a0.
        tr2 = 0.0
        tr3 = 0.0
        for i in range(4):
            for j in range(4):
                acc = 0.0
                for k in range(4):
                    acc += N[i, k] * N[k, j]
                N2[i, j] = acc
        for i in range(4):
            tr2 += N2[i, i]
            for k in range(4):
                tr3 += N2[i, k] * N[k, i]
        a2 = -0.5 * tr2
        a1 = -tr3 / 3.0
        a0 = _det4(N)
        w = np.sqrt(q[b, 0] ** 2 + q[b, 1] ** 2 + q[b, 2] ** 2 + q[b, 3] ** 2)
        if not w > 0.0:
            q[b, 0], q[b, 1], q[b, 2], q[b, 3], w = 1.0, 0.0, 0.0, 0.0, 1.0
        if tr2 > 0.0:
            # Newton from sqrt(tr N^2) >= l_max, where P is convex: monotone convergence.
            lam = np.sqrt(tr2)
            for _ in range(60):
                P = ((lam * lam + a2) * lam + a1) * lam + a0
                dP = (4.0 * lam * lam + 2.0 * a2) * lam + a1
                if not dP > 0.0:
                    break
                step = P / dP
                lam -= step
                if abs(step) <= 1e-15 * np.sqrt(tr2):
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
def _local_step(deformed, targets, weights, q, rest, out):
    nb = deformed.shape[0]
    C = np.zeros((nb, 3, 3))
    for b in range(nb):
        for i in range(3):
            w = weights[b, i]
            for j in range(3):
                dj = w * deformed[b, i, j]
                for k in range(3):
                    C[b, j, k] += dj * targets[b, i, k]
    R = np.empty((nb, 3, 3))
    _horn_rotations(C, q, R)
    for b in range(nb):
        for i in range(3):
            for j in range(3):
                acc = 0.0
                for k in range(3):
                    acc += R[b, j, k] * targets[b, i, k]
                out[b, i, j] = acc - rest[b, i, j]
    return R


def local_step(deformed, targets, weights, quaternions, rest):
    """One local step, fused: best rotations and the rotated target edges.

    Parameters
    ----------
    deformed : (nb, 3, 3) float64 array
        Deformed edges ``e'_ib``.
    targets : (nb, 3, 3) float64 array
        Prescribed edges ``S_b e_ib``.
    weights : (nb, 3) float64 array
    quaternions : (nb, 4) float64 array
        Warm start, updated in place.
    rest : (nb, 3, 3) float64 array
        Subtracted from the result (the displacement form of the solver).

    Returns
    -------
    rotated : (nb, 3, 3) float64 array
        ``M_b targets[b, i] - rest[b, i]``.
    R : (nb, 3, 3) float64 array
    """
    out = np.empty_like(targets)
    R = _local_step(np.ascontiguousarray(deformed, dtype=np.float64),
                    np.ascontiguousarray(targets, dtype=np.float64),
                    np.ascontiguousarray(weights, dtype=np.float64), quaternions,
                    np.ascontiguousarray(rest, dtype=np.float64), out)
    return out, R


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


def identity_quaternions(nb):
    """(nb, 4) unit quaternions of the identity."""
    q = np.zeros((nb, 4))
    q[:, 0] = 1.0
    return q
