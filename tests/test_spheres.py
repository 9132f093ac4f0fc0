import numpy as np
import pytest
import trimesh

from irbf_core.spheres import Spheres, fill_spheres, prune_spheres, sphere_overlap
from irbf_core.volume import unsigned_distance, voxelize_interior, winding_number_inside


@pytest.fixture(scope="module")
def torus():
    m = trimesh.creation.torus(major_radius=1.0, minor_radius=0.3)
    return np.asarray(m.vertices), np.asarray(m.faces)


def overlaps(s):
    o = sphere_overlap(s.centers[:, None], s.radii[:, None], s.centers[None], s.radii[None])
    np.fill_diagonal(o, -np.inf)
    return o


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
    # Coverage comes first: a sphere may overlap more than max_overlap only where no other
    # ball covers a sample (measured on the torus: one pair at 0.504).
    o = overlaps(s)
    assert o.max() <= 0.75
    assert np.mean(o.max(axis=1) > 0.5) <= 0.1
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


def test_every_part_of_a_thin_limbed_shape_is_covered(thin_limbed):
    # The rule: every surface point within `coverage` times its local thickness of a sphere.
    # Checked on points of the surface drawn independently of those the filling used.
    from irbf_core.frame import UnitFrame
    from irbf_core.spheres import medial_samples

    V, F = thin_limbed
    V = UnitFrame.of(V).to_unit(V)
    grid = voxelize_interior(V, F, resolution=64)
    s = fill_spheres(grid, V, F, coverage=0.5)
    check = medial_samples(V, F, count=8000, seed=123)
    gap = np.min(np.linalg.norm(check.points[:, None] - s.centers[None], axis=2) - s.radii[None], axis=1)
    covered = gap <= 0.5 * check.thickness
    assert np.mean(covered) >= 0.97  # measured 0.981
    # Between the filling's own samples the rule holds within sampling: 0.75 of the thickness
    # everywhere but at the scale of the smallest sphere allowed (a tail's tip).
    assert np.all((gap <= 0.75 * check.thickness) | (check.thickness <= 5 * 0.0015))
    # The feet, at the end of legs 0.8% of the diagonal thick, lie within 1% of the diagonal
    # of a sphere (largest-first packing left vertices 5-17% away from every sphere).
    feet = V[V[:, 2] < V[:, 2].min() + 0.02]
    near = np.min(np.linalg.norm(feet[:, None] - s.centers[None], axis=2) - s.radii[None], axis=1)
    assert np.max(near) <= 0.01
    assert s.radii.min() < 0.01  # spheres as thin as the legs exist
    assert 30 <= len(s) <= 2000


def test_a_round_part_is_filled_to_the_floor_beyond_its_one_medial_ball():
    # Every medial ball of a ball shrinks towards its centre: coverage alone takes a handful of
    # large spheres, whose structure points leave the surface between them free. The floor
    # packs the interior.
    m = trimesh.creation.icosphere(subdivisions=3, radius=0.5)
    V, F = np.asarray(m.vertices), np.asarray(m.faces)
    grid = voxelize_interior(V, F, resolution=48)
    alone = fill_spheres(grid, V, F)
    assert len(alone) <= 6
    s = fill_spheres(grid, V, F, min_spheres=60)
    assert len(s) == 60
    assert np.allclose(s.centers[:len(alone)], alone.centers)  # coverage's spheres come first
    assert winding_number_inside(V, F, s.centers).all()
    assert np.allclose(s.radii, 0.9 * unsigned_distance(V, F, s.centers), rtol=1e-9, atol=0)
    # The added spheres overlap no other by more than max_overlap (coverage's may, see above).
    assert overlaps(s)[len(alone):].max() <= 0.5 + 1e-9
    # Spread through the ball, not heaped on one side: every octant holds spheres.
    octant = (s.centers > 0) @ np.array([1, 2, 4])
    assert np.bincount(octant, minlength=8).min() >= 3


def test_a_torus_is_as_thick_as_its_tube_everywhere():
    # Every inscribed ball of a torus tangent to its surface has the tube's radius, whether the
    # point faces the hole or away from it; a ball stopped by the separation angle is smaller,
    # and the thickness (the largest ball touching the point) restores the tube's radius.
    from irbf_core.spheres import medial_samples

    m = trimesh.creation.torus(major_radius=1.0, minor_radius=0.25, major_sections=96, minor_sections=48)
    s = medial_samples(np.asarray(m.vertices), np.asarray(m.faces), count=4000, seed=3)
    error = np.abs(s.thickness / 0.25 - 1.0)
    assert np.max(error) < 0.04 and np.median(error) < 0.01  # measured 0.032 and 0.0042
    # Ball centres stay inside, within the tube around the core circle.
    core = np.hypot(np.hypot(s.centers[:, 0], s.centers[:, 1]) - 1.0, s.centers[:, 2])
    assert np.all(core < 0.25)
    # Every ball is empty: no radius exceeds its centre's distance to the surface (a ball
    # stopped by the separation angle takes that distance, not its shrinking radius).
    clearance = unsigned_distance(np.asarray(m.vertices), np.asarray(m.faces), s.centers)
    assert np.all(s.radii <= clearance * (1 + 1e-9) + 1e-12)
    assert np.any(s.radii < 0.99 * 0.25)  # some balls did stop early: the check above bites
