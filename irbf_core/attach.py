"""Attached objects: other meshes or clouds (eyes, clothes, a high-resolution copy) that ride
along with the shape, moved by the same map.

The map ``T(p) = beta(p) @ X`` is defined inside the shape. A point outside it takes the map of
its nearest inside point: with ``q`` the nearest point of the support surface and ``J`` the
map's Jacobian there, ``p -> T(q) + J(q) (p - q)``, the first-order extension of the map from
``q``. It equals ``T`` on the surface, so an object that crosses the surface is not torn, and
a rigid motion of the shape moves outside points rigidly too.

"Inside" is the support surface's inside (winding number above 1/2), or for a shape without
volume (a shell around an open or flat surface) the shell.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .proxy import JACOBIAN_STEP, jacobian_points
from .volume import unsigned_distance, winding_number_inside


def nearest_surface_points(V, F, P):
    """Nearest points (k, 3) of the surface (V, F) to points ``P`` (k, 3), and their
    distances (k,)."""
    import igl

    sq, _, C = igl.point_mesh_squared_distance(np.ascontiguousarray(P, dtype=np.float64),
                                               np.ascontiguousarray(V, dtype=np.float64),
                                               np.ascontiguousarray(F, dtype=np.int64))
    return np.asarray(C, dtype=np.float64), np.sqrt(np.maximum(sq, 0.0))


def inside_shape(deformer, points):
    """Whether points (k, 3) of the user's frame are inside the deformer's shape (k,) bool:
    inside its support surface, or within the shell of a shape without volume."""
    pre = deformer.pre
    P = deformer.frame.to_unit(np.asarray(points, dtype=np.float64).reshape(-1, 3))
    V, F = pre.surface
    if pre.grid.is_shell:
        return unsigned_distance(V, F, P, upper_bound=2 * pre.grid.shell_thickness) \
            <= pre.grid.shell_thickness
    return winding_number_inside(V, F, P)


@dataclass
class OutsideRule:
    """Where the map of each of ``k`` fixed points comes from.

    Attributes
    ----------
    points : (k, 3) float64 array
        The points, user's frame.
    inside : (k,) bool array
    anchors : (k_out, 3) float64 array
        For the outside points, in order: their nearest point of the support surface.
    """

    points: np.ndarray
    inside: np.ndarray
    anchors: np.ndarray

    def queries(self, step):
        """Every point whose image the rule needs (user's frame): the inside points, the
        anchors, then the anchors' six central-difference neighbours (:func:`jacobian_points`)."""
        return np.vstack([self.points[self.inside], self.anchors,
                          jacobian_points(self.anchors, step)])

    def combine(self, images, step):
        """Positions (k, 3) from the images of :meth:`queries` (same order)."""
        k_in = int(self.inside.sum())
        k_out = self.anchors.shape[0]
        out = np.empty_like(self.points)
        out[self.inside] = images[:k_in]
        if k_out:
            at = images[k_in:k_in + k_out]
            moved = images[k_in + k_out:]
            plus = moved[:3 * k_out].reshape(3, k_out, 3)
            minus = moved[3 * k_out:].reshape(3, k_out, 3)
            J = np.transpose((plus - minus) / (2.0 * step), (1, 2, 0))  # (k_out, 3, 3)
            offset = self.points[~self.inside] - self.anchors
            out[~self.inside] = at + np.einsum("kij,kj->ki", J, offset)
        return out


def outside_rule(deformer, points):
    """The :class:`OutsideRule` of points (k, 3) of the user's frame."""
    P = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    inside = inside_shape(deformer, P)
    anchors = np.zeros((0, 3))
    if not inside.all():
        V, F = deformer.pre.surface
        frame = deformer.frame
        C, _ = nearest_surface_points(V, F, frame.to_unit(P[~inside]))
        anchors = frame.from_unit(C)
    return OutsideRule(P, inside, anchors)


def evaluate_anywhere(deformer, points):
    """Posed positions (k, 3) of any points (k, 3) of the user's frame: the map inside the
    shape, the first-order extension from the nearest surface point outside it."""
    rule = outside_rule(deformer, points)
    step = JACOBIAN_STEP * deformer.frame.scale
    return rule.combine(deformer.evaluate(rule.queries(step)), step)


def attached_normals(deformer, points, normals, rule=None):
    """Normals (k, 3) of fixed points (k, 3) after the map, ``J^-T n`` normalised, with the
    Jacobian of the map inside the shape and of its extension (the Jacobian at the nearest
    surface point) outside."""
    from .objects import posed_normals

    rule = outside_rule(deformer, points) if rule is None else rule
    at = rule.points.copy()
    at[~rule.inside] = rule.anchors
    return posed_normals(deformer, at, normals)


def attachment_tracker(deformer, points):
    """A callable giving the current positions (k, 3) of fixed points (k, 3) of the user's
    frame under the deformer's current map, inside or outside the shape; the basis rows are
    computed once, so each call is one product (the editor's per-frame path)."""
    rule = outside_rule(deformer, points)
    step = JACOBIAN_STEP * deformer.frame.scale
    images = deformer.point_tracker(rule.queries(step))

    def positions():
        return rule.combine(images(), step)

    return positions
