"""Display through proxies: spread, no gluing across gaps, exact for affine fields, close to the
exact map for a real pose, same result from the cache."""
import numpy as np
import pytest
import trimesh

from conftest import capsule, end_handles
from irbf_core import Deformer, Handle, IRBFParams
from irbf_core.proxy import build_proxy, proxy_rows, select_proxy
from irbf_core.shapes import tuning_fork
from irbf_core.volume import vertex_normals


def fine_capsule():
    return capsule(count=(64, 64))  # 4k vertices: enough for 500 proxies to stand for them


PROXY = IRBFParams(n_centers=60, grid_resolution=40, proxy_threshold=1, proxy_size=500)


def test_proxies_are_about_as_many_as_asked_and_spread_evenly():
    V, F = fine_capsule()
    ids = select_proxy(V, 500)
    assert 450 <= ids.size <= 550 and np.all(np.diff(ids) > 0)
    spacing = np.sqrt(trimesh.Trimesh(V, F).area / ids.size)
    gap = np.linalg.norm(V[:, None] - V[ids][None], axis=2).min(axis=1)
    assert gap.max() <= 1.5 * spacing  # no vertex far from every proxy


def test_no_vertex_takes_a_proxy_across_a_thin_gap():
    V, F = tuning_fork(gap=0.02, subdivisions=4)
    proxy = build_proxy(V, vertex_normals(V, F), 300)
    # Facing sides of the prongs: x within the gap's width of 0, above the base.
    near_gap = np.flatnonzero((np.abs(V[:, 0]) < 0.02) & (V[:, 2] > 0.4))
    assert near_gap.size > 0
    own_side = np.sign(V[near_gap, 0]) == np.sign(V[proxy.ids[proxy.nearest[near_gap]], 0])
    assert own_side.all()


def test_taylor_step_reproduces_a_linear_field():
    V, F = fine_capsule()
    proxy = build_proxy(V, vertex_normals(V, F), 200)
    L = np.random.default_rng(1).normal(size=(3, 5))

    def rows_at(P):  # a field linear in the position: the Taylor step must be exact
        return P @ L

    R = proxy_rows(rows_at, V[proxy.ids])
    n_p = proxy.ids.size
    value, jac = R[:n_p], R[n_p:].reshape(3, n_p, -1)
    step = np.einsum("pi,ipr->pr", proxy.offsets.astype(np.float64), jac[:, proxy.nearest])
    assert np.allclose(value[proxy.nearest] + step, V @ L, atol=1e-5)


def test_proxy_values_are_the_product_of_rows_and_coefficients():
    # Eight rows a pass and the rest one by one, over column blocks of 4096 and a short last
    # block: every path of the kernel against the float64 product.
    from irbf_core.proxy import _proxy_values

    rng = np.random.default_rng(2)
    for r in (5, 8, 21):
        rows_T = rng.normal(size=(r, 9000)).astype(np.float32)
        a = rng.normal(size=(r, 3)).astype(np.float32)
        out = np.full((3, rows_T.shape[1]), np.nan, dtype=np.float32)
        _proxy_values(a, rows_T, out)
        exact = (rows_T.T.astype(np.float64) @ a.astype(np.float64)).T
        assert np.abs(out - exact).max() < 1e-5 * np.abs(exact).max()


@pytest.fixture(scope="module")
def posed():
    V, F = fine_capsule()
    low, high = end_handles(V)
    T = np.eye(4)
    T[:3, :3] = trimesh.transformations.rotation_matrix(0.8, [1, 0, 0])[:3, :3]
    T[1, 3] = 0.5
    d = Deformer(V, F, PROXY)
    d.set_handles([Handle(low), Handle(high, T)])
    d.solve(50)
    return V, F, d


def test_display_on_proxies_follows_the_exact_map(posed):
    V, F, d = posed
    assert d.proxy is not None and d.proxy.ids.size < V.shape[0] / 4
    diag = np.linalg.norm(np.ptp(V, axis=0))
    exact, shown = d.vertices(), d.display_vertices()
    moved = np.linalg.norm(exact - V, axis=1).max() / diag
    err = np.linalg.norm(shown - exact, axis=1) / diag
    assert moved > 0.2  # a real bend, not the rest pose
    assert err.max() < 2e-3 and err.mean() < 2e-4


def test_the_display_on_proxies_uses_every_core_inside_a_frame(posed, monkeypatch):
    # A frame limits BLAS and numba to one thread; the proxies' display streams every vertex
    # and is memory-bound, so its kernels get every core back, and the frame's limit after.
    import numba

    import irbf_core.deformer as deformer
    from irbf_core import single_threaded

    V, F, d = posed
    seen = []

    def recording(*args):
        seen.append(numba.get_num_threads())
        return real(*args)

    real = deformer.display_positions
    monkeypatch.setattr(deformer, "display_positions", recording)
    with single_threaded():
        shown = d.display_vertices()
        assert numba.get_num_threads() == 1
    assert seen == [numba.config.NUMBA_NUM_THREADS]
    monkeypatch.undo()
    assert np.array_equal(shown, d.display_vertices())


def test_vertices_on_a_proxy_are_the_exact_map(posed):
    V, F, d = posed
    assert np.allclose(d.vertices(), d.evaluate(V), atol=1e-12)


def test_rigid_motion_of_all_handles_is_exact_on_the_display():
    V, F = fine_capsule()
    low, high = end_handles(V)
    T = np.eye(4)
    T[:3, :3] = trimesh.transformations.rotation_matrix(0.5, [0, 1, 1])[:3, :3]
    T[:3, 3] = [0.3, -0.2, 0.1]
    d = Deformer(V, F, PROXY)
    d.set_handles([Handle(low, T), Handle(high, T)])
    d.solve(5)
    target = V @ T[:3, :3].T + T[:3, 3]
    assert np.abs(d.display_vertices() - target).max() < 1e-4


def test_cached_proxy_gives_the_same_display(tmp_path):
    V, F = fine_capsule()
    low, high = end_handles(V)
    T = np.eye(4)
    T[0, 3] = 0.4
    shown = []
    for _ in range(2):
        d = Deformer(V, F, PROXY, cache=tmp_path)
        d.set_handles([Handle(low), Handle(high, T)])
        d.solve(20)
        shown.append(d.display_vertices())
    assert d.cache_hit
    assert np.abs(shown[0] - shown[1]).max() < 1e-6


def test_a_small_separate_part_keeps_proxies_of_its_own():
    big = trimesh.creation.icosphere(subdivisions=5)
    small = trimesh.creation.icosphere(subdivisions=1, radius=0.02)
    small.apply_translation([1.3, 0.0, 0.0])  # far smaller than a proxy cell
    V = np.vstack([big.vertices, small.vertices])
    F = np.vstack([big.faces, small.faces + len(big.vertices)])
    proxy = build_proxy(V, vertex_normals(V, F), 100, F)
    own = np.arange(len(big.vertices), len(V))
    assert np.all(proxy.ids[proxy.nearest[own]] >= len(big.vertices))
    low = np.flatnonzero(V[:, 2] < -0.9)
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.3, 0.0]
    d = Deformer(V, F, IRBFParams(n_centers=60, grid_resolution=40, proxy_threshold=1,
                                  proxy_size=100))
    d.set_handles([Handle(low), Handle(own, T)])
    d.solve(20)
    diag = np.linalg.norm(np.ptp(V, axis=0))
    assert np.abs(d.display_vertices()[own] - d.vertices()[own]).max() < 1e-3 * diag


def test_the_facing_choice_is_the_first_candidate_that_passes_else_the_least_failing():
    # The compiled choice against the same tests written out in numpy, on candidates where
    # many fail: random normals, two part labels.
    import scipy.spatial

    from irbf_core.proxy import CANDIDATES, MAX_AHEAD, MIN_NORMAL_COSINE, nearest_facing_proxy

    rng = np.random.default_rng(5)
    V = rng.random((3000, 3))
    N = rng.normal(size=(3000, 3))
    N /= np.linalg.norm(N, axis=1)[:, None]
    parts = (V[:, 0] > 0.5).astype(np.int64)
    ids = np.sort(rng.choice(3000, 300, replace=False))
    dist, near = scipy.spatial.cKDTree(V[ids]).query(V, CANDIDATES)
    D = V[ids[near]] - V[:, None, :]
    ahead_p = np.einsum("pcj,pj->pc", D, N) / dist.clip(1e-30)
    ahead_q = -np.einsum("pcj,pcj->pc", D, N[ids[near]]) / dist.clip(1e-30)
    cosine = np.einsum("pcj,pj->pc", N[ids[near]], N)
    failure = (np.maximum(MIN_NORMAL_COSINE - cosine, 0) + np.maximum(ahead_p - MAX_AHEAD, 0)
               + np.maximum(ahead_q - MAX_AHEAD, 0)) + 10.0 * (parts[ids[near]] != parts[:, None])
    passes = failure == 0
    first = np.where(passes.any(axis=1), np.argmax(passes, axis=1), np.argmin(failure, axis=1))
    expected = near[np.arange(3000), first]
    expected[ids] = np.arange(ids.size)
    assert 0.1 < passes.any(axis=1).mean() < 0.9  # both branches are exercised
    assert np.array_equal(nearest_facing_proxy(V, N, ids, parts, chunk=1000), expected)


@pytest.mark.parametrize("what", ["normals", "parts", "ids"])
def test_the_facing_choice_checks_its_inputs_shapes(what):
    # The compiled pass reads without bounds checks: a wrong shape must not reach it.
    from irbf_core.proxy import nearest_facing_proxy

    V = np.random.default_rng(0).random((50, 3))
    args = {"normals": np.ones((50, 3)), "ids": np.arange(10), "parts": np.zeros(50, np.int64)}
    args[what] = {"normals": np.ones((49, 3)), "parts": np.zeros(3, np.int64),
                  "ids": np.array([0, 50])}[what]
    with pytest.raises(ValueError):
        nearest_facing_proxy(V, args["normals"], args["ids"], args["parts"])
