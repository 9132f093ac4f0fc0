"""The unit frame: every computation runs on a copy of the shape centred at the origin with a
bounding-box diagonal of 1, so parameters such as ``h`` and the grid resolution mean the same
thing for a bunny in metres and a statue in millimetres. Results go back to the user's frame.

A flat shape (every vertex on one plane) gets a frame that also turns its plane onto z = 0
(:func:`irbf_core.flat.shape_frame`), so that the voxel grid, the spheres and their diameters
are symmetric about the plane.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class UnitFrame:
    """Similarity ``p_unit = (p - center) / scale``, or ``R (p - center) / scale`` with a
    rotation.

    Attributes
    ----------
    center : (3,) float64 array
        Bounding-box centre in the user's frame.
    scale : float
        Bounding-box diagonal in the user's frame.
    rotation : (3, 3) float64 array or None
        Rows: the unit frame's axes in the user's frame (None: the user's axes).
    """

    center: np.ndarray
    scale: float
    rotation: np.ndarray = None

    @staticmethod
    def of(V):
        """Frame of the bounding box of ``V`` (n, 3)."""
        V = np.asarray(V, dtype=np.float64)
        lo, hi = V.min(axis=0), V.max(axis=0)
        return UnitFrame(center=0.5 * (lo + hi), scale=float(np.linalg.norm(hi - lo)))

    def to_unit(self, P):
        """Points (n, 3) from the user's frame into the unit frame."""
        if self.rotation is not None:
            return ((np.asarray(P, dtype=np.float64) - self.center) @ self.rotation.T) / self.scale
        return (np.asarray(P, dtype=np.float64) - self.center) / self.scale

    def from_unit(self, P):
        """Points (n, 3) from the unit frame back to the user's frame."""
        if self.rotation is not None:
            return (np.asarray(P, dtype=np.float64) * self.scale) @ self.rotation + self.center
        return np.asarray(P, dtype=np.float64) * self.scale + self.center

    def linear_to_unit(self, M):
        """A 3x3 linear part (rotation, scale) of the user's frame, in the unit frame's axes."""
        M = np.asarray(M, dtype=np.float64)
        return M if self.rotation is None else self.rotation @ M @ self.rotation.T

    def coefficients_to_user(self, X):
        """Coefficients (K, 3) of a map into the unit frame as coefficients of the same map
        into the user's frame (``from_unit`` folded into them; the rows stay unit-frame)."""
        X = X * self.scale if self.rotation is None else (X @ self.rotation) * self.scale
        X[3] += self.center
        return X

    def transform_to_unit(self, T):
        """A 4x4 transform acting in the user's frame, expressed in the unit frame."""
        N = np.eye(4)
        Ninv = np.eye(4)
        if self.rotation is not None:
            N[:3, :3] = self.rotation / self.scale
            N[:3, 3] = -(self.rotation @ self.center) / self.scale
            Ninv[:3, :3] = self.rotation.T * self.scale
            Ninv[:3, 3] = self.center
            return N @ np.asarray(T, dtype=np.float64) @ Ninv
        N[:3, :3] /= self.scale
        N[:3, 3] = -self.center / self.scale
        Ninv[:3, :3] *= self.scale
        Ninv[:3, 3] = self.center
        return N @ np.asarray(T, dtype=np.float64) @ Ninv
