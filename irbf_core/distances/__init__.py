"""Interior distances from the IRBF centres, behind one interface.

``make_interior_distance(name, V, F, centers, grid)`` returns an object ``d`` with
``d(points) -> (n, m)`` distances from each of the ``m`` centres to each point, and
``d.name``, and ``d.to_arrays()`` / ``cls.from_arrays(arrays, surface)`` for the cache. The
methods are listed in :data:`DISTANCE_METHODS`.
"""
from __future__ import annotations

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


def make_interior_distance(name, V, F, centers, grid=None, progress=None, spheres=None, **options):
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
    spheres : Spheres or None
        The shape's spheres; the volume methods route through them where the grid is too
        coarse for a part.

    Returns
    -------
    callable
        ``d(points (n, 3)) -> (n, m) float64``.
    """
    try:
        cls = DISTANCE_METHODS[name]
    except KeyError:
        raise IRBFError(f"unknown distance '{name}' (use one of: {', '.join(DISTANCE_METHODS)})") from None
    return cls(V, F, centers, grid=grid, progress=progress, spheres=spheres, **options)


def distance_from_arrays(name, arrays, surface=None):
    """Rebuild a distance object of method ``name`` from its ``to_arrays()``; ``surface`` is
    the ``(V, F)`` it was computed for (unit frame)."""
    return DISTANCE_METHODS[name].from_arrays(arrays, surface=surface)
