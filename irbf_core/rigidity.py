"""The rigidity structure of a sphere: three orthogonal diameters (six end points).

The edge of axis i of sphere b runs from ``s_b - r_b u_i`` to ``s_b + r_b u_i``. Because the
axes are orthonormal, the energy of the three edges equals ``4 r^2 ||M S - J||_F^2`` for a
locally linear deformation with Jacobian J, whatever the axes' orientation, so the
coordinate axes serve.
"""
from __future__ import annotations

import numpy as np


def structure_points(centers, radii):
    """End points of the three diameters of every sphere.

    Parameters
    ----------
    centers : (nb, 3) float64 array
    radii : (nb,) float64 array

    Returns
    -------
    plus : (nb, 3, 3) float64 array
        ``plus[b, i] = s_b + r_b u_i``.
    minus : (nb, 3, 3) float64 array
        ``minus[b, i] = s_b - r_b u_i``.
    """
    centers = np.asarray(centers, dtype=np.float64)
    offsets = np.asarray(radii, dtype=np.float64)[:, None, None] * np.eye(3)[None]
    return centers[:, None, :] + offsets, centers[:, None, :] - offsets


def rest_edges(radii):
    """Rest edges ``e_{i,b} = 2 r_b u_i`` as an (nb, 3, 3) array, ``[b, i]`` the i-th edge."""
    return 2.0 * np.asarray(radii, dtype=np.float64)[:, None, None] * np.eye(3)[None]


def sphere_weights(radii, power=1.0):
    """Per-edge weights ``w_{i,b}`` (nb, 3), proportional to ``r_b ** power``.

    With ``power = 1`` a sphere's energy (``4 r^2 ||M S - J||^2`` times the weight) grows with
    its volume, so the sum approximates the integral of the distortion over the interior.
    The weights are normalised so that ``sum w |e|^2 = 1``: the ARAP term is then a relative
    measure, and ``lambda`` and the constraint weight mean the same thing on every shape.
    """
    radii = np.asarray(radii, dtype=np.float64)
    w = np.repeat((radii / radii.mean()) ** power, 3).reshape(-1, 3)
    total = float(np.sum(w * (2.0 * radii[:, None]) ** 2))
    return w / total
