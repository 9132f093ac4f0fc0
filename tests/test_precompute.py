"""The precomputation's support surface: a large mesh displayed through proxies runs its
geometric steps on a decimated copy of itself, poses as the full mesh does, and keeps that copy
in its cache entry."""
import numpy as np
import pytest

from conftest import capsule, end_handles
import irbf_core.precompute as precompute
from irbf_core import Deformer, Handle, IRBFParams
from irbf_core.surface_queries import nearest_points
from irbf_core.topology import boundary_edge_count

# 8k triangles stand for millions: a support of 2,000 of them, and a proxy from 1 vertex up.
SUPPORT = 2000
PARAMS = IRBFParams(n_centers=60, grid_resolution=40, proxy_threshold=1, proxy_size=500,
                    distance="fmm")


@pytest.fixture()
def small_support(monkeypatch):
    monkeypatch.setattr(precompute, "SUPPORT_FACES", SUPPORT)


def fine_capsule():
    return capsule(count=(64, 64))


def test_a_large_proxied_mesh_runs_on_a_closed_decimated_support(small_support):
    V, F = fine_capsule()
    assert F.shape[0] > 3 * SUPPORT
    shape = precompute.precompute_shape(V, F, PARAMS)
    Vs, Fs = shape.surface
    assert shape.support_V is not None and Fs.shape[0] <= 1.1 * SUPPORT
    assert boundary_edge_count(Fs) == 0  # closed as the mesh is
    # Near the mesh: every support vertex within 1% of the diagonal (unit frame: diagonal 1).
    assert np.sqrt(nearest_points(shape.Vn, F, Vs)[0]).max() < 0.01
    # The spheres follow the rule on the support, and so within that of the mesh's distance.
    on_support = np.sqrt(nearest_points(Vs, Fs, shape.spheres.centers)[0])
    on_mesh = np.sqrt(nearest_points(shape.Vn, F, shape.spheres.centers)[0])
    assert np.allclose(shape.spheres.radii, PARAMS.radius_factor * on_support)
    assert np.abs(on_support - on_mesh).max() < 0.01


def test_a_small_or_directly_displayed_mesh_keeps_its_own_surface(small_support):
    V, F = fine_capsule()
    Vn = V / np.linalg.norm(np.ptp(V, axis=0))
    assert precompute.support_surface(Vn, F, PARAMS) is not None
    assert precompute.support_surface(Vn, F[:SUPPORT], PARAMS) is None  # few triangles
    direct = IRBFParams(n_centers=60, grid_resolution=40)  # 4k vertices: no proxy
    assert precompute.support_surface(Vn, F, direct) is None
    assert precompute.precompute_shape(V, F, direct).support_V is None


def test_a_given_support_is_used_as_it_is(small_support):
    V, F = fine_capsule()  # a cloud of the capsule's vertices, the capsule as its support
    shape = precompute.precompute_shape(V, np.zeros((0, 3), dtype=np.int64), PARAMS,
                                        support=(V, F))
    assert np.array_equal(shape.support_F, F)
    assert shape.support_V.shape == V.shape


def bent(deformer, V):
    low, high = end_handles(V)
    T = np.eye(4)
    T[1, 3] = 0.3
    deformer.set_handles([Handle(low), Handle(high, T)])
    deformer.solve(40)
    return deformer.vertices()


def test_the_support_poses_as_the_full_mesh_and_comes_back_from_the_cache(small_support,
                                                                           monkeypatch, tmp_path):
    V, F = fine_capsule()
    first = Deformer(V, F, PARAMS, cache=tmp_path)
    U = bent(first, V)
    again = Deformer(V, F, PARAMS, cache=tmp_path)
    assert again.pre.cache_hit
    assert np.array_equal(again.pre.support_F, first.pre.support_F)
    assert np.array_equal(again.pre.support_V, first.pre.support_V)
    assert np.array_equal(bent(again, V), U)
    monkeypatch.setattr(precompute, "SUPPORT_FACES", 10**9)  # the mesh itself
    whole = Deformer(V, F, PARAMS, cache=False)
    assert whole.pre.support_V is None
    diag = np.linalg.norm(np.ptp(V, axis=0))
    assert np.abs(bent(whole, V) - U).max() < 0.02 * diag
