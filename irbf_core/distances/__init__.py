"""Interior distances from the IRBF centres, behind one interface.

``make_interior_distance(name, V, F, centers, grid)`` returns an object ``d`` with
``d(points) -> (n, m)`` distances from each of the ``m`` centres to each point, and
``d.name``. Methods register themselves in :data:`DISTANCE_METHODS`.
"""
from __future__ import annotations

import numpy as np

from ..errors import IRBFError
from .euclidean import EuclideanDistance
from .fmm import FMMDistance
from .heat import HeatDistance
from .mvc import MVCDistance

DISTANCE_METHODS = {
    "euclidean": EuclideanDistance,
    "fmm": FMMDistance,
    "mvc": MVCDistance,
    "heat": HeatDistance,
}
#: How the methods are named in a user interface.
DISTANCE_LABELS = {"euclidean": "Euclidean", "fmm": "FMM", "mvc": "MVC", "heat": "Heat"}


def make_interior_distance(name, V, F, centers, grid=None, progress=None, **options):
    """Build the interior distance ``name`` for centres ``centers`` (m, 3) of the shape (V, F).

    Parameters
    ----------
    name : str
        One of :data:`DISTANCE_METHODS`.
    V : (n, 3) float64 array
        Surface vertices in the unit frame.
    F : (f, 3) int64 array
    centers : (m, 3) float64 array
    grid : InteriorGrid or None
        The voxel interior, for methods that work in the volume.
    progress : callable or None
        ``progress(fraction)`` during precomputation.

    Returns
    -------
    callable
        ``d(points (n, 3)) -> (n, m) float64``.
    """
    try:
        cls = DISTANCE_METHODS[name]
    except KeyError:
        raise IRBFError(f"unknown distance '{name}' (use one of: {', '.join(DISTANCE_METHODS)})") from None
    return cls(V, F, centers, grid=grid, progress=progress, **options)


def distance_to_arrays(distance):
    """The state of a distance object as a dict of arrays (for the cache)."""
    out = {"centers": np.asarray(distance.centers)}
    domain = getattr(distance, "domain", None)
    if domain is not None:
        out.update(domain.grid.to_arrays())
        out.update({"usable": domain.usable, "active_ijk": domain.active_ijk.astype(np.int32),
                    "nearest_usable": domain.nearest_usable, "fields": distance.fields})
    if hasattr(distance, "center_embedding"):
        out["center_embedding"] = distance.center_embedding
    return out


def distance_from_arrays(name, arrays, surface=None):
    """Rebuild a distance object saved by :func:`distance_to_arrays`; ``surface`` is the
    ``(V, F)`` it was computed for (unit frame), which sampling near slits needs."""
    from ..volume import InteriorGrid
    from .grid import VoxelDomain

    cls = DISTANCE_METHODS[name]
    obj = cls.__new__(cls)
    obj.centers = np.asarray(arrays["centers"], dtype=np.float64)
    if "fields" in arrays:
        grid = InteriorGrid.from_arrays(arrays)
        active_ijk = np.asarray(arrays["active_ijk"], dtype=np.int64)
        active = np.zeros(grid.shape, dtype=bool)
        active[tuple(active_ijk.T)] = True
        index = np.full(grid.shape, -1, dtype=np.int64)
        index[tuple(active_ijk.T)] = np.arange(active_ijk.shape[0])
        obj.domain = VoxelDomain(grid=grid, usable=np.asarray(arrays["usable"], dtype=bool),
                                 active=active, index=index, active_ijk=active_ijk,
                                 nearest_usable=np.asarray(arrays["nearest_usable"], dtype=np.int64),
                                 surface=surface)
        obj.fields = np.asarray(arrays["fields"])
    if "center_embedding" in arrays:
        obj.center_embedding = np.asarray(arrays["center_embedding"], dtype=np.float64)
    return obj
