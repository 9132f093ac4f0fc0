"""Fast marching on the voxel interior (scikit-fmm): the eikonal distance inside the shape."""
from __future__ import annotations

import numpy as np

from .grid import UNREACHABLE, DetourDistance, make_domain, source_voxels


class FMMDistance(DetourDistance):
    """Interior distance by fast marching from each centre through the usable voxels.

    Each centre starts a front on a small ball around it (so its exact position counts, not
    just its voxel); voxels the front cannot reach (another part of the shape) get
    ``Euclidean + UNREACHABLE``.

    Parameters
    ----------
    V, F : the surface in the unit frame.
    centers : (m, 3) float64 array
    grid : InteriorGrid
    progress : callable or None
        ``progress(fraction)``.
    order : int
        Order of the scikit-fmm scheme (2: second order where the front allows).
    """

    name = "fmm"

    def __init__(self, V, F, centers, grid=None, progress=None, order=2):
        import skfmm

        if grid is None:
            raise ValueError("fmm needs the interior grid")
        self.centers = np.asarray(centers, dtype=np.float64)
        self.domain = make_domain(grid, V, F)
        d = self.domain
        usable_ijk = np.argwhere(d.usable)
        lo, hi = usable_ijk.min(axis=0), usable_ijk.max(axis=0) + 1
        box = tuple(slice(a, b) for a, b in zip(lo, hi))
        mask = ~d.usable[box]
        ijk_box = np.indices(mask.shape).reshape(3, -1).T + lo
        P_box = grid.voxel_centers(ijk_box)
        usable_in_box = ~mask.reshape(-1)
        P_usable = P_box[usable_in_box]
        radius, sources = source_voxels(d, self.centers)
        box_of_usable = np.flatnonzero(usable_in_box)
        values = np.empty((self.centers.shape[0], P_usable.shape[0]), dtype=np.float32)
        for j, c in enumerate(self.centers):
            euclid = np.linalg.norm(P_box - c, axis=1)
            source = np.zeros(euclid.shape, dtype=bool)
            source[box_of_usable[sources[j]]] = True
            for _ in range(4):
                # Negative on the centre's own side of its ball only: voxels of the ball
                # that it cannot see (across a slit) are reached by the front, not seeded.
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
            if progress is not None and (j % 8 == 0 or j == len(self.centers) - 1):
                progress((j + 1) / len(self.centers))
        # usable voxels in box order equal argwhere(usable) order (both C order).
        self._set_detour(d, values, sources)

