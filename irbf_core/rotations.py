"""The local step: the best rotation of every sphere, fast enough for every frame.

Maximising ``tr(M^T C)`` over rotations M is Horn's problem: with the 4x4 symmetric matrix N(C),
the best rotation is the quaternion of N's largest eigenvalue (Horn 1987; the characteristic
polynomial route of Theobald's QCP, 2005). Per sphere: Newton's method on the quartic from an
upper bound gives the eigenvalue, the adjugate of the shifted matrix applied to the previous
quaternion gives the eigenvector. Compiled with numba because a batched LAPACK SVD costs about
1 us per 3x3 matrix here, which alone would exceed the frame budget; the spheres go through
one branch-free pass in vector lanes (a fixed number of Newton steps), and the few whose
eigenvalue has not settled continue alone.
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


@numba.njit(cache=True, inline="always")
def _minors(d0, d1, d2, d3, a01, a02, a03, a12, a13, a23):
    """The 2x2 minors of the first two rows (s0..s5) and of the last two rows (c0..c5) of the
    symmetric 4x4 matrix with diagonal d and off-diagonal entries a: the determinant is
    ``s0 c5 - s1 c4 + s2 c3 + s3 c2 - s4 c1 + s5 c0``, and the adjugate is built from them."""
    s0 = d0 * d1 - a01 * a01
    s1 = d0 * a12 - a01 * a02
    s2 = d0 * a13 - a01 * a03
    s3 = a01 * a12 - d1 * a02
    s4 = a01 * a13 - d1 * a03
    s5 = a02 * a13 - a12 * a03
    c5 = d2 * d3 - a23 * a23
    c4 = a12 * d3 - a13 * a23
    c3 = a12 * a23 - a13 * d2
    c2 = a02 * d3 - a03 * a23
    c1 = a02 * a23 - a03 * d2
    c0 = a02 * a13 - a03 * a12
    return s0, s1, s2, s3, s4, s5, c0, c1, c2, c3, c4, c5


@numba.njit(cache=True, error_model="numpy", inline="always")
def _horn_matrix(Sxx, Sxy, Sxz, Syx, Syy, Syz, Szx, Szy, Szz):
    """Horn's symmetric 4x4 matrix N of C (its ten entries; Horn's notation S_xy = C[y, x]) at
    unit scale, ``|C|_F^2`` and the coefficients a2, a1, a0 of N's characteristic quartic
    ``l^4 + a2 l^2 + a1 l + a0``."""
    # A positive scale leaves the rotation as it is; at unit scale the adjugate (cubic in C)
    # can neither overflow nor underflow.
    mag = max(abs(Sxx), abs(Sxy), abs(Sxz), abs(Syx), abs(Syy), abs(Syz), abs(Szx), abs(Szy),
              abs(Szz))
    inv = 1.0 / mag if (mag > 0.0) & (mag < np.inf) else 1.0
    Sxx, Sxy, Sxz = Sxx * inv, Sxy * inv, Sxz * inv
    Syx, Syy, Syz = Syx * inv, Syy * inv, Syz * inv
    Szx, Szy, Szz = Szx * inv, Szy * inv, Szz * inv
    n00 = Sxx + Syy + Szz
    n01 = Syz - Szy
    n02 = Szx - Sxz
    n03 = Sxy - Syx
    n11 = Sxx - Syy - Szz
    n12 = Sxy + Syx
    n13 = Szx + Sxz
    n22 = -Sxx + Syy - Szz
    n23 = Syz + Szy
    n33 = -Sxx - Syy + Szz
    fro = (Sxx * Sxx + Sxy * Sxy + Sxz * Sxz + Syx * Syx + Syy * Syy + Syz * Syz
           + Szx * Szx + Szy * Szy + Szz * Szz)
    a2 = -2.0 * fro
    a1 = -8.0 * (Sxx * (Syy * Szz - Szy * Syz) - Syx * (Sxy * Szz - Szy * Sxz)
                 + Szx * (Sxy * Syz - Syy * Sxz))
    s0, s1, s2, s3, s4, s5, c0, c1, c2, c3, c4, c5 = _minors(n00, n11, n22, n33, n01, n02, n03,
                                                             n12, n13, n23)
    a0 = s0 * c5 - s1 * c4 + s2 * c3 + s3 * c2 - s4 * c1 + s5 * c0  # det N
    return n00, n01, n02, n03, n11, n12, n13, n22, n23, n33, fro, a2, a1, a0


@numba.njit(cache=True, error_model="numpy", inline="always")
def _newton_step(lam, a2, a1, a0):
    """One Newton step on the quartic from above (it is convex beyond its largest root, so the
    steps are monotone); no step where the derivative is not positive. Returns the new root
    estimate and the step."""
    P = ((lam * lam + a2) * lam + a1) * lam + a0
    dP = (4.0 * lam * lam + 2.0 * a2) * lam + a1
    step = P / dP if dP > 0.0 else 0.0
    return lam - step, step


@numba.njit(cache=True, error_model="numpy", inline="always")
def _horn_quaternion(n00, n01, n02, n03, n11, n12, n13, n22, n23, n33, fro, lam, v0, v1, v2, v3):
    """The unit quaternion of N's top eigenvalue ``lam`` nearest the previous one v. Branch-free
    (selects only), so that a loop over spheres runs in vector lanes."""
    # At the top eigenvalue the adjugate of A = N - lam is c u u^T: applied to the previous
    # quaternion it gives the eigenvector nearest it (one step of inverse iteration, det A
    # folded out). The shift keeps A off exact singularity.
    lam += 1e-10 * 2.0 * np.sqrt(fro)
    m00, m11, m22, m33 = n00 - lam, n11 - lam, n22 - lam, n33 - lam
    s0, s1, s2, s3, s4, s5, c0, c1, c2, c3, c4, c5 = _minors(m00, m11, m22, m33, n01, n02, n03,
                                                             n12, n13, n23)
    j00 = m11 * c5 - n12 * c4 + n13 * c3
    j01 = -n01 * c5 + n02 * c4 - n03 * c3
    j02 = n13 * s5 - n23 * s4 + m33 * s3
    j03 = -n12 * s5 + m22 * s4 - n23 * s3
    j11 = m00 * c5 - n02 * c2 + n03 * c1
    j12 = -n03 * s5 + n23 * s2 - m33 * s1
    j13 = n02 * s5 - m22 * s2 + n23 * s1
    j22 = n03 * s4 - n13 * s2 + m33 * s0
    j23 = -n02 * s4 + n12 * s2 - n23 * s0
    j33 = n02 * s3 - n12 * s1 + m22 * s0
    nv = v0 * v0 + v1 * v1 + v2 * v2 + v3 * v3
    usable = (nv > 0.0) & (nv < np.inf)  # else no usable previous rotation: the identity
    v0 = v0 if usable else 1.0
    v1 = v1 if usable else 0.0
    v2 = v2 if usable else 0.0
    v3 = v3 if usable else 0.0
    nv = nv if usable else 1.0
    x0 = j00 * v0 + j01 * v1 + j02 * v2 + j03 * v3
    x1 = j01 * v0 + j11 * v1 + j12 * v2 + j13 * v3
    x2 = j02 * v0 + j12 * v1 + j22 * v2 + j23 * v3
    x3 = j03 * v0 + j13 * v1 + j23 * v2 + j33 * v3
    # warm start nearly orthogonal to the answer: the adjugate's largest column instead
    k0, k1, k2, k3, best = j00, j01, j02, j03, abs(j00)
    larger = abs(j11) > best
    k0, k1, k2, k3 = (j01 if larger else k0), (j11 if larger else k1), (j12 if larger else k2), (j13 if larger else k3)
    best = abs(j11) if larger else best
    larger = abs(j22) > best
    k0, k1, k2, k3 = (j02 if larger else k0), (j12 if larger else k1), (j22 if larger else k2), (j23 if larger else k3)
    best = abs(j22) if larger else best
    larger = abs(j33) > best
    k0, k1, k2, k3 = (j03 if larger else k0), (j13 if larger else k1), (j23 if larger else k2), (j33 if larger else k3)
    nx = x0 * x0 + x1 * x1 + x2 * x2 + x3 * x3
    nk = k0 * k0 + k1 * k1 + k2 * k2 + k3 * k3
    column = nx < 1e-6 * nk
    x0, x1, x2, x3 = (k0 if column else x0), (k1 if column else x1), (k2 if column else x2), (k3 if column else x3)
    nx = nk if column else nx
    sgn = 1.0 if x0 * v0 + x1 * v1 + x2 * v2 + x3 * v3 >= 0.0 else -1.0
    found = (nx > 0.0) & (nx < np.inf)  # else keep the previous rotation
    s = sgn / np.sqrt(nx) if found else 1.0 / np.sqrt(nv)
    return (s * (x0 if found else v0), s * (x1 if found else v1), s * (x2 if found else v2),
            s * (x3 if found else v3))


#: Newton steps every sphere takes in the vector pass. From sqrt(3) |C|_F (>= s1 + s2 + s3 >=
#: l_max, nearly exact for C near a rotation) to 1e-11 relative, where rounding takes over:
#: during a drag, with 4 steps 21% of homer's spheres had not arrived (0.1% of the
#: armadillo's), with 5 steps 0.2%, with 6 none (0.1% of cheburashka's); the rest continue on
#: their own.
VECTOR_NEWTON_STEPS = 6


@numba.njit(cache=True, error_model="numpy", fastmath={"contract"})
def _horn_vector_pass(Cs, q_prev, q_new, unsettled):
    """Every sphere's quaternion after ``VECTOR_NEWTON_STEPS`` Newton steps, in vector lanes
    (structure of arrays: ``Cs`` (9, nb) holds ``C[j, k]`` in row ``3 j + k``; quaternions
    (4, nb)). ``unsettled[b] > 0`` where the last step was above 1e-11 of the root. Only the
    quaternion is stored here: with the nine rotation entries too, the loop has more memory
    streams than LLVM checks for overlap, and it stays scalar."""
    for b in range(Cs.shape[1]):
        n00, n01, n02, n03, n11, n12, n13, n22, n23, n33, fro, a2, a1, a0 = _horn_matrix(
            Cs[0, b], Cs[3, b], Cs[6, b], Cs[1, b], Cs[4, b], Cs[7, b], Cs[2, b], Cs[5, b], Cs[8, b])
        lam = np.sqrt(3.0 * fro)
        step = 0.0
        for _ in range(VECTOR_NEWTON_STEPS):
            lam, step = _newton_step(lam, a2, a1, a0)
        unsettled[b] = abs(step) - 1e-11 * lam
        w0, w1, w2, w3 = _horn_quaternion(n00, n01, n02, n03, n11, n12, n13, n22, n23, n33, fro,
                                          lam, q_prev[0, b], q_prev[1, b], q_prev[2, b],
                                          q_prev[3, b])
        q_new[0, b], q_new[1, b], q_new[2, b], q_new[3, b] = w0, w1, w2, w3


@numba.njit(cache=True, error_model="numpy")
def _horn_settle(Cs, q_prev, q_new, b):
    """Sphere b again, with Newton steps until they fall below 1e-11 of the root (at most 50)."""
    n00, n01, n02, n03, n11, n12, n13, n22, n23, n33, fro, a2, a1, a0 = _horn_matrix(
        Cs[0, b], Cs[3, b], Cs[6, b], Cs[1, b], Cs[4, b], Cs[7, b], Cs[2, b], Cs[5, b], Cs[8, b])
    lam = np.sqrt(3.0 * fro)
    for _ in range(50):
        lam, step = _newton_step(lam, a2, a1, a0)
        if not abs(step) > 1e-11 * lam:
            break
    w0, w1, w2, w3 = _horn_quaternion(n00, n01, n02, n03, n11, n12, n13, n22, n23, n33, fro, lam,
                                      q_prev[0, b], q_prev[1, b], q_prev[2, b], q_prev[3, b])
    q_new[0, b], q_new[1, b], q_new[2, b], q_new[3, b] = w0, w1, w2, w3


@numba.njit(cache=True, error_model="numpy", fastmath={"contract"})
def _quaternion_matrices(q_T, Rs):
    """Rotation matrices ``Rs`` (9, nb), entry ``R[j, k]`` in row ``3 j + k``, of unit
    quaternions ``q_T`` (4, nb)."""
    for b in range(q_T.shape[1]):
        w0, w1, w2, w3 = q_T[0, b], q_T[1, b], q_T[2, b], q_T[3, b]
        Rs[0, b] = w0 * w0 + w1 * w1 - w2 * w2 - w3 * w3
        Rs[1, b] = 2.0 * (w1 * w2 - w0 * w3)
        Rs[2, b] = 2.0 * (w1 * w3 + w0 * w2)
        Rs[3, b] = 2.0 * (w1 * w2 + w0 * w3)
        Rs[4, b] = w0 * w0 - w1 * w1 + w2 * w2 - w3 * w3
        Rs[5, b] = 2.0 * (w2 * w3 - w0 * w1)
        Rs[6, b] = 2.0 * (w1 * w3 - w0 * w2)
        Rs[7, b] = 2.0 * (w2 * w3 + w0 * w1)
        Rs[8, b] = w0 * w0 - w1 * w1 - w2 * w2 + w3 * w3


@numba.njit(cache=True, error_model="numpy")
def _horn_rotations(Cs, q, Rs):
    """The rotations maximising ``tr(M_b^T C_b)``: ``Cs`` (9, nb) as in
    :func:`_horn_vector_pass`, ``q`` (nb, 4) the previous quaternions, updated in place, and the
    rotations into ``Rs`` (9, nb)."""
    nb = Cs.shape[1]
    q_prev = np.empty((4, nb))
    for b in range(nb):
        for c in range(4):
            q_prev[c, b] = q[b, c]
    q_new = np.empty((4, nb))
    unsettled = np.empty(nb)
    _horn_vector_pass(Cs, q_prev, q_new, unsettled)
    for b in range(nb):
        if unsettled[b] > 0.0:
            _horn_settle(Cs, q_prev, q_new, b)
        for c in range(4):
            q[b, c] = q_new[c, b]
    _quaternion_matrices(q_new, Rs)


@numba.njit(cache=True, error_model="numpy")
def _local_step(GY, rest, targets, weights, q, out):
    nb, n_edges = GY.shape[0], GY.shape[1]
    Cs = np.zeros((9, nb))
    for b in range(nb):
        for i in range(n_edges):
            w = weights[b, i]
            for j in range(3):
                dj = w * (rest[b, i, j] + GY[b, i, j])
                for k in range(3):
                    Cs[3 * j + k, b] += dj * targets[b, i, k]
    Rs = np.empty((9, nb))
    _horn_rotations(Cs, q, Rs)
    energy = 0.0
    for b in range(nb):
        for i in range(n_edges):
            w = weights[b, i]
            for j in range(3):
                acc = 0.0
                for k in range(3):
                    acc += Rs[3 * j + k, b] * targets[b, i, k]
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
    C = np.asarray(C, dtype=np.float64)
    Cs = np.ascontiguousarray(C.reshape(-1, 9).T)
    Rs = np.empty_like(Cs)
    _horn_rotations(Cs, quaternions, Rs)
    return Rs.T.reshape(-1, 3, 3).copy()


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
