"""The rigidity structure of a sphere: six points on three orthogonal axes, and edges between them.

The points of sphere b are ``s_b ± r_b u_i``. Two structures join them:

- ``"diameters"``: the three diameters (the paper's structure). For a locally linear
  deformation with Jacobian J their energy is ``4 r^2 ||M S - J||_F^2``, whatever the axes'
  orientation, so the coordinate axes serve. But all three pass through the centre, so they see
  the Jacobian there and nothing of how it varies: a bend whose neutral axis runs through the
  centre stretches none of them. A chain of spheres along a beam then bends almost for free.
- ``"octahedron"``: the diameters and the twelve edges of the octahedron the points span
  (``r (±u_i ± u_j)``). The rims lie off the centre and stretch under bending (by ``kappa r^2
  / 2`` for curvature kappa), so the structure resists it. For a linear map the rims add
  ``8 r^2 ||M S - J||^2``: still isotropic, and the weights are normalised anyway.

The octahedron costs no more than the diameters. Write the points as ``m_i ± h_i`` (``m_i``
the midpoint of diameter i, ``h_i`` half of it). Summed over its four sign combinations, a
pair (i, j) of rims with weight rho gives ``4 rho (|a_i|^2 + |a_j|^2 + |m_i - m_j|^2)`` with
``a_i = M S r u_i - h_i``: every term odd in a sign cancels. So the octahedron is the diameters
with weight ``1 + 2 rho`` plus ``4 rho sum_{i<j} |m_i - m_j|^2``, a bending term without any
rotation in it (the midpoints coincide at rest; a bend separates them by ``r^2 / 2`` times the
difference of second derivatives). The solver puts that term in its constant matrix
(:func:`bending_rows`, :func:`octahedron_weights`), exactly equal for every deformation.
"""
from __future__ import annotations

import numpy as np

from .errors import IRBFError

STRUCTURES = ("diameters", "octahedron")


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


def structure_edges(structure="diameters"):
    """Edges of the structure as pairs of point indices, (E, 2) int array.

    Points are numbered ``0, 1, 2`` for ``plus[:, i]`` and ``3, 4, 5`` for ``minus[:, i]``; an
    edge ``(a, b)`` runs from point b to point a. The three diameters come first.
    """
    if structure not in STRUCTURES:
        raise IRBFError(f"unknown structure '{structure}' (use one of: {', '.join(STRUCTURES)})")
    edges = [(i, 3 + i) for i in range(3)]
    if structure == "octahedron":
        for i in range(3):
            for j in range(i + 1, 3):
                edges += [(i, j), (i, 3 + j), (3 + i, j), (3 + i, 3 + j)]
    return np.array(edges, dtype=np.int64)


def edge_rows(rows_plus, rows_minus, edges):
    """Rows of the edges from rows of the points.

    Parameters
    ----------
    rows_plus, rows_minus : (nb, 3, k) float arrays
        Any per-point rows (positions, basis rows) of ``plus`` and ``minus``.
    edges : (E, 2) int array from :func:`structure_edges`

    Returns
    -------
    (nb, E, k) array: ``rows[a] - rows[b]`` per edge.
    """
    points = np.concatenate([rows_plus, rows_minus], axis=1)  # (nb, 6, k)
    return points[:, edges[:, 0]] - points[:, edges[:, 1]]


def rest_edges(radii, structure="diameters"):
    """Rest edges (nb, E, 3): ``[b, e]`` the e-th edge of sphere b (diameters ``2 r_b u_i``)."""
    radii = np.asarray(radii, dtype=np.float64)
    plus, minus = structure_points(np.zeros((radii.size, 3)), radii)
    return edge_rows(plus, minus, structure_edges(structure))


def sphere_weights(radii, power=1.0, structure="diameters", rim_weight=1.0):
    """Per-edge weights ``w_{e,b}`` (nb, E), proportional to ``r_b ** power``.

    With ``power = 1`` a sphere's energy (``c r^2 ||M S - J||^2`` times the weight) grows with
    its volume, so the sum approximates the integral of the distortion over the interior.
    The octahedron's rims weigh ``rim_weight`` times its diameters. The weights are normalised
    so that ``sum w |e|^2 = 1``: the ARAP term is then a relative measure, and ``lambda`` and
    the constraint weight mean the same thing on every shape.
    """
    radii = np.asarray(radii, dtype=np.float64)
    n_edges = structure_edges(structure).shape[0]
    w = np.repeat((radii / radii.mean()) ** power, n_edges).reshape(-1, n_edges)
    w[:, 3:] *= rim_weight
    lengths2 = np.sum(rest_edges(radii, structure) ** 2, axis=2)
    return w / float(np.sum(w * lengths2))


#: The pairs of diameters whose midpoints the bending term compares.
MIDPOINT_PAIRS = np.array([(0, 1), (0, 2), (1, 2)])


def bending_rows(rows_plus, rows_minus):
    """Rows of the differences of the diameters' midpoints, ``m_i - m_j``.

    Parameters
    ----------
    rows_plus, rows_minus : (nb, 3, k) float arrays
        Per-point rows of ``plus`` and ``minus`` (:func:`structure_points`).

    Returns
    -------
    (nb, 3, k) array: for each pair of :data:`MIDPOINT_PAIRS`.
    """
    mid = 0.5 * (np.asarray(rows_plus) + np.asarray(rows_minus))
    return mid[:, MIDPOINT_PAIRS[:, 0]] - mid[:, MIDPOINT_PAIRS[:, 1]]


def octahedron_weights(radii, power=1.0, rim_weight=0.25):
    """The octahedron's energy as weighted diameters plus a bending term (module doc).

    Returns
    -------
    diameter_weights : (nb, 3) float64 array
        ``(1 + 2 rho) w_b``, with ``w_b`` the diameters' weight of :func:`sphere_weights` for
        the whole octahedron.
    bending_weights : (nb, 3) float64 array
        ``4 rho w_b`` per midpoint pair.
    """
    w = sphere_weights(radii, power, "octahedron", rim_weight)[:, :3]
    return (1.0 + 2.0 * rim_weight) * w, 4.0 * rim_weight * w
