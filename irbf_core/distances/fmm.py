"""Fast marching on the voxel interior (scikit-fmm): the eikonal distance inside the shape."""
from __future__ import annotations

import numpy as np

from ..errors import IRBFError
from .grid import UNREACHABLE, DetourDistance, route_through_spheres, source_voxels


def fmm_grid_distances(domain, centers, order=2, progress=None):
    """Fast-marching distances from each centre to every usable voxel.

    Each centre starts a front on the usable voxels of a small ball around it that it sees
    (:func:`source_voxels`), so its exact position counts, not just its voxel; inside the ball
    the distance is the straight line. Voxels the front cannot reach (another part of the
    shape) get ``Euclidean + UNREACHABLE``.

    Parameters
    ----------
    domain : VoxelDomain
    centers : (m, 3) float64 array
    order : int
        Order of the scikit-fmm scheme (2: second order where the front allows).
    progress : callable or None
        ``progress(fraction)``.

    Returns
    -------
    values : (m, nu) float32 array
        Distances at the usable voxels, in ``np.argwhere(domain.usable)`` order.
    sources : list of m int64 arrays
        Each centre's source voxels (compact usable indices).
    """
    import skfmm

    grid = domain.grid
    centers = np.asarray(centers, dtype=np.float64)
    usable_ijk = np.argwhere(domain.usable)
    lo, hi = usable_ijk.min(axis=0), usable_ijk.max(axis=0) + 1
    box = tuple(slice(a, b) for a, b in zip(lo, hi))
    mask = ~domain.usable[box]
    # The box's voxel centres per axis: a centre's straight distances to all of them are a
    # broadcast of three axis terms, not a pass over (cells, 3) points per centre.
    axes = [grid.origin[a] + grid.spacing * np.arange(lo[a], hi[a], dtype=np.float64) for a in range(3)]
    usable_in_box = ~mask.reshape(-1)
    radius, sources = source_voxels(domain, centers)
    box_of_usable = np.flatnonzero(usable_in_box)
    values = np.empty((centers.shape[0], int(usable_in_box.sum())), dtype=np.float32)
    for j, c in enumerate(centers):
        dx, dy, dz = ((axes[a] - c[a]) ** 2 for a in range(3))
        euclid = np.sqrt((dx[:, None, None] + dy[None, :, None]) + dz[None, None, :]).reshape(-1)
        source = np.zeros(euclid.shape, dtype=bool)
        source[box_of_usable[sources[j]]] = True
        for _ in range(4):
            # Negative on the centre's own side of its ball only: voxels of the ball that it
            # cannot see (across a slit) are reached by the front, not seeded.
            phi = np.where(source, euclid - radius[j], np.maximum(euclid - radius[j], 0.5 * grid.spacing))
            phi = np.ma.MaskedArray(phi.reshape(mask.shape), mask)
            try:
                front = skfmm.distance(phi, dx=grid.spacing, order=order)
                break
            except ValueError:  # the ball holds no usable voxel with a usable neighbour
                radius[j] *= 2.0
                source |= euclid < radius[j]
        else:
            front = np.ma.MaskedArray(np.zeros(mask.shape), np.ones(mask.shape, bool))
        reached = ~np.ma.getmaskarray(front).reshape(-1)[usable_in_box]
        dist = np.ma.getdata(front).reshape(-1)[usable_in_box] + radius[j]
        e = euclid[usable_in_box]
        dist = np.where(source[usable_in_box], e, dist)  # the seeded ball: straight line
        values[j] = np.where(reached, dist, e + UNREACHABLE)
        if progress is not None and (j % 8 == 0 or j == len(centers) - 1):
            progress((j + 1) / len(centers))
    # usable voxels in box order equal argwhere(usable) order (both C order).
    return values, sources


class FMMDistance(DetourDistance):
    """Interior distance by fast marching (:func:`fmm_grid_distances`), stored as its detour
    over the straight line (:class:`DetourDistance`).

    Parameters
    ----------
    V, F : the surface in the unit frame.
    centers : (m, 3) float64 array
    grid : InteriorGrid
    progress : callable or None
        ``progress(fraction)``.
    spheres : Spheres or None
        The shape's spheres: paths through them reach parts thinner than a voxel
        (:func:`~irbf_core.distances.grid.route_through_spheres`).
    order : int
        Order of the scikit-fmm scheme.
    domain : VoxelDomain or None
        The voxels to work on, made of ``grid`` when None (:meth:`make_domain`; a cached one
        from :func:`irbf_core.precompute.precompute_domain`).
    """

    name = "fmm"
    #: The grid it works on: the shape's own (None), not a coarser one.
    DOMAIN_VOXELS = None

    def __init__(self, V, F, centers, grid=None, progress=None, spheres=None, order=2, domain=None):
        if grid is None:
            raise IRBFError("fmm needs the interior grid")
        self.centers = np.asarray(centers, dtype=np.float64)
        domain = self.make_domain(grid, V, F) if domain is None else domain
        values, sources = fmm_grid_distances(domain, self.centers, order, progress)
        if spheres is not None:
            self.routes = route_through_spheres(values, self.centers, domain, spheres, V, F)
        self._set_detour(domain, values, sources)
