"""The on-disk cache: hits give the same deformer, bad entries are rebuilt, it can be bypassed,
and a second distance method of one shape reuses its spheres and centres (and, on the same
grid, its voxel domain)."""
import numpy as np
import pytest
from conftest import capsule, end_handles

from irbf_core import Cancelled, Deformer, Handle, IRBFParams
from irbf_core.cache import cache_key, load_entry
from irbf_core.precompute import domain_key, precompute, precompute_key, shape_key

PARAMS = IRBFParams(n_centers=40, grid_resolution=32, distance="fmm")


@pytest.fixture()
def mesh():
    return capsule(count=(12, 12))


def posed(d, V):
    bottom, top = end_handles(V)
    T = np.eye(4)
    T[:3, 3] = [0.3, 0, 0]
    d.set_handles([Handle(bottom), Handle(top, T)])
    d.solve(20)
    return d.vertices()


def entry_path(folder, V, F, key=precompute_key):
    path = folder / f"{key(V, F, PARAMS)}.npz"
    assert path.exists()
    return path


def test_second_open_hits_and_gives_the_same_result(tmp_path, mesh):
    V, F = mesh
    first = Deformer(V, F, PARAMS, cache=tmp_path)
    assert not first.cache_hit
    second = Deformer(V, F, PARAMS, cache=tmp_path)
    assert second.cache_hit
    assert np.allclose(posed(first, V), posed(second, V), atol=1e-6)
    # evaluation at new points goes through the restored distance too
    P = V[::9] * 0.9
    assert np.allclose(first.evaluate(P), second.evaluate(P), atol=1e-6)


@pytest.mark.parametrize("damage", ["truncate", "foreign", "garbage"])
def test_bad_entries_are_detected_and_rebuilt(tmp_path, mesh, damage):
    V, F = mesh
    Deformer(V, F, PARAMS, cache=tmp_path)
    path = entry_path(tmp_path, V, F)
    if damage == "truncate":
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    elif damage == "foreign":
        np.savez(path, D_vertices=np.zeros((3, 3)))
    else:
        path.write_bytes(b"not a cache file at all")
    d = Deformer(V, F, PARAMS, cache=tmp_path)
    assert not d.cache_hit
    assert Deformer(V, F, PARAMS, cache=tmp_path).cache_hit  # rebuilt and stored again


def test_key_depends_on_mesh_and_parameters(tmp_path, mesh):
    V, F = mesh
    Deformer(V, F, PARAMS, cache=tmp_path)
    other = IRBFParams(n_centers=41, grid_resolution=32, distance="fmm")
    assert not Deformer(V, F, other, cache=tmp_path).cache_hit
    moved = V.copy()
    moved[0] += 1e-3
    assert not Deformer(moved, F, PARAMS, cache=tmp_path).cache_hit
    assert cache_key(V, F, {"a": 1}) != cache_key(V, F, {"a": 2})
    assert load_entry("0" * 40, tmp_path) is None


def test_cache_can_be_bypassed(tmp_path, mesh):
    V, F = mesh
    Deformer(V, F, PARAMS, cache=False)
    assert list(tmp_path.glob("*.npz")) == []


def test_progress_reports_stages_in_order_and_can_cancel(mesh):
    V, F = mesh
    seen = []
    Deformer(V, F, PARAMS, progress=lambda f, stage: seen.append((f, stage)))
    fractions = [f for f, _ in seen]
    assert fractions == sorted(fractions) and fractions[-1] == pytest.approx(1.0)
    assert [s for _, s in seen][0] == "volume" and "distances" in {s for _, s in seen}

    def cancel(fraction, stage):
        return stage != "distances"

    with pytest.raises(Cancelled):
        Deformer(V, F, PARAMS, progress=cancel)


# Every setting that shapes the precomputation, with a value that differs from CHEAP's.
PRECOMPUTE_CHANGES = [("distance", "fmm"), ("n_centers", 21), ("sampling", "random"),
                      ("sphere_method", "skeleton"), ("grid_resolution", 26),
                      ("radius_factor", 0.8), ("max_overlap", 0.4), ("min_sphere_radius", 0.01),
                      ("max_spheres", 30), ("min_spheres", 10), ("sphere_coverage", 0.8), ("seed", 3), ("proxy_threshold", 100),
                      ("proxy_size", 50)]
CHEAP = dict(n_centers=20, grid_resolution=24, max_spheres=40)


@pytest.fixture(scope="module")
def warm(tmp_path_factory):
    """A cache folder holding one Euclidean entry of a small capsule."""
    folder = tmp_path_factory.mktemp("cache")
    V, F = capsule(count=(10, 10))
    assert not Deformer(V, F, IRBFParams(**CHEAP), cache=folder).cache_hit
    return folder, V, F


@pytest.mark.parametrize("name, value", PRECOMPUTE_CHANGES)
def test_every_precompute_setting_misses_the_cache(warm, tmp_path, name, value):
    folder, V, F = warm
    assert {n for n, _ in PRECOMPUTE_CHANGES} == set(IRBFParams.PRECOMPUTE_KEYS)
    local = tmp_path / "c"
    local.mkdir()
    for entry in folder.glob("*.npz"):
        (local / entry.name).write_bytes(entry.read_bytes())
    assert Deformer(V, F, IRBFParams(**CHEAP), cache=local).cache_hit
    changed = Deformer(V, F, IRBFParams(**{**CHEAP, name: value}), cache=local)
    assert not changed.cache_hit, f"changing {name} reused the entry of another setting"
    assert getattr(changed.params, name) == value


def test_a_density_misses_the_cache(warm, tmp_path):
    _, V, F = warm
    params = IRBFParams(**CHEAP, sampling="adaptive")
    one = np.ones(V.shape[0])
    assert not Deformer(V, F, params, density=one, cache=tmp_path).cache_hit
    assert Deformer(V, F, params, density=one, cache=tmp_path).cache_hit
    other = one.copy()
    other[V[:, 2] > 0] = 4.0
    assert not Deformer(V, F, params, density=other, cache=tmp_path).cache_hit


@pytest.mark.parametrize("name, value", [("h", 0.3), ("rim_weight", 0.0), ("lam", 1e-6),
                                         ("kernel", "imq"), ("constraint_mode", "soft")])
def test_solve_settings_share_the_entry(warm, name, value):
    # They only change the basis or the solve: the precomputation is reused, not redone.
    folder, V, F = warm
    assert Deformer(V, F, IRBFParams(**{**CHEAP, name: value}), cache=folder).cache_hit


def test_an_fmm_entry_is_not_a_euclidean_one(tmp_path):
    # Through the fork, where the two differ most: the free prong stays with FMM only.
    from irbf_core.shapes import tuning_fork

    V, F = tuning_fork(subdivisions=2)
    params = dict(n_centers=60, grid_resolution=48)
    euclid = Deformer(V, F, IRBFParams(**params), cache=tmp_path)
    fmm = Deformer(V, F, IRBFParams(**params, distance="fmm"), cache=tmp_path)
    assert not fmm.cache_hit and fmm.distance.name == "fmm"
    P = V[::50]
    assert not np.allclose(fmm.distance(P), euclid.distance(P))


def test_a_second_method_reuses_the_shape_stage(tmp_path, mesh):
    # The grid, spheres and centres do not depend on the distance: a second method of the
    # same shape computes only its distances, and gets what a computation from scratch gets.
    V, F = mesh
    Deformer(V, F, IRBFParams(**{**PARAMS.to_dict(), "distance": "euclidean"}), cache=tmp_path)
    assert entry_path(tmp_path, V, F, shape_key).exists()
    second = Deformer(V, F, PARAMS, cache=tmp_path)
    assert not second.cache_hit
    assert "shape_cache_load" in second.timings and "spheres" not in second.timings
    fresh = precompute(V, F, PARAMS)
    for name in ("sphere_centers", "sphere_radii", "centers", "D_vertices", "D_plus", "D_minus"):
        assert np.array_equal(second.pre.to_arrays()[name], fresh.to_arrays()[name]), name


def test_the_grid_methods_share_their_voxel_domain(tmp_path, mesh, monkeypatch):
    # A method computes on the shape's grid, or on a coarser one within its voxel budget (Heat,
    # MVC). Methods on the same grid share one cached domain (and the vertices' inset points):
    # the later ones load what the first cached, and get what a computation from scratch gets.
    from irbf_core.distances import HeatDistance, MVCDistance

    V, F = mesh
    params = {m: IRBFParams(**{**PARAMS.to_dict(), "distance": m}) for m in ("mvc", "heat", "fmm")}
    first = Deformer(V, F, params["mvc"], cache=tmp_path)
    grid = first.pre.grid
    inside = int(grid.inside.sum())
    assert inside <= MVCDistance.DOMAIN_VOXELS == HeatDistance.DOMAIN_VOXELS
    keys = {m: domain_key(V, F, p, grid) for m, p in params.items()}
    assert keys["mvc"] == keys["heat"] == keys["fmm"]  # all three on the shape's own grid
    assert "domain" in first.timings
    assert load_entry(keys["heat"], tmp_path) is not None
    second = Deformer(V, F, params["heat"], cache=tmp_path)
    assert "domain_cache_load" in second.timings and "domain" not in second.timings
    fresh = precompute(V, F, params["heat"])
    for name in ("D_vertices", "D_plus", "D_minus"):
        assert np.array_equal(second.pre.to_arrays()[name], fresh.to_arrays()[name]), name
    third = Deformer(V, F, params["fmm"], cache=tmp_path)
    assert "domain_cache_load" in third.timings and "domain" not in third.timings
    # A grid beyond Heat's and MVC's budget: they share a coarser one, FMM keeps the shape's.
    for cls in (HeatDistance, MVCDistance):
        monkeypatch.setattr(cls, "DOMAIN_VOXELS", inside // 2)
    coarse = {m: domain_key(V, F, p, grid) for m, p in params.items()}
    assert coarse["mvc"] == coarse["heat"] != coarse["fmm"] == keys["fmm"]
    assert HeatDistance.make_domain(grid, first.pre.Vn, F).grid.inside.sum() < inside  # unit frame
    monkeypatch.undo()
    # Other centres keep the domain; a damaged domain entry is computed again, to the same
    # result.
    more = IRBFParams(**{**params["heat"].to_dict(), "n_centers": 41})
    assert domain_key(V, F, more, grid) == keys["heat"]
    path = tmp_path / f"{keys['heat']}.npz"
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    third = Deformer(V, F, more, cache=tmp_path)
    assert "domain" in third.timings and "domain_cache_load" not in third.timings
    assert np.array_equal(third.pre.D_vertices, precompute(V, F, more).D_vertices)
    assert "domain_cache_load" in Deformer(V, F, IRBFParams(**{**more.to_dict(), "n_centers": 42}),
                                           cache=tmp_path).timings


@pytest.mark.parametrize("damage", ["truncate", "foreign"])
def test_a_bad_shape_entry_is_computed_again(tmp_path, mesh, damage):
    V, F = mesh
    Deformer(V, F, IRBFParams(**{**PARAMS.to_dict(), "distance": "euclidean"}), cache=tmp_path)
    path = entry_path(tmp_path, V, F, shape_key)
    if damage == "truncate":
        path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
    else:
        np.savez(path, centers=np.zeros((3, 3)))
    d = Deformer(V, F, PARAMS, cache=tmp_path)
    assert "spheres" in d.timings and "shape_cache_load" not in d.timings
    assert np.array_equal(d.pre.D_vertices, precompute(V, F, PARAMS).D_vertices)


def _precompute_after(barrier, V, F, params, folder):
    barrier.wait()
    d = Deformer(V, F, params, cache=folder)
    return sorted(d.timings), d.pre.D_vertices


def test_two_processes_compute_a_shared_stage_once(tmp_path, mesh):
    # Two processes open one shape together (the editor's warming processes): one computes
    # the spheres and the voxel domain, the other waits for each under its entry's lock and
    # loads it. Both end with the same distances.
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    V, F = mesh
    context = multiprocessing.get_context("spawn")
    barrier = context.Manager().Barrier(2)
    with ProcessPoolExecutor(2, mp_context=context) as pool:
        runs = [pool.submit(_precompute_after, barrier, V, F, IRBFParams(**{**PARAMS.to_dict(), "distance": m}),
                            tmp_path) for m in ("fmm", "heat")]
        (first, D_fmm), (second, D_heat) = [r.result(timeout=300) for r in runs]
    stages = first + second
    assert stages.count("spheres") == 1 and stages.count("shape_cache_load") == 1
    assert stages.count("domain") == 1 and stages.count("domain_cache_load") == 1
    assert np.array_equal(D_fmm, Deformer(V, F, PARAMS, cache=False).pre.D_vertices)
    assert D_heat.shape == D_fmm.shape


def test_a_job_waiting_for_a_locked_stage_can_be_cancelled(tmp_path, mesh):
    # Another process holds the spheres' entry: the job waits, and a cancel still ends it.
    import threading

    from irbf_core.cache import entry_lock

    V, F = mesh
    outcome = []

    def job():
        try:
            Deformer(V, F, PARAMS, cache=tmp_path, progress=lambda fraction, stage: False)
        except Cancelled:
            outcome.append("cancelled")

    with entry_lock(shape_key(V, F, PARAMS), tmp_path):
        worker = threading.Thread(target=job, daemon=True)
        worker.start()
        worker.join(60)
        assert not worker.is_alive() and outcome == ["cancelled"]
