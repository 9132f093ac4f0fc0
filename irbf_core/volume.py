"""The interior of a shape as a voxel grid.

"Inside" comes from generalised winding numbers, so meshes with holes, several parts or the
wrong orientation still get a solid interior. A surface that encloses no volume (an open height
field such as the survey's bumpy plane) is given a thin shell instead.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage


@dataclass
class InteriorGrid:
    """Voxel grid over the shape's bounding box with the interior marked.

    Attributes
    ----------
    origin : (3,) float64 array
        Centre of voxel (0, 0, 0).
    spacing : float
        Edge length of a voxel.
    inside : (nx, ny, nz) bool array
        Voxels whose centre is inside the shape (or within the shell).
    depth : (nx, ny, nz) float64 array
        Distance from each inside voxel's centre to the nearest outside voxel centre (0 outside).
    is_shell : bool
        True when the shape enclosed no volume and ``inside`` is a thickened surface.
    shell_thickness : float
        Half-thickness of the shell (0 for solids).
    """

    origin: np.ndarray
    spacing: float
    inside: np.ndarray
    depth: np.ndarray
    is_shell: bool = False
    shell_thickness: float = 0.0

    @property
    def shape(self):
        return self.inside.shape

    def voxel_centers(self, ijk):
        """Positions (k, 3) of voxels with integer indices ``ijk`` (k, 3)."""
        return self.origin + self.spacing * np.asarray(ijk, dtype=np.float64)

    def inside_indices(self):
        """Integer indices (k, 3) of the inside voxels, in C order."""
        return np.argwhere(self.inside)

    def to_arrays(self, prefix="grid_"):
        """The grid as a dict of arrays (for the cache)."""
        return {prefix + "origin": self.origin, prefix + "spacing": np.array(self.spacing),
                prefix + "inside": self.inside, prefix + "depth": self.depth.astype(np.float32),
                prefix + "is_shell": np.array(self.is_shell),
                prefix + "shell_thickness": np.array(self.shell_thickness)}

    @staticmethod
    def from_arrays(arrays, prefix="grid_"):
        """Inverse of :meth:`to_arrays`."""
        return InteriorGrid(origin=np.asarray(arrays[prefix + "origin"], dtype=np.float64),
                            spacing=float(arrays[prefix + "spacing"]),
                            inside=np.asarray(arrays[prefix + "inside"], dtype=bool),
                            depth=np.asarray(arrays[prefix + "depth"], dtype=np.float64),
                            is_shell=bool(arrays[prefix + "is_shell"]),
                            shell_thickness=float(arrays[prefix + "shell_thickness"]))


def winding_number_inside(V, F, Q, threshold=0.5):
    """Whether points are inside a mesh, by generalised winding number.

    Parameters
    ----------
    V : (n, 3) float64 array
    F : (f, 3) int64 array
    Q : (q, 3) float64 array
        Query points.

    Returns
    -------
    (q,) bool array
        ``|w| > threshold``; the absolute value makes inverted meshes work too. A threshold
        above 0.5 also rejects points on the surface itself (where ``w`` is 1/2).
    """
    from .surface_queries import winding_numbers

    return np.abs(winding_numbers(V, F, Q)) > threshold


def winding_number_inside_along(V, F, A, B, ts, threshold=0.5):
    """Whether segments stay inside a mesh at sample points: ``(k,)`` bool, True where
    :func:`winding_number_inside` holds at ``A + t (B - A)`` for every ``t`` of ``ts``.

    The samples nearest the middle go first, and each is evaluated only for the segments that
    passed those before it: the answer is the same as testing every sample, for a fraction of
    the winding numbers where many segments leave the shape.

    Parameters
    ----------
    A, B : (k, 3) float64 arrays
        Segment ends.
    ts : sequence of float
        Sample positions along each segment, in [0, 1].
    threshold : float
        See :func:`winding_number_inside`.
    """
    A = np.asarray(A, dtype=np.float64).reshape(-1, 3)
    B = np.asarray(B, dtype=np.float64).reshape(-1, 3)
    ts = np.asarray(ts, dtype=np.float64).reshape(-1)
    alive = np.arange(A.shape[0])
    for t in ts[np.argsort(np.abs(ts - 0.5), kind="stable")]:
        if alive.size == 0:
            break
        Q = A[alive] + t * (B[alive] - A[alive])
        alive = alive[winding_number_inside(V, F, Q, threshold)]
    out = np.zeros(A.shape[0], dtype=bool)
    out[alive] = True
    return out


def unsigned_distance(V, F, Q, upper_bound=np.inf):
    """Distance (q,) from points Q (q, 3) to the surface (V, F); capped at ``upper_bound``."""
    from .surface_queries import nearest_points

    d2, _, _ = nearest_points(V, F, Q)
    return np.minimum(np.sqrt(d2), upper_bound)


def surface_area(V, F):
    """Total triangle area of (V, F) (libigl's ``doublearea``)."""
    import igl

    return 0.5 * float(igl.doublearea(np.ascontiguousarray(V, dtype=np.float64),
                                      np.ascontiguousarray(F, dtype=np.int64)).sum())


def voxelize_interior(V, F, resolution=64, shell_thickness=None, min_solid_ratio=0.5,
                      no_volume=False):
    """Mark the voxels inside a shape.

    Parameters
    ----------
    V : (n, 3) float64 array
        Vertices, ideally in the unit frame.
    F : (f, 3) int64 array
    resolution : int
        Voxels along the longest side of the bounding box.
    shell_thickness : float or None
        Half-thickness of the shell given to a surface without volume. ``None`` picks 1.5 voxels.
    min_solid_ratio : float
        The shape counts as having no volume when its inside voxel volume is below
        ``min_solid_ratio * area * spacing`` (a solid thinner than about one voxel everywhere).
    no_volume : bool
        The shape is known to enclose nothing (a flat shape, whose plane may run through a row
        of voxel centres, where the winding number is 1/2): a shell straight away.

    Returns
    -------
    InteriorGrid
    """
    V = np.asarray(V, dtype=np.float64)
    lo, hi = V.min(axis=0), V.max(axis=0)
    spacing = float((hi - lo).max()) / int(resolution)
    pad = 3
    shape = np.maximum(np.ceil((hi - lo) / spacing).astype(int), 1) + 2 * pad
    origin = lo - (shape * spacing - (hi - lo)) / 2 + 0.5 * spacing
    ijk = np.indices(shape).reshape(3, -1).T
    Q = origin + spacing * ijk
    if no_volume:
        inside = np.zeros(tuple(shape), dtype=bool)
    else:
        inside = winding_number_inside(V, F, Q).reshape(shape)

    thickness = 0.0
    is_shell = False
    solid_volume = inside.sum() * spacing ** 3
    if no_volume or solid_volume < min_solid_ratio * surface_area(V, F) * spacing:
        is_shell = True
        thickness = 1.5 * spacing if shell_thickness is None else float(shell_thickness)
        near = unsigned_distance(V, F, Q, upper_bound=2 * thickness).reshape(shape) < thickness
        inside |= near
    depth = ndimage.distance_transform_edt(inside) * spacing
    return InteriorGrid(origin=origin, spacing=spacing, inside=inside, depth=depth,
                        is_shell=is_shell, shell_thickness=thickness)


def vertex_normals(V, F):
    """Area-weighted unit vertex normals (n, 3); zero for a vertex in no (non-degenerate) face.

    Orientation follows the faces; it only has to be consistent within a part (the proxy
    transfer compares normals of nearby vertices).
    """
    import igl

    N = igl.per_vertex_normals(np.ascontiguousarray(V, dtype=np.float64),
                               np.ascontiguousarray(F, dtype=np.int64),
                               igl.PER_VERTEX_NORMALS_WEIGHTING_TYPE_AREA)
    return np.where(np.isfinite(N), N, 0.0)  # libigl leaves NaN where no face meets
