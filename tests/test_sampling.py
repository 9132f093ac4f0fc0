import numpy as np
import pytest
import trimesh

from irbf_core.errors import IRBFError
from irbf_core.sampling import farthest_point_sampling, sample_centers


@pytest.fixture(scope="module")
def sphere():
    m = trimesh.creation.icosphere(subdivisions=4)
    return np.asarray(m.vertices), np.asarray(m.faces)


def min_spacing(P):
    d = np.linalg.norm(P[:, None] - P[None], axis=2)
    np.fill_diagonal(d, np.inf)
    return d.min(axis=1)


def test_fps_is_well_spread_and_deterministic(sphere):
    V, F = sphere
    C = sample_centers(V, F, 60, "fps")
    assert C.shape == (60, 3)
    assert np.array_equal(C, sample_centers(V, F, 60, "fps"))
    s = min_spacing(C)
    assert s.min() > 0.5 * s.max()  # no clumps
    R = sample_centers(V, F, 60, "random", seed=3)
    assert np.allclose(np.linalg.norm(R, axis=1), 1.0, atol=0.01)  # on the surface
    assert min_spacing(R).min() < s.min()  # random is less even than FPS


def test_adaptive_puts_more_centres_where_density_is_high(sphere):
    V, F = sphere
    density = np.where(V[:, 2] > 0, 9.0, 1.0)
    C = sample_centers(V, F, 80, "adaptive", density=density)
    assert (C[:, 2] > 0).sum() > 2 * (C[:, 2] <= 0).sum()
    with pytest.raises(IRBFError):
        sample_centers(V, F, 10, "adaptive")
    with pytest.raises(IRBFError):
        farthest_point_sampling(V, V.shape[0] + 1)
