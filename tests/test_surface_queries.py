"""Surface queries: the same answers as libigl's one-shot functions, trees shared in a block."""
from contextlib import nullcontext

import igl
import numpy as np
import pytest
from conftest import capsule

from irbf_core.surface_queries import (first_hits, nearest_points, shared_trees, surface_trees,
                                       winding_numbers)


@pytest.fixture(scope="module")
def surface():
    V, F = capsule(count=(16, 16))
    rng = np.random.default_rng(5)
    lo, hi = V.min(axis=0) - 0.2, V.max(axis=0) + 0.2
    Q = lo + rng.random((3000, 3)) * (hi - lo)
    return np.ascontiguousarray(V, dtype=np.float64), np.ascontiguousarray(F, dtype=np.int64), Q


def test_answers_equal_libigl_in_and_out_of_a_block(surface):
    V, F, Q = surface
    D = np.roll(Q, 7, axis=0) - Q
    expected_w = igl.fast_winding_number(V, F, Q)
    expected_d2, expected_face, expected_q = igl.point_mesh_squared_distance(Q, V, F)
    tree = igl.AABB()
    tree.init(V, F)
    expected_hit, expected_t, _ = tree.intersect_ray_first(V, F, Q, D)
    for shared in (False, True):
        with shared_trees() if shared else nullcontext():
            assert np.array_equal(winding_numbers(V, F, Q), expected_w)
            d2, face, q = nearest_points(V, F, Q)
            assert np.array_equal(d2, expected_d2) and np.array_equal(q, expected_q)
            assert np.array_equal(face, expected_face)
            hit, t = first_hits(V, F, Q, D)
            assert np.array_equal(hit, expected_hit)
            assert np.array_equal(t[hit >= 0], expected_t[expected_hit >= 0])
    # inside and outside the shape by winding number, as the capsule is
    assert np.all(np.abs(winding_numbers(V, F, np.zeros((1, 3)))) > 0.99)
    assert np.all(np.abs(winding_numbers(V, F, [[0.0, 0.0, 10.0]])) < 0.01)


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
