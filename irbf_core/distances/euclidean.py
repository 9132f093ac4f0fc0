"""Euclidean distance: the baseline, blind to the shape's interior."""
from __future__ import annotations

import numpy as np


def pairwise_distances(P, C):
    """Euclidean distances (n, m) between the rows of P (n, k) and of C (m, k).

    ``|p|^2 - 2 p.c + |c|^2`` with one matrix product: several times faster than cdist here.
    """
    P = np.asarray(P, dtype=np.float64)
    C = np.asarray(C, dtype=np.float64)
    d2 = (np.einsum("ij,ij->i", P, P)[:, None] - 2.0 * P @ C.T
          + np.einsum("ij,ij->i", C, C)[None, :])
    return np.sqrt(np.maximum(d2, 0.0))


class EuclideanDistance:
    """``d(p, c) = ||p - c||``.

    Parameters
    ----------
    V, F, grid, progress, spheres
        Unused; accepted so every method has the same constructor.
    centers : (m, 3) float64 array
    """

    name = "euclidean"

    def __init__(self, V, F, centers, grid=None, progress=None, spheres=None):
        self.centers = np.asarray(centers, dtype=np.float64)

    def __call__(self, points, detour_at=None):
        """Distances (n, m) from every centre to ``points`` (n, 3); ``detour_at`` is unused
        (there is no detour)."""
        return pairwise_distances(points, self.centers)

    def to_arrays(self):
        """The distance as a dict of arrays (for the cache)."""
        return {"centers": self.centers}

    @classmethod
    def from_arrays(cls, arrays, surface=None):
        """Inverse of :meth:`to_arrays`."""
        return cls(None, None, arrays["centers"])
