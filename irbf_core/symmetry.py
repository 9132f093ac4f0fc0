"""Mirror symmetry of a shape: find its plane, map vertices to their mirror images, reflect
handle transforms.

A plane is ``(n_x, n_y, n_z, d)`` with ``|n| = 1``: the points x with ``n . x = d``. Its
reflection is the 4x4 matrix ``M`` with ``M @ M = I``; a handle moved by ``T`` has its mirror
image moved by ``M T M`` (a proper motion again: the two reflections cancel).
"""
from __future__ import annotations

import numpy as np

from .errors import IRBFError

#: Surface samples used to score and refine a plane.
SYMMETRY_SAMPLES = 3000
#: ICP iterations refining the best candidate plane.
ICP_ITERATIONS = 30


def mirror_plane(normal, offset=None, point=None):
    """A plane (4,) from a normal (3,) and either ``offset`` (``n . x = offset``) or a point."""
    n = np.asarray(normal, dtype=np.float64).reshape(3)
    length = np.linalg.norm(n)
    if not np.isfinite(length) or length < 1e-12:
        raise IRBFError("a symmetry plane needs a non-zero finite normal")
    n = n / length
    if point is not None:
        offset = float(n @ np.asarray(point, dtype=np.float64).reshape(3))
    offset = 0.0 if offset is None else float(offset) / length
    if not np.isfinite(offset):
        raise IRBFError("a symmetry plane needs a finite offset")
    return np.array([*n, offset])


def reflection(p):
    """The 4x4 reflection across plane ``p`` (4,)."""
    n, d = np.asarray(p[:3], dtype=np.float64), float(p[3])
    M = np.eye(4)
    M[:3, :3] -= 2.0 * np.outer(n, n)
    M[:3, 3] = 2.0 * d * n
    return M


def reflect_points(P, p):
    """Mirror images (k, 3) of points (k, 3) across plane ``p``."""
    P = np.asarray(P, dtype=np.float64)
    n, d = np.asarray(p[:3], dtype=np.float64), float(p[3])
    return P - 2.0 * (P @ n - d)[:, None] * n


def reflect_transform(T, p):
    """The transform (4, 4) of the mirror image of a handle moved by ``T``: ``M T M``."""
    M = reflection(p)
    return M @ np.asarray(T, dtype=np.float64) @ M


def surface_samples(V, F, count=SYMMETRY_SAMPLES, seed=0):
    """Area-uniform random points (count, 3) on the surface (seeded: the same every time)."""
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    if not area.sum() > 0:
        raise IRBFError("the surface has no area")
    rng = np.random.default_rng(seed)
    face = rng.choice(F.shape[0], size=count, p=area / area.sum())
    u, v = rng.random((2, count))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    return a[face] + u[:, None] * (b[face] - a[face]) + v[:, None] * (c[face] - a[face])


class ClosestPoints:
    """Closest points of a triangle surface (an AABB tree built once)."""

    def __init__(self, V, F):
        import igl

        self.V = np.ascontiguousarray(V, dtype=np.float64)
        self.F = np.ascontiguousarray(F, dtype=np.int64)
        self.tree = igl.AABB()
        self.tree.init(self.V, self.F)
        self.diagonal = float(np.linalg.norm(np.ptp(self.V, axis=0)))

    def __call__(self, points):
        """Distances (k,) and closest surface points (k, 3) of points (k, 3)."""
        sq, _, C = self.tree.squared_distance(self.V, self.F, np.ascontiguousarray(points, dtype=np.float64))
        return np.sqrt(np.maximum(sq, 0.0)), C


def symmetry_error(V, F, p, samples=None, closest=None):
    """Root mean square distance from the mirrored surface samples to the surface, over the
    bounding-box diagonal (0 for an exact symmetry)."""
    closest = closest or ClosestPoints(V, F)
    S = surface_samples(V, F) if samples is None else samples
    d, _ = closest(reflect_points(S, p))
    return float(np.sqrt(np.mean(d ** 2)) / closest.diagonal)


def _refine(closest, p, S, iterations):
    """ICP for a reflection: pair each sample with the surface point nearest its mirror image,
    then fit the plane that best swaps the pairs (normal along their differences, through their
    midpoints); the worst fifth of the pairs is left out each time."""
    for _ in range(iterations):
        _, Q = closest(reflect_points(S, p))
        diff = S - Q
        err = np.linalg.norm(diff - 2.0 * (S @ p[:3] - p[3])[:, None] * p[:3], axis=1)
        keep = err <= np.quantile(err, 0.8)
        D = diff[keep]
        n = np.linalg.eigh(D.T @ D)[1][:, -1]
        if n @ p[:3] < 0:
            n = -n
        d = float(np.mean(0.5 * (S[keep] + Q[keep]) @ n))
        new = np.array([*n, d])
        if np.allclose(new, p, atol=1e-10):
            return new
        p = new
    return p


def _polish(closest, p, S):
    """Minimise the mean squared distance of the mirrored samples to the surface over the
    plane's normal (two angles about it) and offset (Nelder-Mead from ``p``)."""
    from scipy.optimize import minimize

    n0 = p[:3]
    a = np.eye(3)[int(np.argmin(np.abs(n0)))]
    u = np.cross(n0, a)
    u /= np.linalg.norm(u)
    w = np.cross(n0, u)
    scale = closest.diagonal

    def plane_of(x):
        n = n0 + x[0] * u + x[1] * w
        n /= np.linalg.norm(n)
        return np.array([*n, p[3] + x[2] * scale])

    def cost(x):
        d, _ = closest(reflect_points(S, plane_of(x)))
        return float(np.mean(d ** 2)) / scale ** 2

    simplex = np.vstack([np.zeros(3), np.diag([0.02, 0.02, 0.005])])
    res = minimize(cost, np.zeros(3), method="Nelder-Mead",
                   options={"xatol": 1e-8, "fatol": 1e-16, "initial_simplex": simplex, "maxiter": 400})
    return plane_of(res.x) if res.fun <= cost(np.zeros(3)) else p


def detect_symmetry(V, F, samples=SYMMETRY_SAMPLES, iterations=ICP_ITERATIONS):
    """The shape's best mirror plane.

    Candidates are the three principal planes of the surface (area-weighted, through its
    centroid) and the three planes of the coordinate axes through it; each is scored by
    :func:`symmetry_error`, the two best are refined by ICP and then by minimising the mean
    squared distance of the mirrored samples to the surface, and the better one wins.

    Returns
    -------
    plane : (4,) float64 array
    error : float
        Its :func:`symmetry_error` (a fraction of the diagonal).
    """
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    S = surface_samples(V, F, samples)
    closest = ClosestPoints(V, F)
    center = S.mean(axis=0)
    axes = np.linalg.eigh(np.cov((S - center).T))[1].T
    candidates = [mirror_plane(n, point=center) for n in list(axes) + list(np.eye(3))]
    scored = sorted(candidates, key=lambda p: symmetry_error(V, F, p, S, closest))
    best = None
    for p in scored[:2]:
        p = _polish(closest, _refine(closest, p, S, iterations), S)
        e = symmetry_error(V, F, p, S, closest)
        if best is None or e < best[1]:
            best = (p, e)
    p = best[0]
    # A canonical sign: the normal's largest component positive.
    if p[int(np.argmax(np.abs(p[:3])))] < 0:
        p = -p
    return p, best[1]


def mirror_map(V, p):
    """For each vertex, the vertex nearest its mirror image (n,) int64, and that distance (n,)."""
    from scipy.spatial import cKDTree

    V = np.asarray(V, dtype=np.float64)
    d, index = cKDTree(V).query(reflect_points(V, p))
    return index.astype(np.int64), d


def mirror_region(vertices, mapping):
    """Vertex ids (sorted) of the mirror image of a region: the vertices whose mirror image
    (:func:`mirror_map`) falls on the region. On a mesh whose triangulation is not symmetric
    every vertex still decides for itself, so the image has about the region's size."""
    return np.flatnonzero(np.isin(np.asarray(mapping), np.asarray(vertices, dtype=np.int64)))
