"""Attached objects ride along: the map inside the shape, its first-order extension outside."""
import numpy as np
import pytest
from conftest import capsule, end_handles

from irbf_core import Deformer, Handle, IRBFParams
from irbf_core.attach import (attached_normals, attachment_tracker, evaluate_anywhere,
                              inside_shape, outside_rule)


@pytest.fixture(scope="module")
def bent():
    V, F = capsule()
    d = Deformer(V, F, IRBFParams(n_centers=60, grid_resolution=40))
    bottom, top = end_handles(V)
    T = np.eye(4)
    c, s = np.cos(0.7), np.sin(0.7)
    T[:3, :3] = [[c, 0, s], [0, 1, 0], [-s, 0, c]]
    T[:3, 3] = [0.5, 0.0, 0.1]
    d.set_handles([Handle(bottom), Handle(top, T)])
    d.solve(50)
    return d, V, F


def inner_points(count=400, seed=0):
    """Points inside the capsule of radius 0.3 from z = -1 to 1 (an eye, a bone)."""
    rng = np.random.default_rng(seed)
    r = 0.25 * np.sqrt(rng.random(count))
    a = rng.random(count) * 2 * np.pi
    return np.column_stack([r * np.cos(a), r * np.sin(a), rng.uniform(-1.0, 1.0, count)])


def test_an_object_inside_moves_exactly_as_evaluate_says(bent):
    d, V, F = bent
    P = inner_points()
    assert inside_shape(d, P).all()
    expected = d.evaluate(P)
    assert np.array_equal(evaluate_anywhere(d, P), expected)
    assert np.allclose(attachment_tracker(d, P)(), expected, rtol=0, atol=1e-12)


def test_outside_points_take_the_map_of_their_nearest_inside_point(bent):
    d, V, F = bent
    P = inner_points(200, 1) * [1.6, 1.6, 1.0]   # some beyond the radius 0.3
    rule = outside_rule(d, P)
    assert 0 < (~rule.inside).sum() < len(P)
    out = evaluate_anywhere(d, P)
    assert np.all(np.isfinite(out))
    # on the surface the extension is the map itself, and it is continuous across it
    q = rule.anchors
    assert np.allclose(evaluate_anywhere(d, q), d.evaluate(q), atol=1e-9)
    J = d.jacobians(q)
    off = P[~rule.inside] - q
    assert np.allclose(out[~rule.inside], d.evaluate(q) + np.einsum("kij,kj->ki", J, off), atol=1e-9)
    near = q + 1e-4 * off / np.linalg.norm(off, axis=1, keepdims=True)
    assert np.linalg.norm(evaluate_anywhere(d, near) - d.evaluate(q), axis=1).max() < 1e-3


def test_a_rigid_motion_moves_outside_objects_rigidly():
    V, F = capsule(count=(16, 16))
    d = Deformer(V, F, IRBFParams(n_centers=40, grid_resolution=32))
    T = np.eye(4)
    c, s = np.cos(1.1), np.sin(1.1)
    T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    T[:3, 3] = [0.2, -0.4, 0.3]
    d.set_handles([Handle(np.arange(V.shape[0]), T)])
    d.solve(5)
    P = np.random.default_rng(2).uniform(-1.5, 1.5, (300, 3))  # mostly outside
    expected = P @ T[:3, :3].T + T[:3, 3]
    # to the solver's precision: its RBF coefficients of a rigid pose are ~2e-6, not 0
    assert np.abs(evaluate_anywhere(d, P) - expected).max() < 1e-6
    N = np.random.default_rng(3).normal(size=(300, 3))
    N /= np.linalg.norm(N, axis=1, keepdims=True)
    assert np.abs(attached_normals(d, P, N) - N @ T[:3, :3].T).max() < 1e-6


def test_the_tracker_follows_the_pose(bent):
    d, V, F = bent
    P = inner_points(100, 4) * [1.5, 1.5, 1.1]
    track = attachment_tracker(d, P)
    X = d.X.copy()
    d.solve(5)
    assert np.allclose(track(), evaluate_anywhere(d, P), atol=1e-9)
    d.X = X
