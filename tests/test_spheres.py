import numpy as np
import pytest
import trimesh

from irbf_core.spheres import Spheres, fill_spheres, prune_spheres, sphere_overlap
from irbf_core.volume import unsigned_distance, voxelize_interior, winding_number_inside


@pytest.fixture(scope="module")
def torus():
    m = trimesh.creation.torus(major_radius=1.0, minor_radius=0.3)
    return np.asarray(m.vertices), np.asarray(m.faces)


@pytest.mark.parametrize("method", ["packing", "skeleton"])
def test_spheres_lie_inside_and_respect_overlap(torus, method):
    V, F = torus
    grid = voxelize_interior(V, F, resolution=48)
    s = fill_spheres(grid, V, F, method=method, max_overlap=0.5, min_radius=0.02)
    assert len(s) >= 6
    assert winding_number_inside(V, F, s.centers).all()
    # 90% of the distance to the surface: every sphere is inside the shape.
    assert np.all(s.radii <= 0.9 * unsigned_distance(V, F, s.centers) + 1e-12)
    assert np.all(s.radii >= 0.02)
    o = sphere_overlap(s.centers[:, None], s.radii[:, None], s.centers[None], s.radii[None])
    np.fill_diagonal(o, -np.inf)
    assert o.max() <= 0.5 + 1e-12
    # the ring is covered all the way round
    angles = np.arctan2(s.centers[:, 1], s.centers[:, 0])
    assert np.histogram(angles, bins=8, range=(-np.pi, np.pi))[0].min() > 0


def test_skeleton_keeps_parts_that_thinning_erases():
    # scikit-image thins an even-width bar to nothing; the part must still get a sphere.
    m = trimesh.creation.box(extents=[2.0, 0.25, 0.25])
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    grid = voxelize_interior(V, F, resolution=64)
    assert len(fill_spheres(grid, V, F, method="skeleton", min_radius=0.01)) >= 1


def test_prune_drops_small_and_overlapping():
    s = Spheres(np.array([[0, 0, 0], [0.1, 0, 0], [3, 0, 0], [6, 0, 0.0]]),
                np.array([1.0, 0.9, 0.5, 0.01]))
    kept = prune_spheres(s, max_overlap=0.5, min_radius=0.05)
    assert np.allclose(kept.radii, [1.0, 0.5])


@pytest.mark.parametrize("method", ["packing", "skeleton"])
@pytest.mark.parametrize("factor", [0.9, 0.6])
def test_radii_are_their_fraction_of_the_distance_to_the_surface(torus, method, factor):
    V, F = torus
    grid = voxelize_interior(V, F, resolution=48)
    s = fill_spheres(grid, V, F, method=method, radius_factor=factor, min_radius=0.02)
    assert np.allclose(s.radii, factor * unsigned_distance(V, F, s.centers), rtol=1e-9, atol=0)
