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

    The function is evaluated at every fourth sample first, and at full resolution only in a
    band around the surface (``sdf`` is taken to grow about as fast as the distance).
    """
    from scipy import ndimage
    from skimage.measure import marching_cubes

    lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
    h = float((hi - lo).max()) / resolution
    shape = np.ceil((hi - lo) / h).astype(int) + 1
    axes = [lo[i] + h * np.arange(shape[i]) for i in range(3)]
    step = 4
    coarse_axes = [a[::step] for a in axes]
    coarse = np.asarray(sdf(np.stack(np.meshgrid(*coarse_axes, indexing="ij"), axis=-1)
                            .reshape(-1, 3))).reshape([a.size for a in coarse_axes])
    band = ndimage.binary_dilation(np.abs(coarse) < 2.0 * np.sqrt(3.0) * step * h)
    up = tuple(np.minimum(np.arange(n) // step, m - 1) for n, m in zip(shape, coarse.shape))
    values = coarse[np.ix_(*up)].astype(np.float64)
    near = band[np.ix_(*up)]
    ijk = np.argwhere(near)
    values[tuple(ijk.T)] = sdf(lo + h * ijk)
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


def _union_capsules(d, X, capsules, blend, reach):
    """``d`` (k,) smoothly united with capsules ``(a, b, r)`` (blend ``blend * r``), each
    evaluated only within ``reach`` plus its size of its segment's box: farther out it cannot
    change a value below ``reach`` (the band marching cubes needs)."""
    d = np.array(d, dtype=np.float64)
    for a, b, r in capsules:
        a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
        margin = r + blend * r + reach
        near = np.all((X >= np.minimum(a, b) - margin) & (X <= np.maximum(a, b) + margin), axis=1)
        if near.any():
            d[near] = _smooth_union(d[near], _capsule_sdf(X[near], a, b, r), blend * r)
    return d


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


def decimate(V, F, faces, closed=False):
    """(V, F) decimated to about ``faces`` triangles when it has more.

    Quadric-error simplification (fast-simplification) first: it keeps the shape about three
    times closer than libigl's shortest-edge collapse (measured on the armadillo at 2,000
    faces: 0.96% against 2.9% of the diagonal at most). Where it leaves an edge of more than
    two faces, or a hole in a closed surface when ``closed``, libigl's decimate instead.
    """
    import fast_simplification
    import igl

    from .topology import boundary_edge_count

    V = np.ascontiguousarray(V, dtype=np.float64)
    F = np.ascontiguousarray(F, dtype=np.int64)
    if F.shape[0] <= faces:
        return V, F
    U, G = fast_simplification.simplify(V, F, target_reduction=1.0 - float(faces) / F.shape[0])
    U, G = np.asarray(U, dtype=np.float64), np.asarray(G, dtype=np.int64)
    if G.shape[0] >= 4 and igl.is_edge_manifold(G)[0] and (not closed or boundary_edge_count(G) == 0):
        return U, G
    U, G = igl.decimate(V, F, int(faces))[:2]
    return np.asarray(U, dtype=np.float64), np.asarray(G, dtype=np.int64)


def _resolution(extent, feature):
    """Marching cubes samples along the longest side: three across the thinnest feature."""
    return int(np.clip(np.ceil(float(extent) / (feature / 1.5)), 64, 400))


def _band(points, feature, margin=1.0):
    """The width of :func:`implicit_mesh`'s band at the resolution :func:`_implicit_at_feature`
    picks for a shape spanning ``points`` (plus ``margin``)."""
    extent = float(np.ptp(points, axis=0).max()) + 2 * margin
    return 2.0 * np.sqrt(3.0) * 4 * extent / _resolution(extent, feature)


def _implicit_at_feature(sdf, lo, hi, feature, faces):
    """Marching cubes fine enough for the thinnest feature (``feature``: a radius; three
    samples across it), then decimated to about ``faces`` triangles."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    resolution = _resolution((hi - lo).max(), feature)
    return decimate(*implicit_mesh(sdf, lo, hi, resolution), faces)


def quadruped(seed=0, faces=20_000, leg_radius=None, tail_radius=None):
    """A four-legged animal with a tail, a neck and a head, and sometimes horns, drawn from
    ``seed``: legs and tail from thick to much thinner than the body (z up, +x forward).

    Shapes of the family differ in proportions, leg thickness and length, the tail's length and
    curl, and the head; they stand in for the quadrupeds a user brings. ``leg_radius`` and
    ``tail_radius`` (in the shape's units, where the body is about 2 long) override the drawn
    thickness. Returns (V, F).
    """
    rng = np.random.default_rng(seed)
    body = np.array([rng.uniform(0.8, 1.3), rng.uniform(0.35, 0.55), rng.uniform(0.3, 0.45)])
    height = rng.uniform(0.6, 1.2)          # leg length
    leg = rng.uniform(0.04, 0.12)           # leg radius
    leg = leg if leg_radius is None else float(leg_radius)
    center = np.array([0.0, 0.0, height + 0.6 * body[2]])
    spread = np.array([0.75 * body[0], 0.6 * body[1]])
    capsules = []
    for sx in (1, -1):
        for sy in (1, -1):
            top = center + [sx * spread[0], sy * spread[1], -0.3 * body[2]]
            knee = top + [sx * rng.uniform(-0.1, 0.15), sy * rng.uniform(0.0, 0.08), -0.55 * height]
            foot = np.array([knee[0] + sx * rng.uniform(-0.1, 0.1), knee[1], 0.0 + leg])
            r = leg * rng.uniform(0.9, 1.1)
            capsules += [(top, knee, 1.2 * r), (knee, foot, r)]
    tail_r = rng.uniform(0.025, 0.07)
    tail_r = tail_r if tail_radius is None else float(tail_radius)
    base = center + [-0.95 * body[0], 0, 0.2 * body[2]]
    curl = rng.uniform(-0.6, 0.6)
    previous = base
    for k in range(1, 4):
        direction = np.array([-np.cos(curl * k), 0.0, 0.3 + np.sin(curl * k)])
        nxt = previous + rng.uniform(0.2, 0.35) * direction / np.linalg.norm(direction)
        capsules.append((previous, nxt, tail_r * (1.0 - 0.15 * k)))
        previous = nxt
    neck_top = center + [body[0] * 1.05, 0, body[2] + rng.uniform(0.2, 0.5)]
    neck_r = rng.uniform(0.1, 0.2)
    capsules.append((center + [0.7 * body[0], 0, 0.3 * body[2]], neck_top, neck_r))
    head_r = rng.uniform(0.18, 0.3)
    head = neck_top + [0.6 * head_r, 0, 0.3 * head_r]
    snout = head + [rng.uniform(0.2, 0.4), 0, -0.1]
    capsules.append((head, snout, 0.55 * head_r))
    horns = []
    if rng.random() < 0.6:
        horn_r = rng.uniform(0.02, 0.05)
        for sy in (1, -1):
            a = head + [0.0, sy * 0.6 * head_r, 0.6 * head_r]
            b = a + [-rng.uniform(0.05, 0.2), sy * rng.uniform(0.05, 0.2), rng.uniform(0.15, 0.35)]
            horns.append((a, b, horn_r))
    thinnest = min(r for _, _, r in capsules + horns)
    reach = _band(np.array([p for a, b, r in capsules + horns for p in (a, b)]), thinnest)

    def sdf(X):
        d = np.linalg.norm((X - center) / body, axis=1) * body.min() - body.min()
        d = _union_capsules(d, X, capsules + horns, 0.6, reach)
        return _smooth_union(d, np.linalg.norm(X - head, axis=1) - head_r, 0.1)

    P = np.array([p for a, b, r in capsules + horns for p in (a, b)] + [center, head])
    lo, hi = P.min(axis=0) - 0.5, P.max(axis=0) + 0.5
    lo[2] = -0.1
    return _implicit_at_feature(sdf, lo, hi, thinnest, faces)


def _head(seed, faces, neck_bottom, lo):
    """The head of :func:`open_head` and :func:`closed_head` from ``seed``: the same draws,
    the neck's capsule starting at height ``neck_bottom``, meshed in the box from ``lo``."""
    rng = np.random.default_rng(seed)
    skull = np.array([rng.uniform(0.45, 0.6), rng.uniform(0.4, 0.5), rng.uniform(0.5, 0.65)])
    parts = [(np.array([0.0, 0.0, neck_bottom]), np.array([0.0, 0.0, -0.3]), rng.uniform(0.2, 0.3))]  # neck
    jaw = np.array([0.25, 0.0, -0.35])
    parts.append((jaw, jaw + [0.3, 0.0, -0.05], rng.uniform(0.15, 0.22)))
    parts.append((np.array([0.4, 0.0, 0.0]), np.array([0.62, 0.0, -0.08]), rng.uniform(0.05, 0.09)))  # nose
    ear_r = rng.uniform(0.03, 0.08)
    for sy in (1, -1):
        a = np.array([0.0, sy * 0.9 * skull[1], 0.1])
        parts.append((a, a + [-0.1, sy * rng.uniform(0.15, 0.3), rng.uniform(0.1, 0.3)], ear_r))
    if rng.random() < 0.5:
        a = np.array([0.1, 0.0, 0.9 * skull[2]])
        parts.append((a, a + [rng.uniform(-0.2, 0.2), 0.0, rng.uniform(0.3, 0.6)], rng.uniform(0.025, 0.05)))
    thinnest = min(r for _, _, r in parts)
    box = np.array([lo, [1.0, 1.0, 1.5]])
    reach = _band(box, thinnest)

    def sdf(X):
        d = np.linalg.norm(X / skull, axis=1) * skull.min() - skull.min()
        return _union_capsules(d, X, parts, 0.5, reach)

    return _implicit_at_feature(sdf, box[0], box[1], thinnest, 3 * faces)


def open_head(seed=0, faces=15_000):
    """A head on a neck cut open at the bottom (an open surface, like a scanned bust): a skull,
    a jaw, a nose, ears and sometimes a long thin feature (a horn or an antenna), from ``seed``.
    Returns (V, F) with a boundary loop where the neck is cut.
    """
    V, F = _head(seed, faces, -0.9, [-1.0, -1.0, -0.8])
    keep = V[F].min(axis=1)[:, 2] > -0.7  # cut the neck open
    F = F[keep]
    used = np.unique(F)
    remap = np.full(V.shape[0], -1)
    remap[used] = np.arange(used.size)
    return decimate(V[used], remap[F], faces)


def closed_head(seed=0, faces=15_000):
    """The head of :func:`open_head` with the same ``seed`` on a shorter neck with a rounded
    end: a closed surface, so that libigl's ARAP over tetrahedra can pose it beside IRBF."""
    return decimate(*_head(seed, faces, -0.6, [-1.0, -1.0, -1.0]), faces, closed=True)


#: The kinds of :func:`touching_parts`.
TOUCHING_KINDS = ("fork", "jaws", "fingers", "bridge")


def touching_parts(seed=0, kind=None, slot_voxels=None, subdivisions=4):
    """A shape made of parts that touch along slots thinner than a voxel of the default grid,
    drawn from ``seed``; for part isolation (when one part moves, the one across the slot
    stays).

    Kinds: ``fork`` (two prongs of different thickness and length on a base), ``jaws`` (two
    tapering jaws on a thick base), ``fingers`` (three fingers from a palm, two slots),
    ``bridge`` (two bars joined in the middle, touching along the rest). The profile lies in
    the xz-plane, is extruded along y, sometimes bent along its length, then turned by a
    random rotation (off the grid's axes).

    Parameters
    ----------
    seed : int
    kind : str or None
        One of :data:`TOUCHING_KINDS`; drawn from the seed when None.
    slot_voxels : float or None
        Slot width in voxels of the default 64-cell grid of the unrotated shape; drawn from
        [0.3, 2] when None (turning enlarges the box, so the grid's voxels grow a little).
    subdivisions : int

    Returns
    -------
    V : (n, 3) float64 array
    F : (f, 3) int64 array
    info : dict
        ``anchor``, ``moved``, ``other``: vertex ids of the joint (anchored), of the moved
        part's tip and of the other part's tip; ``lift``: the moved tip's translation (3,);
        ``kind``, ``slot``: the slot's width, ``slot_voxels``, ``bent``; ``profile``: (n, 3)
        each vertex in the profile's frame before the bend and turn (x across the parts, z
        along them); ``turn``: (3, 3) the rotation applied last (``V @ turn`` undoes it).
    """
    rng = np.random.default_rng(seed)
    kind = TOUCHING_KINDS[rng.integers(len(TOUCHING_KINDS))] if kind is None else kind
    if kind not in TOUCHING_KINDS:
        raise ValueError(f"unknown kind '{kind}' (use one of: {', '.join(TOUCHING_KINDS)})")
    slot_voxels = rng.uniform(0.3, 2.0) if slot_voxels is None else float(slot_voxels)
    height = 2.0
    slot = slot_voxels * height / 64.0
    depth = rng.uniform(0.2, 0.45)
    base = rng.uniform(0.2, 0.4)
    if kind in ("fork", "jaws"):
        a, b = rng.uniform(0.15, 0.35, size=2)            # the two parts' widths
        la = height - base
        lb = la * rng.uniform(0.7, 1.0)
        taper = rng.uniform(0.3, 0.7) if kind == "jaws" else 1.0
        x0 = -a - slot / 2
        poly = [(x0, 0.0), (slot / 2 + b, 0.0), (slot / 2 + b, base),
                (slot / 2 + b * (1 - (1 - taper)), base + lb), (slot / 2, base + lb),
                (slot / 2, base), (-slot / 2, base), (-slot / 2, base + la),
                (-slot / 2 - a * taper, base + la), (x0, base)]
        joint = lambda P: P[:, 2] < base  # noqa: E731
        moved = lambda P: (P[:, 0] < 0) & (P[:, 2] > base + la - 0.12)  # noqa: E731
        other = lambda P: (P[:, 0] > 0) & (P[:, 2] > base + lb - 0.12)  # noqa: E731
    elif kind == "fingers":
        widths = rng.uniform(0.12, 0.25, size=3)
        lengths = (height - base) * rng.uniform(0.65, 1.0, size=3)
        lengths[0] = height - base
        x = -(widths.sum() + 2 * slot) / 2
        xs = [x]
        for k in range(3):
            xs.append(xs[-1] + widths[k])
            if k < 2:
                xs.append(xs[-1] + slot)
        # xs: left, f0 right, f1 left, f1 right, f2 left, f2 right
        poly = [(xs[0], 0.0), (xs[5], 0.0), (xs[5], base + lengths[2]), (xs[4], base + lengths[2]),
                (xs[4], base), (xs[3], base), (xs[3], base + lengths[1]), (xs[2], base + lengths[1]),
                (xs[2], base), (xs[1], base), (xs[1], base + lengths[0]), (xs[0], base + lengths[0])]
        f0, f1 = (xs[0], xs[1]), (xs[2], xs[3])
        joint = lambda P: P[:, 2] < base  # noqa: E731
        moved = lambda P: (P[:, 0] < f0[1] + 1e-9) & (P[:, 2] > base + lengths[0] - 0.12)  # noqa: E731
        other = lambda P: (P[:, 0] > f1[0] - 1e-9) & (P[:, 0] < f1[1] + 1e-9) & (  # noqa: E731
            P[:, 2] > base + lengths[1] - 0.12)
    else:  # bridge: two bars, joined by a bridge across the slot in the middle
        a, b = rng.uniform(0.15, 0.3, size=2)
        bridge = rng.uniform(0.2, 0.4)
        mid = height / 2
        lo, hi = mid - bridge / 2, mid + bridge / 2
        poly = [(-slot / 2 - a, 0.0), (-slot / 2, 0.0), (-slot / 2, lo), (slot / 2, lo),
                (slot / 2, 0.0), (slot / 2 + b, 0.0), (slot / 2 + b, height), (slot / 2, height),
                (slot / 2, hi), (-slot / 2, hi), (-slot / 2, height), (-slot / 2 - a, height)]
        joint = lambda P: np.abs(P[:, 2] - mid) < bridge / 2  # noqa: E731
        moved = lambda P: (P[:, 0] < 0) & (P[:, 2] > height - 0.12)  # noqa: E731
        other = lambda P: (P[:, 0] > 0) & (P[:, 2] > height - 0.12)  # noqa: E731
    V, F = extrude_polygon(np.array(poly), depth, subdivisions)
    P = V.copy()  # the profile's coordinates pick the regions, before any bend or turn
    bent = bool(rng.random() < 0.5)
    if bent:
        # Bend along the length (z) in the profile's plane: a circular arc of the angle drawn.
        angle = rng.uniform(0.4, 1.2) * rng.choice([-1.0, 1.0])
        radius = height / angle
        theta = V[:, 2] / radius
        r = radius - V[:, 0]
        V = np.column_stack([radius - r * np.cos(theta), V[:, 1], r * np.sin(theta)])
    from scipy.spatial.transform import Rotation

    R = Rotation.random(random_state=int(seed) + 7919).as_matrix()
    V = V @ R.T
    lift_dir = R @ np.array([0.0, 1.0, 0.0])  # out of the profile's plane
    info = {"kind": kind, "slot": slot, "slot_voxels": slot_voxels, "bent": bent,
            "anchor": np.flatnonzero(joint(P)), "moved": np.flatnonzero(moved(P)),
            "other": np.flatnonzero(other(P)), "lift": 0.3 * lift_dir, "profile": P,
            "turn": R}
    return np.asarray(V, dtype=np.float64), F, info
