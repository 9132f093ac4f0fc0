"""Filling the interior with spheres, the two ways of the seed, and pruning them.

* ``skeleton``: spheres at samples of a curve skeleton (3D thinning of the voxel interior) with a
  radius of 90% of the distance to the surface.
* ``packing``: a sphere-tree style packing of medial balls: repeatedly the deepest interior
  point not yet claimed becomes a sphere, until the spheres get too small.

Both then obey the seed's post-processing: a maximum overlap between spheres and a minimum size.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from .errors import IRBFError
from .volume import InteriorGrid, unsigned_distance

SPHERE_METHODS = ("packing", "skeleton")
#: Up to this many faces the candidate radii are exact distances to the surface; beyond, the
#: voxel depth (within half a voxel) is used: on 5M faces the exact query alone took 30 s.
EXACT_RADII_FACES = 400_000


@dataclass
class Spheres:
    """Spheres ``b = (s_b, r_b)``.

    Attributes
    ----------
    centers : (nb, 3) float64 array
    radii : (nb,) float64 array
    """

    centers: np.ndarray
    radii: np.ndarray

    def __len__(self):
        return int(self.radii.shape[0])


def sphere_overlap(c1, r1, c2, r2):
    """Overlap of sphere pairs: depth of interpenetration over the smaller diameter.

    0 when the spheres touch, 1 when the smaller lies inside the larger, negative when apart.
    Arrays broadcast: ``c1`` (..., 3), ``r1`` (...), and likewise for the second sphere.
    """
    d = np.linalg.norm(np.asarray(c1) - np.asarray(c2), axis=-1)
    return (r1 + r2 - d) / (2.0 * np.minimum(r1, r2))


def greedy_sphere_selection(P, R, max_overlap, min_radius, max_count):
    """Largest-first selection of candidate spheres with bounded pairwise overlap.

    Parameters
    ----------
    P : (k, 3) float64 array
        Candidate centres.
    R : (k,) float64 array
        Candidate radii.
    max_overlap : float
        No two selected spheres overlap more than this (see :func:`sphere_overlap`).
    min_radius : float
        Candidates smaller than this are never taken.
    max_count : int

    Returns
    -------
    (nb,) int64 array
        Indices of the selected candidates, largest first.
    """
    P = np.asarray(P, dtype=np.float64)
    score = np.where(np.asarray(R) >= min_radius, R, -np.inf).astype(np.float64)
    chosen = []
    while len(chosen) < max_count:
        i = int(np.argmax(score))
        if not np.isfinite(score[i]):
            break
        chosen.append(i)
        # Every candidate that would overlap the new sphere too much is out for good.
        blocked = sphere_overlap(P, R, P[i], R[i]) > max_overlap
        score[blocked] = -np.inf
    return np.asarray(chosen, dtype=np.int64)


def prune_spheres(spheres, max_overlap=0.5, min_radius=0.0):
    """The seed's post-processing: drop spheres below ``min_radius`` and, of any pair that
    overlaps more than ``max_overlap``, the smaller one.

    Parameters
    ----------
    spheres : Spheres
    max_overlap : float
    min_radius : float

    Returns
    -------
    Spheres
        The kept spheres, largest first.
    """
    keep = greedy_sphere_selection(spheres.centers, spheres.radii, max_overlap, min_radius,
                                   max_count=len(spheres))
    return Spheres(spheres.centers[keep].copy(), spheres.radii[keep].copy())


def _skeleton_voxels(grid: InteriorGrid):
    """Voxel indices (k, 3) of a curve skeleton of ``grid.inside``.

    3D thinning can erase a part completely (scikit-image removes bars of even width), so every
    connected part of the interior that lost its skeleton keeps its deepest voxel.
    """
    from skimage.morphology import skeletonize

    skel = skeletonize(grid.inside)
    labels, count = ndimage.label(grid.inside)
    if count:
        with_skeleton = np.unique(labels[skel])
        missing = np.setdiff1d(np.arange(1, count + 1), with_skeleton)
        if missing.size:
            deepest = ndimage.maximum_position(grid.depth, labels, missing)
            for ijk in deepest:
                skel[tuple(ijk)] = True
    return np.argwhere(skel)


def fill_spheres(grid, V=None, F=None, method="packing", radius_factor=0.9, max_overlap=0.5,
                 min_radius=0.004, max_spheres=1000):
    """Fill the interior of a shape with spheres.

    Parameters
    ----------
    grid : InteriorGrid
    V, F : arrays or None
        The surface; when given (and the grid is not a shell) sphere radii are measured exactly
        to the surface instead of to the voxel boundary.
    method : {"packing", "skeleton"}
    radius_factor : float
        Radius as a fraction of the distance to the surface (the seed uses 0.9).
    max_overlap : float
        Largest allowed overlap between two spheres (:func:`sphere_overlap`).
    min_radius : float
        Smallest sphere kept, in the units of the grid.
    max_spheres : int

    Returns
    -------
    Spheres
    """
    if method not in SPHERE_METHODS:
        raise IRBFError(f"unknown sphere method '{method}' (use one of: {', '.join(SPHERE_METHODS)})")
    if method == "skeleton":
        ijk = _skeleton_voxels(grid)
    else:
        ijk = grid.inside_indices()
    if ijk.shape[0] == 0:
        raise IRBFError("the shape has no interior at this grid resolution; raise the resolution")
    P = grid.voxel_centers(ijk)
    if V is not None and F is not None and not grid.is_shell and F.shape[0] <= EXACT_RADII_FACES:
        # Exact distances to the surface, so that the overlap test sees the final radii.
        surface_distance = unsigned_distance(V, F, P)
    else:
        # The voxel depth is measured to the nearest outside voxel centre: about half a voxel
        # more than to the surface of the (shell) interior itself.
        surface_distance = grid.depth[tuple(ijk.T)] - 0.5 * grid.spacing
    R = radius_factor * np.maximum(surface_distance, 0.25 * grid.spacing)
    chosen = greedy_sphere_selection(P, R, max_overlap, min_radius, max_spheres)
    if chosen.size == 0:
        # Every candidate is below the minimum size: keep the largest rather than nothing.
        chosen = np.array([int(np.argmax(R))])
    return Spheres(P[chosen].copy(), R[chosen].copy())
