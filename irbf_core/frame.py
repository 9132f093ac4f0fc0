"""The unit frame: every computation runs on a copy of the shape centred at the origin with a
bounding-box diagonal of 1, so parameters such as ``h`` and the grid resolution mean the same
thing for a bunny in metres and a statue in millimetres. Results go back to the user's frame.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class UnitFrame:
    """Similarity ``p_unit = (p - center) / scale``.

    Attributes
    ----------
    center : (3,) float64 array
        Bounding-box centre in the user's frame.
    scale : float
        Bounding-box diagonal in the user's frame.
    """

    center: np.ndarray
    scale: float

    @staticmethod
    def of(V):
        """Frame of the bounding box of ``V`` (n, 3)."""
        V = np.asarray(V, dtype=np.float64)
        lo, hi = V.min(axis=0), V.max(axis=0)
        return UnitFrame(center=0.5 * (lo + hi), scale=float(np.linalg.norm(hi - lo)))

    def to_unit(self, P):
        """Points (n, 3) from the user's frame into the unit frame."""
        return (np.asarray(P, dtype=np.float64) - self.center) / self.scale

    def from_unit(self, P):
        """Points (n, 3) from the unit frame back to the user's frame."""
        return np.asarray(P, dtype=np.float64) * self.scale + self.center

    def transform_to_unit(self, T):
        """A 4x4 transform acting in the user's frame, expressed in the unit frame."""
        N = np.eye(4)
        N[:3, :3] /= self.scale
        N[:3, 3] = -self.center / self.scale
        Ninv = np.eye(4)
        Ninv[:3, :3] *= self.scale
        Ninv[:3, 3] = self.center
        return N @ np.asarray(T, dtype=np.float64) @ Ninv
