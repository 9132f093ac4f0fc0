"""Regions on the surface: geodesic discs, one-ring growth and shrinkage, whole parts."""
import numpy as np
import pytest

from irbf_core import IRBFError, creature, tuning_fork
from irbf_core.metrics import unique_edges
from irbf_core.regions import (SurfaceGraph, default_region_radius, geodesic_disc, grow_region,
                               part_at, shrink_region)


def grid(n=41, jitter=0.0):
    """A flat square [-1, 1]^2 of (n x n) vertices, triangulated, optionally jittered."""
    x = np.linspace(-1, 1, n)
    X, Y = np.meshgrid(x, x, indexing="ij")
    V = np.column_stack([X.ravel(), Y.ravel(), np.zeros(n * n)])
    if jitter:
        V[:, :2] += np.random.default_rng(0).uniform(-jitter, jitter, (n * n, 2)) * (x[1] - x[0])
    ids = np.arange(n * n).reshape(n, n)
    a, b, c, d = ids[:-1, :-1].ravel(), ids[1:, :-1].ravel(), ids[1:, 1:].ravel(), ids[:-1, 1:].ravel()
    F = np.vstack([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return V, F


@pytest.fixture(scope="module")
def creature_graph():
    V, F = creature()
    return V, F, SurfaceGraph(V, F)


@pytest.mark.parametrize("jitter", [0.0, 0.3])
def test_geodesic_distances_on_a_plane_are_euclidean_within_a_few_percent(jitter):
    V, F = grid(jitter=jitter)
    g = SurfaceGraph(V, F)
    center = np.array([0.013, -0.02, 0.0])
    nodes, d = g.distances_from_point(center, limit=0.8)
    exact = np.linalg.norm(g.P[nodes] - center, axis=1)
    assert np.all(d >= exact - 1e-12)  # a path on the surface is never shorter
    assert np.max((d - exact)[exact > 0.2] / exact[exact > 0.2]) < 0.05


def test_a_disc_is_round():
    V, F = grid(jitter=0.3)
    g = SurfaceGraph(V, F)
    center = np.zeros(3)
    ids = geodesic_disc(g, center, 0.5)
    r = np.linalg.norm(V - center, axis=1)
    assert np.all(r[ids] <= 0.5 + 1e-12)
    assert np.all(np.isin(np.flatnonzero(r <= 0.45), ids))  # everything well inside is in


def test_discs_cross_texture_seams():
    V, F = grid(n=21)
    # Split the mesh along x = 0: the right half gets its own copies of the seam's vertices.
    seam = np.flatnonzero(np.isclose(V[:, 0], 0.0))
    copies = np.arange(V.shape[0], V.shape[0] + seam.size)
    V2 = np.vstack([V, V[seam]])
    remap = np.arange(V.shape[0])
    remap[seam] = copies
    right = V[F].mean(axis=1)[:, 0] > 0
    F2 = F.copy()
    F2[right] = remap[F[right]]
    ids = geodesic_disc(SurfaceGraph(V2, F2), np.array([-0.2, 0.0, 0.0]), 0.5)
    assert np.any(V2[ids, 0] > 0.2)
    assert np.isin(copies, ids).sum() > 0 and np.isin(seam, ids).sum() == np.isin(copies, ids).sum()


def test_the_default_radius_gives_a_round_patch_on_coarse_and_fine_meshes(creature_graph):
    from conftest import capsule

    V, F, g = creature_graph
    right_prong = lambda V: V[:, 0] > 0.005  # noqa: E731 (the other prong is far on the surface)
    everywhere = lambda V: np.ones(V.shape[0], bool)  # noqa: E731
    cases = [(*tuning_fork(subdivisions=2), [0.125, 0.0, 1.0], 5, right_prong),  # thin triangles
             (*tuning_fork(subdivisions=3), [0.125, 0.0, 1.0], 7, right_prong),
             (*capsule(), [0.3, 0.0, 0.0], 7, everywhere),
             (V, F, [0.0, 0.0, 1.45], 30, everywhere)]                           # 14k vertices
    for V, F, point, least, reachable in cases:
        g = SurfaceGraph(V, F)
        point = V[np.argmin(np.linalg.norm(V - point, axis=1))]
        r = default_region_radius(g, point)
        ids = geodesic_disc(g, point, r)
        ring = np.unique(F[np.any(F == np.argmin(np.linalg.norm(V - point, axis=1)), axis=1)])
        if np.linalg.norm(V[ring] - point, axis=1).max() < 0.11 * g.diagonal():
            assert np.all(np.isin(ring, ids))  # the whole fan of triangles around the click
        assert ids.size >= least, (V.shape, ids.size)
        assert r <= 0.12 * g.diagonal()
        # round: no vertex beyond r, and every vertex within 0.7 r (on this part) is in
        d = np.linalg.norm(V - point, axis=1)
        assert d[ids].max() <= r + 1e-9
        near = np.flatnonzero((d <= 0.7 * r) & reachable(V))
        assert np.all(np.isin(near, ids)), (V.shape, np.mean(np.isin(near, ids)))


def test_grow_and_shrink_by_one_ring():
    V, F = tuning_fork(subdivisions=3)
    g = SurfaceGraph(V, F)
    region = geodesic_disc(g, V[100], 0.15)
    E = unique_edges(F)
    inside = np.zeros(V.shape[0], bool)
    inside[region] = True
    touching = np.zeros(V.shape[0], bool)
    touching[E[inside[E[:, 0]], 1]] = True
    touching[E[inside[E[:, 1]], 0]] = True
    assert np.array_equal(grow_region(g, region), np.flatnonzero(inside | touching))
    outside_nb = np.zeros(V.shape[0], bool)
    outside_nb[E[~inside[E[:, 0]], 1]] = True
    outside_nb[E[~inside[E[:, 1]], 0]] = True
    assert np.array_equal(shrink_region(g, region), np.flatnonzero(inside & ~outside_nb))
    assert shrink_region(g, [5]).size == 0


def nearest(V, p):
    return V[np.argmin(np.linalg.norm(V - np.asarray(p), axis=1))]


def test_a_click_on_a_foot_gives_the_whole_leg(creature_graph):
    V, F, g = creature_graph
    part = part_at(g, nearest(V, [0.8, 0.55, 0.0]))
    leg = (V[:, 0] > 0.6) & (V[:, 1] > 0.4) & (V[:, 2] < 0.3)  # the lower leg, foot included
    assert np.all(np.isin(np.flatnonzero(leg), part))
    P = V[part]
    assert P[:, 2].max() < 0.6  # not the body (its bottom is at z = 0.35, its top at 1.45)
    assert np.all(P[:, 0] > 0.3) and np.all(P[:, 1] > 0.2)  # no other leg
    # a click higher on the same leg gives the same part
    again = part_at(g, nearest(V, [0.66, 0.45, 0.4]))
    assert np.setxor1d(part, again).size < 0.05 * part.size


@pytest.mark.parametrize("click, inside, outside", [
    ([-1.6, 0.0, 1.5], lambda V: V[:, 0] < -1.2, lambda V: V[:, 0] > -0.9),       # tail
    ([1.45, 0.0, 1.98], lambda V: V[:, 0] > 1.3, lambda V: V[:, 0] < 0.6),        # head
])
def test_tail_and_head_in_one_click(creature_graph, click, inside, outside):
    V, F, g = creature_graph
    part = part_at(g, nearest(V, click))
    assert np.all(np.isin(np.flatnonzero(inside(V)), part))
    assert not np.any(np.isin(np.flatnonzero(outside(V)), part))


def test_a_click_on_the_body_is_refused(creature_graph):
    V, F, g = creature_graph
    with pytest.raises(IRBFError, match="limb"):
        part_at(g, nearest(V, [0.0, 0.0, 1.45]))
