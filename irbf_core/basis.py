"""The IRBF basis: an affine part plus normalised inverse multiquadrics of interior distance.

Row of a point p (length K = m + 4)::

    beta(p) = [p_x, p_y, p_z, 1, phi_1(p), ..., phi_m(p)]
    phi_j(p) = Phi(d_I(p, c_j)) / sum_l Phi(d_I(p, c_l)),   Phi(r) = 1 / sqrt(r^2 + h^2)

The normalisation makes the phi sum to one (constants reproduced); the affine part makes every
affine map exact: with ``X = [A^T; t^T; 0]``, ``beta(p) @ X = A p + t``.
"""
from __future__ import annotations

import numpy as np

AFFINE_ROWS = 4


def inverse_multiquadric(r, h):
    """``Phi(r) = 1 / sqrt(r^2 + h^2)`` elementwise; regular everywhere for ``h > 0``."""
    r = np.asarray(r)
    return 1.0 / np.sqrt(r * r + h * h)


def normalized_rbf(D, h, dtype=np.float64):
    """Normalised inverse multiquadrics ``phi`` (n, m) from distances ``D`` (n, m).

    Rows sum to one. ``dtype=float32`` halves the memory of a large evaluation matrix.
    """
    Phi = inverse_multiquadric(np.asarray(D, dtype=np.float64), h)
    Phi /= Phi.sum(axis=1, keepdims=True)
    return Phi.astype(dtype, copy=False)


def irbf_basis(points, D, h):
    """Full basis rows ``beta`` (n, m + 4) of ``points`` (n, 3) with centre distances ``D`` (n, m)."""
    points = np.asarray(points, dtype=np.float64)
    n = points.shape[0]
    return np.hstack([points, np.ones((n, 1)), normalized_rbf(D, h)])


def identity_coefficients(m):
    """Coefficients ``X`` (m + 4, 3) of the identity map."""
    X = np.zeros((m + AFFINE_ROWS, 3))
    X[:3, :3] = np.eye(3)
    return X


def affine_coefficients(T, m):
    """Coefficients (m + 4, 3) of the affine map ``p -> T[:3, :3] p + T[:3, 3]`` (T is 4x4)."""
    T = np.asarray(T, dtype=np.float64)
    X = np.zeros((m + AFFINE_ROWS, 3))
    X[:3, :] = T[:3, :3].T
    X[3, :] = T[:3, 3]
    return X


def evaluate(points, phi, X):
    """Deformed positions ``beta(p) @ X`` (n, 3) from ``points`` (n, 3) and their ``phi`` (n, m).

    The affine part runs in float64; ``phi`` may be float32 (its product then is too), which is
    what makes the per-frame evaluation of a large mesh memory-bound rather than compute-bound.
    """
    X = np.asarray(X, dtype=np.float64)
    out = np.asarray(points, dtype=np.float64) @ X[:3] + X[3]
    out += phi @ X[AFFINE_ROWS:].astype(phi.dtype, copy=False)
    return out
