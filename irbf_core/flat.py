"""Flat shapes: a 2D mesh in a 3D file (every vertex on one plane, in any orientation).

Such a shape has no volume: the voxel interior is a thin shell around it. It poses in its
plane when the whole problem is symmetric about the plane, because the reflection of a
minimiser is then a minimiser too, and the regularised minimiser is unique:

* its unit frame turns the plane onto z = 0 (:func:`shape_frame`); the shell grid, centred on
  the bounding box, is then symmetric about it, and so are the spheres' diameters, which run
  along the unit frame's axes;
* the spheres are put on the plane (:func:`symmetric_spheres`): the shell's packing picks
  voxels above and below it at random;
* the IRBF centres lie on the shape, so on the plane.

Handles moved in the plane then give a map that keeps the plane (measured in docs/objects.md).
"""
from __future__ import annotations

import numpy as np

from .frame import UnitFrame
from .spheres import Spheres

#: A shape is flat when every vertex lies within this fraction of its bounding-box diagonal
#: of one plane (text formats print 6 to 8 digits).
FLAT_TOLERANCE = 1e-6


def best_plane(V):
    """The least-squares plane of points ``V`` (n, 3).

    Returns
    -------
    normal : (3,) float64 array
        Unit normal (the direction of least variance).
    point : (3,) float64 array
        The centroid (on the plane).
    axes : (3, 3) float64 array
        Rows: the two in-plane directions of most and less variance, then the normal; a
        rotation (determinant +1).
    residual : float
        Largest distance of a point from the plane.
    """
    V = np.asarray(V, dtype=np.float64)
    point = V.mean(axis=0)
    _, _, Vt = np.linalg.svd(V - point, full_matrices=False)
    axes = Vt.copy()
    if np.linalg.det(axes) < 0:
        axes[2] = -axes[2]
    residual = float(np.abs((V - point) @ axes[2]).max())
    return axes[2], point, axes, residual


def flat_plane(V, tolerance=FLAT_TOLERANCE):
    """``(normal, point)`` of the plane every point of ``V`` (n, 3) lies on, within
    ``tolerance`` of the bounding-box diagonal; None when the points are not flat."""
    V = np.asarray(V, dtype=np.float64)
    diagonal = float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))
    if V.shape[0] < 3 or not diagonal > 0:
        return None
    normal, point, _, residual = best_plane(V)
    return (normal, point) if residual <= tolerance * diagonal else None


def is_flat(V, tolerance=FLAT_TOLERANCE):
    """Whether every point of ``V`` (n, 3) lies on one plane (see :func:`flat_plane`)."""
    return flat_plane(V, tolerance) is not None


def planar_axes(normal):
    """A rotation (3, 3) whose last row is ``normal``: the identity (or a permutation of the
    user's axes, signs kept right-handed) when the plane is a coordinate plane, so that a
    shape drawn in the xy plane keeps its axes."""
    normal = np.asarray(normal, dtype=np.float64)
    normal = normal / np.linalg.norm(normal)
    k = int(np.argmax(np.abs(normal)))
    if abs(abs(normal[k]) - 1.0) < 1e-12:
        sign = np.sign(normal[k])
        others = [i for i in range(3) if i != k]
        R = np.zeros((3, 3))
        R[0, others[0]] = 1.0
        R[1, others[1]] = 1.0
        R[2, k] = sign
        if np.linalg.det(R) < 0:
            R[1] = -R[1]
        return R
    helper = np.eye(3)[int(np.argmin(np.abs(normal)))]
    u = np.cross(helper, normal)
    u /= np.linalg.norm(u)
    return np.array([u, np.cross(normal, u), normal])


def shape_frame(V, tolerance=FLAT_TOLERANCE):
    """The unit frame of a shape's vertices ``V`` (n, 3): :meth:`UnitFrame.of` for a solid; for
    a flat shape the frame that also turns its plane onto z = 0, centred on the bounding box
    in the plane's axes (so the grid around it is symmetric about the plane)."""
    plane = flat_plane(V, tolerance)
    if plane is None:
        return UnitFrame.of(V)
    R = planar_axes(plane[0])
    W = np.asarray(V, dtype=np.float64) @ R.T
    lo, hi = W.min(axis=0), W.max(axis=0)
    mid = 0.5 * (lo + hi)
    return UnitFrame(center=mid @ R, scale=float(np.linalg.norm(hi - lo)), rotation=R)


def symmetric_spheres(spheres):
    """The spheres moved onto the plane z = 0 (a flat shape's unit frame), duplicates merged.

    Each sphere keeps its radius; its centre drops onto the plane, where the shell is thickest.
    """
    C = spheres.centers.copy()
    C[:, 2] = 0.0
    key = np.round(np.column_stack([C, spheres.radii]) * 1e9)
    _, first = np.unique(key, axis=0, return_index=True)
    first = np.sort(first)
    return Spheres(C[first], spheres.radii[first].copy())


def plane_distance(P, normal, point):
    """Distances (n,) of points ``P`` (n, 3) from the plane through ``point`` with unit
    ``normal``."""
    return np.abs((np.asarray(P, dtype=np.float64) - point) @ np.asarray(normal, dtype=np.float64))
