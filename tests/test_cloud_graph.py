"""Handle regions on a point cloud."""
import numpy as np
from conftest import capsule, sampled_cloud

from irbf_core.cloud_graph import CloudGraph
from irbf_core.regions import default_region_radius, geodesic_disc, grow_region, shrink_region


def test_a_disc_on_a_cloud_is_the_points_within_its_radius_along_the_surface():
    V, F = capsule()
    P = sampled_cloud(V, F, 3000)
    g = CloudGraph(P)
    centre = np.array([0.3, 0.0, 0.0])
    disc = geodesic_disc(g, centre, 0.2)
    d = np.linalg.norm(P[disc] - centre, axis=1)
    assert disc.size > 20 and d.max() <= 0.2 + 1e-9
    # nearly every point within 0.15 of the centre (straight line, so less along the surface)
    close = np.flatnonzero(np.linalg.norm(P - centre, axis=1) < 0.15)
    assert np.isin(close, disc).mean() > 0.95
    grown = grow_region(g, disc)
    assert np.isin(disc, grown).all() and grown.size > disc.size
    assert np.isin(shrink_region(g, grown), grown).all()
    assert 0 < default_region_radius(g, centre) < 0.3


def test_a_click_near_a_gap_takes_one_side():
    rng = np.random.default_rng(0)
    a = rng.random((2000, 3)) * [1.0, 1.0, 0.02]
    b = a + [0.0, 0.0, 0.1]   # a second sheet 0.1 above: wider than the spacing (~0.03)
    P = np.vstack([a, b])
    disc = geodesic_disc(CloudGraph(P), [0.5, 0.5, 0.0], 0.3)
    assert disc.max() < 2000


def test_coincident_points_are_one_node():
    P = np.vstack([np.random.default_rng(1).random((50, 3))] * 2)
    g = CloudGraph(P)
    assert g.n_nodes == 50
    disc = geodesic_disc(g, P[0], 1e-9)
    assert set(disc.tolist()) == {0, 50}
