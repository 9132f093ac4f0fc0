"""4x4 handle transforms as translation, rotation and scale about a pivot.

A handle transform ``T`` maps a rest vertex ``p`` to ``T @ [p, 1]``. About the handle's pivot
``c`` (its rest centroid) it reads ``T = Tr(c + t) R S Tr(-c)``: the pivot moves by ``t``, and
the shape around it is rotated by ``R`` after being scaled by the symmetric ``S`` (the polar
decomposition of the linear part). Interpolating ``t`` and ``S`` linearly and ``R`` by slerp
moves the pivot on a straight line and turns about it, as an animator expects.

Quaternions are ``(w, x, y, z)``; Euler angles are degrees about x, then y, then z of the
world (``R = Rz @ Ry @ Rx``, Blender's "XYZ").
"""
from __future__ import annotations

import numpy as np

from .errors import IRBFError


def quaternion_from_matrix(R):
    """Unit quaternion (4,) of a rotation matrix (3, 3), with ``w >= 0``."""
    R = np.asarray(R, dtype=np.float64)
    trace = np.trace(R)
    if trace > 0:
        s = 2.0 * np.sqrt(trace + 1.0)
        q = [0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s]
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * np.sqrt(max(1.0 + R[i, i] - R[j, j] - R[k, k], 1e-300))
        q = np.empty(4)
        q[0] = (R[k, j] - R[j, k]) / s
        q[1 + i] = 0.25 * s
        q[1 + j] = (R[j, i] + R[i, j]) / s
        q[1 + k] = (R[k, i] + R[i, k]) / s
    q = np.asarray(q, dtype=np.float64)
    q /= np.linalg.norm(q)
    return -q if q[0] < 0 else q


def matrix_from_quaternion(q):
    """Rotation matrix (3, 3) of a quaternion (4,) (normalised first)."""
    w, x, y, z = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def slerp(q0, q1, u):
    """Spherical interpolation (4,) from ``q0`` (u = 0) to ``q1`` (u = 1), the short way."""
    q0 = np.asarray(q0, dtype=np.float64)
    q1 = np.asarray(q1, dtype=np.float64)
    dot = float(q0 @ q1)
    if dot < 0:
        q1, dot = -q1, -dot
    if dot > 0.9995:
        q = q0 + u * (q1 - q0)
        return q / np.linalg.norm(q)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    return (np.sin((1 - u) * theta) * q0 + np.sin(u * theta) * q1) / np.sin(theta)


def polar(A):
    """Polar decomposition ``A = R S`` of a (3, 3) matrix: R a rotation (det +1), S symmetric.
    A reflection (det A < 0) ends up in S (one negative eigenvalue)."""
    U, sigma, Vt = np.linalg.svd(np.asarray(A, dtype=np.float64))
    D = np.eye(3)
    if np.linalg.det(U @ Vt) < 0:
        D[2, 2] = -1.0
    R = U @ D @ Vt
    S = R.T @ np.asarray(A, dtype=np.float64)
    return R, 0.5 * (S + S.T)


def _check(T):
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise IRBFError("a transform must be a finite 4x4 matrix")
    return T


def decompose(T, pivot):
    """Translation (3,) of the pivot, rotation quaternion (4,) and symmetric scale (3, 3) of a
    4x4 transform about ``pivot`` (3,)."""
    T = _check(T)
    c = np.asarray(pivot, dtype=np.float64).reshape(3)
    R, S = polar(T[:3, :3])
    t = T[:3, :3] @ c + T[:3, 3] - c
    return t, quaternion_from_matrix(R), S


def compose(t, q, S, pivot):
    """The 4x4 transform ``Tr(pivot + t) R(q) S Tr(-pivot)``."""
    c = np.asarray(pivot, dtype=np.float64).reshape(3)
    A = matrix_from_quaternion(q) @ np.asarray(S, dtype=np.float64)
    T = np.eye(4)
    T[:3, :3] = A
    T[:3, 3] = c + np.asarray(t, dtype=np.float64) - A @ c
    return T


def interpolate(T0, T1, u, pivot):
    """Transform at ``u`` in [0, 1] between ``T0`` and ``T1``: the pivot's translation and the
    scale linearly, the rotation by slerp (about the pivot)."""
    t0, q0, S0 = decompose(T0, pivot)
    t1, q1, S1 = decompose(T1, pivot)
    u = float(u)
    return compose((1 - u) * t0 + u * t1, slerp(q0, q1, u), (1 - u) * S0 + u * S1, pivot)


# ---------------------------------------------------------------------- the transform fields
def _axis_rotation(axis, degrees):
    a = np.radians(degrees)
    c, s = np.cos(a), np.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


def matrix_from_euler(degrees):
    """Rotation (3, 3) of Euler angles (3,) in degrees: ``Rz @ Ry @ Rx``."""
    x, y, z = np.asarray(degrees, dtype=np.float64).reshape(3)
    return _axis_rotation(2, z) @ _axis_rotation(1, y) @ _axis_rotation(0, x)


def euler_from_matrix(R):
    """Euler angles (3,) in degrees of a rotation (3, 3) (inverse of :func:`matrix_from_euler`;
    at gimbal lock x takes the whole turn)."""
    R = np.asarray(R, dtype=np.float64)
    sy = -R[2, 0]
    if abs(sy) < 1.0 - 1e-12:
        y = np.arcsin(np.clip(sy, -1, 1))
        x = np.arctan2(R[2, 1], R[2, 2])
        z = np.arctan2(R[1, 0], R[0, 0])
    else:
        y = np.pi / 2 * np.sign(sy)
        x = np.arctan2(-R[1, 2], R[1, 1])
        z = 0.0
    return np.degrees([x, y, z])


def transform_fields(T, pivot):
    """What the transform fields show: translation of the pivot (3,), Euler rotation in
    degrees (3,), and the scale along the handle's own axes (3,) (the diagonal of S)."""
    t, q, S = decompose(T, pivot)
    return t, euler_from_matrix(matrix_from_quaternion(q)), np.diag(S).copy()


def transform_from_fields(translate, rotate_degrees, scale, pivot):
    """The 4x4 transform of typed field values (inverse of :func:`transform_fields` when the
    scale has no shear)."""
    s = np.asarray(scale, dtype=np.float64).reshape(3)
    if not np.all(np.isfinite(s)) or np.any(np.abs(s) < 1e-9):
        raise IRBFError("scale must be finite and non-zero")
    R = matrix_from_euler(rotate_degrees)
    return compose(translate, quaternion_from_matrix(R), np.diag(s), pivot)


def nudge(T, pivot, kind, delta, space="world"):
    """``T`` moved by a field's drag: ``delta`` (3,) of translation, degrees of rotation (about
    x, y, z in turn) or scale, along the world's axes or the handle's own (``space="local"``).
    Rotations and scales act about the pivot's current position. Scale is always along the
    handle's axes (a world-axis scale of a turned handle would shear it)."""
    if kind not in ("translate", "rotate", "scale"):
        raise IRBFError(f"unknown transform field '{kind}'")
    if space not in ("world", "local"):
        raise IRBFError(f"space must be world or local (got '{space}')")
    t, q, S = decompose(T, pivot)
    R = matrix_from_quaternion(q)
    delta = np.asarray(delta, dtype=np.float64).reshape(3)
    if kind == "translate":
        t = t + (R @ delta if space == "local" else delta)
    elif kind == "rotate":
        D = matrix_from_euler(delta)
        R = R @ D if space == "local" else D @ R
        q = quaternion_from_matrix(R)
    else:
        s = np.diag(S) + delta
        if np.any(np.abs(s) < 1e-6):
            raise IRBFError("scale cannot reach zero")
        S = S + np.diag(delta)
    return compose(t, q, S, pivot)
