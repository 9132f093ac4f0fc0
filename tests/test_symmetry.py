"""Mirror symmetry: planes, reflected transforms, detection, vertex mirror maps."""
import numpy as np
import pytest

from irbf_core import IRBFError, creature, tuning_fork
from irbf_core.symmetry import (detect_symmetry, mirror_map, mirror_plane, mirror_region, reflect_points,
                                reflect_transform, reflection, symmetry_error)
from irbf_core.transforms import matrix_from_euler


def test_a_reflection_is_its_own_inverse_and_mirrors_motions():
    p = mirror_plane([1.0, 2.0, 0.5], point=[0.3, -0.2, 1.0])
    M = reflection(p)
    assert np.allclose(M @ M, np.eye(4)) and np.isclose(np.linalg.det(M[:3, :3]), -1)
    P = np.random.default_rng(1).normal(size=(20, 3))
    assert np.allclose(reflect_points(P, p), P @ M[:3, :3].T + M[:3, 3])
    T = np.eye(4)
    T[:3, :3] = matrix_from_euler([10, 40, -30])
    T[:3, 3] = [0.2, 0.1, -0.4]
    Tm = reflect_transform(T, p)
    assert np.isclose(np.linalg.det(Tm[:3, :3]), 1.0)  # still a proper motion
    # the mirror image of a moved point is the mirrored point moved by the mirrored transform
    moved = P @ T[:3, :3].T + T[:3, 3]
    assert np.allclose(reflect_points(moved, p), reflect_points(P, p) @ Tm[:3, :3].T + Tm[:3, 3])
    with pytest.raises(IRBFError):
        mirror_plane([0, 0, 0])


def test_detects_the_planes_of_the_demo_shapes():
    V, F = tuning_fork(subdivisions=3)
    p, err = detect_symmetry(V, F)
    # a prism has two exact mirror planes: between the prongs, and halfway through its depth
    assert (np.allclose(p, [1, 0, 0, 0], atol=1e-6) or np.allclose(p, [0, 1, 0, 0.125], atol=1e-6)) \
        and err < 1e-6, p
    V, F = creature()
    p, err = detect_symmetry(V, F)
    assert abs(p[1]) > 0.9999 and abs(p[3]) < 0.01 and err < 0.002  # y = 0 up to the grid
    # a tilted copy: the plane turns with it
    R = matrix_from_euler([0, 0, 25])
    p2, err2 = detect_symmetry(V @ R.T, F)
    assert abs(p2[:3] @ (R @ [0, 1, 0])) > 0.9999 and err2 < 0.002


def test_an_asymmetric_shape_scores_badly():
    V, F = creature()
    assert symmetry_error(V, F, mirror_plane([1, 0, 0], point=V.mean(0))) > 0.02


def test_mirror_map_pairs_vertices():
    from conftest import capsule

    V, F = capsule()  # its vertices are symmetric about x = 0
    mapping, d = mirror_map(V, np.array([1.0, 0, 0, 0]))
    assert d.max() < 1e-9 and np.array_equal(mapping[mapping], np.arange(V.shape[0]))
    left = np.flatnonzero(V[:, 0] < -0.2)
    right = mirror_region(left, mapping)
    assert np.all(V[right, 0] > 0.2) and right.size == left.size
    # the fork's surface is symmetric but its triangulation is not: pairs are only near
    V, F = tuning_fork(subdivisions=3)
    mapping, d = mirror_map(V, np.array([1.0, 0, 0, 0]))
    assert 0 < d.max() < 0.1
