"""Point clouds: normals, their orientation, areas, and the surface a cloud encloses."""
import numpy as np
import pytest
from conftest import capsule, sampled_cloud

from irbf_core import IRBFError
from irbf_core import pointcloud as pc
from irbf_core.metrics import signed_volume


@pytest.fixture(scope="module")
def capsule_cloud():
    V, F = capsule()
    return V, F, sampled_cloud(V, F, 3000)


def outward(P):
    """Outward directions of the capsule of radius 0.3 along z from -1 to 1 (conftest.capsule)."""
    axis = np.column_stack([np.zeros(len(P)), np.zeros(len(P)), np.clip(P[:, 2], -1.0, 1.0)])
    d = P - axis
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_a_closed_shape_gets_outward_normals(capsule_cloud):
    *_, P = capsule_cloud
    N = pc.oriented_normals(P)
    assert np.allclose(np.linalg.norm(N, axis=1), 1.0)
    cosine = np.einsum("ij,ij->i", N, outward(P))
    assert np.all(cosine > 0.0)
    assert np.median(cosine) > 0.99


def test_orientation_does_not_depend_on_the_signs_it_starts_from(capsule_cloud):
    *_, P = capsule_cloud
    signs = np.random.default_rng(3).choice([-1.0, 1.0], size=(len(P), 1))
    N, parts, tree = pc.spanning_tree_orientation(P, pc.estimate_normals(P) * signs)
    N = pc.orient_outwards(P, N, parts=parts)
    assert np.all(np.einsum("ij,ij->i", N, outward(P)) > 0)


def test_inward_normals_are_turned_out(capsule_cloud):
    *_, P = capsule_cloud
    assert np.all(np.einsum("ij,ij->i", pc.orient_outwards(P, -outward(P)), outward(P)) > 0)


def sampled_box(extents, count, seed=1):
    """Points (count, 3) on a box's faces and their outward normals."""
    import trimesh

    box = trimesh.creation.box(extents=extents)
    P, face = trimesh.sample.sample_surface_even(box, count, seed=seed)
    return np.asarray(P), np.asarray(box.face_normals)[face]


def test_a_flipped_region_is_turned_back():
    P, truth = sampled_box([1.0, 1.0, 1.0], 6000)
    N, _, tree = pc.spanning_tree_orientation(P, truth)
    top = P[:, 2] > 0.5 - 1e-9
    N[top] *= -1.0  # the top face, as a spanning tree that crossed an edge wrongly leaves it
    fixed = pc.region_orientation(N, tree, pc.outside_votes(P, N))
    assert np.all(np.einsum("ij,ij->i", fixed, truth) > 0)


def test_a_thin_plate_gets_outward_normals():
    # 3 cm thick, about 1 cm between points: a spanning tree can cross from side to side
    P, truth = sampled_box([1.0, 1.0, 0.03], 20000)
    N = pc.oriented_normals(P)
    assert np.mean(np.einsum("ij,ij->i", N, truth) > 0) > 0.99


def test_areas_add_up_to_the_surface_area(capsule_cloud):
    V, F, P = capsule_cloud
    from irbf_core.volume import surface_area

    assert pc.point_areas(P).sum() == pytest.approx(surface_area(V, F), rel=0.1)


def test_the_support_surface_is_the_shape(capsule_cloud):
    V, F, P = capsule_cloud
    Vs, Fs = pc.support_surface(P, pc.oriented_normals(P))
    assert signed_volume(Vs, Fs) == pytest.approx(signed_volume(V, F), rel=0.03)
    from irbf_core.attach import nearest_surface_points

    _, dist = nearest_surface_points(Vs, Fs, P)
    assert dist.max() < 0.01 * np.linalg.norm(np.ptp(V, axis=0))


@pytest.mark.parametrize("points, message", [
    (np.random.default_rng(0).random((3, 3)), "3 distinct points"),
    (np.column_stack([np.random.default_rng(0).random((200, 2)), np.zeros(200)]) @ np.array(
        [[1.0, 0, 0], [0, 0.6, 0.8], [0, -0.8, 0.6]]), "one plane"),
    (np.vstack([np.random.default_rng(0).random((100, 3)), [[np.nan, 0, 0]]]), "NaN"),
    (np.tile(np.random.default_rng(0).random((5, 3)), (50, 1)), "5 distinct points"),
])
def test_bad_clouds_are_one_line_errors(points, message):
    with pytest.raises(IRBFError, match=message) as info:
        pc.check_cloud(points, "scan.ply")
    assert "\n" not in str(info.value) and str(info.value).startswith("scan.ply")


def test_unique_points_keep_the_order_of_first_appearance():
    P = np.array([[1.0, 0, 0], [0, 1, 0], [1, 0, 0], [0, 0, 1], [0, 1, 0]])
    U, inverse = pc.unique_points(P)
    assert np.array_equal(U, P[[0, 1, 3]]) and np.array_equal(U[inverse], P)
