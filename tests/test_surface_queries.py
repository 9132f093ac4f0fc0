"""Surface queries: the same answers as libigl's one-shot functions, trees shared in a block."""
from contextlib import nullcontext

import igl
import numpy as np
import pytest
from conftest import capsule

from irbf_core.surface_queries import (first_hits, lattice_winding_numbers, nearest_points,
                                       shared_trees, shared_winding_lattice, surface_trees,
                                       winding_lattice_precompute, winding_numbers)


@pytest.fixture(scope="module")
def surface():
    V, F = capsule(count=(16, 16))
    rng = np.random.default_rng(5)
    lo, hi = V.min(axis=0) - 0.2, V.max(axis=0) + 0.2
    Q = lo + rng.random((3000, 3)) * (hi - lo)
    return np.ascontiguousarray(V, dtype=np.float64), np.ascontiguousarray(F, dtype=np.int64), Q


def brute_first_hits(V, F, origins, directions):
    """First hits of rays on every triangle (Moller-Trumbore in float64, no tolerance but
    exact parallels): the reference for :func:`first_hits`."""
    v0, e1, e2 = V[F[:, 0]], V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]]
    face = np.full(origins.shape[0], -1)
    t = np.full(origins.shape[0], np.nan)
    for k, (o, d) in enumerate(zip(origins, directions)):
        p = np.cross(d, e2)
        det = np.einsum("ij,ij->i", e1, p)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = o - v0
            u = np.einsum("ij,ij->i", s, p) / det
            q = np.cross(s, e1)
            v = (q @ d) / det
            tt = np.einsum("ij,ij->i", e2, q) / det
        hit = (det != 0) & (u >= 0) & (v >= 0) & (u + v <= 1) & (tt >= 0)
        if hit.any():
            j = np.flatnonzero(hit)[np.argmin(tt[hit])]
            face[k], t[k] = j, tt[j]
    return face, t


def test_answers_equal_libigl_in_and_out_of_a_block(surface):
    V, F, Q = surface
    expected_w = igl.fast_winding_number(V, F, Q)
    expected_d2, expected_face, expected_q = igl.point_mesh_squared_distance(Q, V, F)
    for shared in (False, True):
        with shared_trees() if shared else nullcontext():
            assert np.array_equal(winding_numbers(V, F, Q), expected_w)
            d2, face, q = nearest_points(V, F, Q)
            assert np.array_equal(d2, expected_d2) and np.array_equal(q, expected_q)
            assert np.array_equal(face, expected_face)
    # inside and outside the shape by winding number, as the capsule is
    assert np.all(np.abs(winding_numbers(V, F, np.zeros((1, 3)))) > 0.99)
    assert np.all(np.abs(winding_numbers(V, F, [[0.0, 0.0, 10.0]])) < 0.01)


@pytest.mark.parametrize("scale, reach", [(1.0, 1.0), (1e-3, 0.05)])
def test_first_hits_are_every_triangle_a_ray_crosses_first(surface, scale, reach):
    """Long rays on the capsule, and rays a twentieth of a triangle long on the capsule made a
    thousand times smaller (libigl's parallel-ray guard is absolute: alone, it lets such rays
    through the surface); both in and out of a block."""
    V, F, _ = surface
    V = V * scale
    edge = np.median(np.linalg.norm(V[F[:, 1]] - V[F[:, 0]], axis=1))
    rng = np.random.default_rng(11)
    # from points on the surface, nudged either way along random directions: each ray either
    # crosses the surface within its length or not
    bary = rng.dirichlet(np.ones(3), size=2000)
    faces = rng.integers(len(F), size=2000)
    on = np.einsum("ki,kij->kj", bary, V[F[faces]])
    D = rng.normal(size=(2000, 3)) * reach * edge
    D *= (reach * edge / np.linalg.norm(D, axis=1))[:, None]
    O = on - rng.uniform(0.1, 0.9, size=(2000, 1)) * D
    expected_face, expected_t = brute_first_hits(V, F, O, D)
    assert np.mean((expected_face >= 0) & (expected_t <= 1.0)) > 0.9  # the rays do cross
    for shared in (False, True):
        with shared_trees() if shared else nullcontext():
            face, t = first_hits(V, F, O, D)
            assert np.array_equal(face >= 0, expected_face >= 0)
            same = face == expected_face
            # a ray through a shared edge may name either triangle, at the same t
            assert np.mean(same) > 0.99
            np.testing.assert_allclose(t[face >= 0], expected_t[face >= 0], rtol=1e-6,
                                       atol=1e-9 * scale)
    face, t = first_hits(V, F, O[:3], np.zeros((3, 3)))
    assert np.all(face == -1) and np.all(np.isnan(t))


def test_trees_are_built_once_per_surface_inside_a_block_only(surface):
    V, F, _ = surface
    assert surface_trees(V, F) is not surface_trees(V, F)  # outside: nothing kept
    with shared_trees():
        trees = surface_trees(V, F)
        assert surface_trees(V.copy(), F.copy()) is trees  # same values, same trees
        with shared_trees():  # a nested block shares the outer one
            assert surface_trees(V, F) is trees
        moved = V.copy()
        moved[0, 0] += 1e-9
        assert surface_trees(moved, F) is not trees
    assert surface_trees(V, F) is not trees  # released when the block ends


def test_empty_queries_give_empty_answers(surface):
    V, F, _ = surface
    empty = np.zeros((0, 3))
    assert winding_numbers(V, F, empty).shape == (0,)
    d2, face, q = nearest_points(V, F, empty)
    assert d2.shape == (0,) and face.shape == (0,) and q.shape == (0, 3)
    hit, t = first_hits(V, F, empty, empty)
    assert hit.shape == (0,) and t.shape == (0,)


def test_lattice_winding_numbers_equal_the_computed_ones(surface):
    V, F, Q = surface
    # Points along chords between vertices, as MVC's visibility asks, and the box's points.
    rng = np.random.default_rng(2)
    I, J = rng.integers(0, V.shape[0], (2, 4000))
    P = np.vstack([V[I] + rng.random((4000, 1)) * (V[J] - V[I]), Q])
    lattice = winding_lattice_precompute(V, F, resolution=24)
    w = winding_numbers(V, F, P)
    got = lattice_winding_numbers(lattice, V, F, P)
    # Off a closed surface the winding number is 0 or 1: a node's value stands for its ball.
    assert np.abs(got - w).max() < 1e-2  # libigl's fast winding numbers: about 2e-3 off 0 or 1
    assert np.array_equal(got > 0.4, w > 0.4)
    # The shortcut is taken (a point near a node with clearance takes the node's value) ...
    ijk = np.clip(np.rint((P - lattice.origin) / lattice.spacing).astype(int), 0,
                  np.array(lattice.winding.shape) - 1)
    node = lattice.origin + lattice.spacing * ijk
    near = np.linalg.norm(P - node, axis=1) < 0.999 * lattice.clearance[tuple(ijk.T)]
    assert near.mean() > 0.5
    assert np.array_equal(got[near], lattice.winding[tuple(ijk[near].T)])
    # ... and the clearances are the distances to the surface.
    d2, _, _ = nearest_points(V, F, node[:50])
    assert np.allclose(lattice.clearance[tuple(ijk[:50].T)], np.sqrt(d2))


def test_lattice_winding_numbers_hold_for_nested_parts():
    # Two spheres, one inside the other and oriented alike: the winding number is 2 inside
    # both, 1 between them, 0 outside, and the lattice's answers agree everywhere.
    import trimesh

    m = trimesh.creation.icosphere(subdivisions=3)
    V0, F0 = np.asarray(m.vertices), np.asarray(m.faces)
    V = np.vstack([V0, 0.5 * V0])
    F = np.vstack([F0, F0 + V0.shape[0]])
    rng = np.random.default_rng(3)
    Q = rng.uniform(-1.2, 1.2, (6000, 3))
    lattice = winding_lattice_precompute(V, F, resolution=20)
    got, w = lattice_winding_numbers(lattice, V, F, Q), winding_numbers(V, F, Q)
    r = np.linalg.norm(Q, axis=1)
    assert np.allclose(got[r < 0.45], 2, atol=0.05) and np.allclose(got[(r > 0.55) & (r < 0.95)], 1, atol=0.05)
    assert np.abs(got - w).max() < 1e-2


def test_a_lattice_is_built_once_per_block(surface):
    V, F, _ = surface
    with shared_trees():
        first = shared_winding_lattice(V, F, 16)
        assert shared_winding_lattice(V.copy(), F.copy(), 16) is first
    assert shared_winding_lattice(V, F, 16) is not first
    assert np.array_equal(shared_winding_lattice(V, F, 16).winding, first.winding)
