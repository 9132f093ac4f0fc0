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

from .basis import evaluate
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


def extension_rows(deformer, rule, step=JACOBIAN_STEP):
    """Reduced RBF rows (k, r) float64 whose map is the outside rule.

    The extension ``T(q) + J(q) (p - q)`` is linear in the coefficients: its affine part is
    the affine part at ``p`` itself, and its RBF part has the row ``phi(q) + sum_i (p - q)_i
    d phi(q) / d x_i``, the derivatives by central differences of the rows (``step`` in the
    unit frame). Inside points have their own rows. So each point costs one row, whatever
    side of the surface it is on, and a frame one product (:func:`attachment_tracker`).
    """
    frame = deformer.frame
    Pn = frame.to_unit(rule.points)
    rows = np.empty((Pn.shape[0], deformer.rank))
    if rule.inside.any():
        rows[rule.inside] = deformer._exact_rows(Pn[rule.inside])
    if rule.anchors.shape[0]:
        Qn = frame.to_unit(rule.anchors)
        k = Qn.shape[0]
        R = deformer._exact_rows(np.vstack([Qn, jacobian_points(Qn, step)]))
        plus, minus = R[k:4 * k].reshape(3, k, -1), R[4 * k:].reshape(3, k, -1)
        offset = Pn[~rule.inside] - Qn
        rows[~rule.inside] = R[:k] + np.einsum("ikr,ki->kr", (plus - minus) / (2.0 * step), offset)
    return rows


def evaluate_anywhere(deformer, points, rule=None):
    """Posed positions (k, 3) of any points (k, 3) of the user's frame: the map inside the
    shape, the first-order extension from the nearest surface point outside it."""
    rule = outside_rule(deformer, points) if rule is None else rule
    rows = extension_rows(deformer, rule)
    return deformer.frame.from_unit(evaluate(deformer.frame.to_unit(rule.points), rows, deformer.X))


def attached_normals(deformer, points, normals, rule=None):
    """Normals (k, 3) of fixed points (k, 3) after the map, ``J^-T n`` normalised, with the
    Jacobian of the map inside the shape and of its extension (the Jacobian at the nearest
    surface point) outside."""
    from .objects import posed_normals

    rule = outside_rule(deformer, points) if rule is None else rule
    at = rule.points.copy()
    at[~rule.inside] = rule.anchors
    return posed_normals(deformer, at, normals)


def attachment_tracker(deformer, points, dtype=np.float64):
    """A callable giving the current positions (k, 3) of fixed points (k, 3) of the user's
    frame under the deformer's current map, inside or outside the shape: one row per point
    (:func:`extension_rows`), computed once, so each call is one product (the editor's
    per-frame path; ``dtype=float32`` halves its memory)."""
    rule = outside_rule(deformer, points)
    rows = extension_rows(deformer, rule).astype(dtype)
    Pn = deformer.frame.to_unit(rule.points)

    def positions():
        return deformer.frame.from_unit(evaluate(Pn, rows, deformer.X, exact=False))

    return positions
