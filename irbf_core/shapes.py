"""Shapes the project makes itself: test solids with known interior distances and the demo
meshes in ``assets/``.

* :func:`extrude_polygon` gives exact prisms (a U, a tuning fork whose prongs nearly touch).
* :func:`implicit_mesh` turns a signed distance function into a watertight mesh by marching
  cubes (the organic demo creature).
"""
from __future__ import annotations

import numpy as np


def _triangulate_polygon(P):
    """Ear-clipping triangulation of a simple counter-clockwise polygon P (n, 2)."""
    P = np.asarray(P, dtype=np.float64)
    idx = list(range(P.shape[0]))
    tris = []

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    guard = 0
    while len(idx) > 3 and guard < 10000:
        guard += 1
        for k in range(len(idx)):
            i, j, l = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            if cross(P[i], P[j], P[l]) <= 1e-14:
                continue  # reflex or flat corner
            inside = False
            for o in idx:
                if o in (i, j, l):
                    continue
                if (cross(P[i], P[j], P[o]) >= 0 and cross(P[j], P[l], P[o]) >= 0
                        and cross(P[l], P[i], P[o]) >= 0):
                    inside = True
                    break
            if not inside:
                tris.append((i, j, l))
                idx.pop(k)
                break
    tris.append(tuple(idx))
    return np.array(tris, dtype=np.int64)


def extrude_polygon(polygon, depth, subdivisions=3):
    """Closed prism: a simple polygon in the xz-plane extruded along y from 0 to ``depth``.

    Parameters
    ----------
    polygon : (n, 2) array
        Counter-clockwise (x, z) corners.
    depth : float
    subdivisions : int
        Midpoint subdivisions (each multiplies the faces by 4, the shape stays exact), so that
        the surface has enough vertices to sample IRBF centres from.

    Returns
    -------
    V : (nv, 3) float64 array
    F : (nf, 3) int64 array
        Outward oriented.
    """
    import igl

    P = np.asarray(polygon, dtype=np.float64)
    n = P.shape[0]
    cap = _triangulate_polygon(P)
    V = np.vstack([np.column_stack([P[:, 0], np.zeros(n), P[:, 1]]),
                   np.column_stack([P[:, 0], np.full(n, float(depth)), P[:, 1]])])
    # Polygon counter-clockwise in (x, z) looks clockwise from -y: front cap (y=0) as is
    # faces -y; back cap reversed.
    faces = [cap, cap[:, ::-1] + n]
    for i in range(n):
        j = (i + 1) % n
        faces.append(np.array([[i, i + n, j], [j, i + n, j + n]]))
    F = np.vstack(faces)
    # Orient outward: a positive signed volume.
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    if np.einsum("ij,ij->i", a, np.cross(b, c)).sum() < 0:
        F = F[:, ::-1]
    for _ in range(int(subdivisions)):
        V, F = igl.upsample(V, F)
    return np.asarray(V, dtype=np.float64), np.asarray(F, dtype=np.int64)


def u_polygon(width=1.0, height=1.2, prong=0.3, base=0.3):
    """Corners of a U: two prongs of thickness ``prong`` on a base of thickness ``base``; the
    gap between the prongs is ``width - 2 prong``."""
    a = width / 2.0
    return np.array([[-a, 0.0], [a, 0.0], [a, height], [a - prong, height], [a - prong, base],
                     [-a + prong, base], [-a + prong, height], [-a, height]])


def u_shape(width=1.0, height=1.2, prong=0.3, base=0.3, depth=0.3, subdivisions=3):
    """A U-shaped prism (V, F); see :func:`u_polygon`."""
    return extrude_polygon(u_polygon(width, height, prong, base), depth, subdivisions)


def u_tip_path_length(width=1.0, height=1.2, prong=0.3, base=0.3):
    """Interior distance between the centres of the two prong tops (on the top faces, mid
    thickness and mid depth): down one prong to the inner corner, across, up the other."""
    a = width / 2.0
    tip = np.array([-a + prong / 2.0, height])
    corner = np.array([-a + prong, base])
    return 2.0 * float(np.linalg.norm(tip - corner)) + (width - 2.0 * prong)


def implicit_mesh(sdf, lo, hi, resolution=96):
    """Watertight mesh (V, F) of ``{x : sdf(x) < 0}`` by marching cubes.

    Parameters
    ----------
    sdf : callable
        ``sdf(points (k, 3)) -> (k,)``, negative inside.
    lo, hi : (3,) array_like
        Box to sample; must contain the shape with a margin.
    resolution : int
        Samples along the longest side.
    """
    from skimage.measure import marching_cubes

    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    h = float((hi - lo).max()) / resolution
    shape = np.ceil((hi - lo) / h).astype(int) + 1
    axes = [lo[i] + h * np.arange(shape[i]) for i in range(3)]
    X = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    values = np.asarray(sdf(X)).reshape(shape)
    V, F, _, _ = marching_cubes(values, 0.0, spacing=(h, h, h))
    V = V + lo
    F = F[:, ::-1].astype(np.int64)  # outward
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    if np.einsum("ij,ij->i", a, np.cross(b, c)).sum() < 0:
        F = F[:, ::-1]
    return np.asarray(V, dtype=np.float64), np.ascontiguousarray(F)


def _capsule_sdf(X, a, b, r):
    ab = b - a
    t = np.clip(((X - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(X - (a + t[:, None] * ab), axis=1) - r


def _smooth_union(d1, d2, k):
    h = np.clip(0.5 + 0.5 * (d2 - d1) / k, 0.0, 1.0)
    return d2 * (1 - h) + d1 * h - k * h * (1 - h)


def creature(resolution=110):
    """The demo: a round body with four bendable limbs, a tail and a head (z up)."""
    def sdf(X):
        d = np.linalg.norm((X - [0, 0, 0.9]) / [1.0, 0.7, 0.55], axis=1) * 0.55 - 0.55
        parts = [
            ([0.55, 0.35, 0.7], [0.8, 0.55, 0.0], 0.16),    # legs
            ([-0.55, 0.35, 0.7], [-0.8, 0.55, 0.0], 0.16),
            ([0.55, -0.35, 0.7], [0.8, -0.55, 0.0], 0.16),
            ([-0.55, -0.35, 0.7], [-0.8, -0.55, 0.0], 0.16),
            ([-0.85, 0.0, 1.0], [-1.6, 0.0, 1.5], 0.11),     # tail
            ([0.9, 0.0, 1.15], [1.35, 0.0, 1.55], 0.22),     # neck and head
        ]
        for a, b, r in parts:
            d = _smooth_union(d, _capsule_sdf(X, np.array(a), np.array(b), r), 0.15)
        head = np.linalg.norm(X - [1.45, 0.0, 1.65], axis=1) - 0.33
        return _smooth_union(d, head, 0.12)

    return implicit_mesh(sdf, [-1.9, -1.0, -0.3], [2.0, 1.0, 2.2], resolution)


def tuning_fork(gap=0.02, subdivisions=3):
    """Two long prongs whose facing sides are ``gap`` apart, joined at the bottom: parts that
    nearly touch (the demo of why interior distances matter)."""
    prong = 0.25
    return u_shape(width=2 * prong + gap, height=1.6, prong=prong, base=0.25, depth=0.25,
                   subdivisions=subdivisions)
