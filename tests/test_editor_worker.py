"""Background precomputation: the thread for the method in use (cancel, progress, errors) and
the low-priority process that gets the other distance methods ready in the cache."""
import os
import time

import numba
import numpy as np
import pytest
import threadpoolctl

from irbf_core import IRBFParams, save_mesh
from irbf_core.shapes import tuning_fork
from irbf_editor import EditorModel
from irbf_editor.document import precompute_key
from irbf_editor.worker import WARM_PROCESSES, Precomputer, Warmer, warm_threads


@pytest.fixture(scope="module")
def fork():
    return tuning_fork(subdivisions=2)


def opened_fork(fork, tmp_path, n_centers, warm_others):
    """An editor model in the background on the fork, its first method installed."""
    V, F = fork
    path = tmp_path / "fork.obj"
    save_mesh(path, V, F)
    m = EditorModel(params=IRBFParams(n_centers=n_centers), cache=tmp_path / "cache",
                    background=True, warm_others=warm_others)
    m.open_mesh(path)
    m.wait(120)
    return m


def test_a_thread_job_reports_progress_and_gives_its_deformer(fork):
    V, F = fork
    p = Precomputer(background=True)
    params = IRBFParams(n_centers=40)
    job = p.start("main", precompute_key(params), V, F, params)
    assert p.any_running()  # the view gives the thread part of each frame meanwhile
    p.wait(120)
    assert not p.any_running()
    (done,) = p.finished()
    d = done.result()
    assert done is job and d is not None and d.m == 40 and done.error == ""
    assert job.progress == (1.0, "basis")
    p.shutdown()


def test_a_newer_job_cancels_the_older_and_errors_are_one_line(fork):
    V, F = fork
    p = Precomputer(background=True)
    p.start("main", ("a",), V, F, IRBFParams(n_centers=40))
    p.start("main", ("b",), V, F, IRBFParams(n_centers=41))
    bad = V.copy()
    bad[0] = np.nan
    c = p.start("other", ("c",), bad, F, IRBFParams())
    p.wait(120)
    finished = {j.key: j for j in p.finished()}
    assert finished[("a",)].cancelled and finished[("a",)].result() is None
    assert finished[("b",)].result().m == 41
    assert "NaN" in c.error or "finite" in c.error, c.error
    assert "\n" not in c.error and c.result() is None
    p.shutdown()


def test_other_methods_warm_in_a_niced_process_and_switching_keeps_the_pose(fork, tmp_path):
    V, _ = fork
    m = opened_fork(fork, tmp_path, 60, warm_others=True)
    first = m.deformer
    assert first is not None and m.method_status("euclidean") == "in use"
    m.add_handle(V[np.argmin(V[:, 2])], 0.2, anchor=True)
    k = m.add_handle(V[np.argmax(V[:, 2] - 10 * V[:, 0])], 0.08)
    T = np.eye(4)
    T[1, 3] = 0.3
    m.set_handle_transform(k, T, record=True)
    m.settle()
    before = m.posed.copy()
    deadline = time.time() + 300
    while time.time() < deadline and m.method_status("fmm") != "ready":
        time.sleep(0.5)
    assert m.method_status("fmm") == "ready", m.method_status("fmm")
    pids = list(m.warmer._executor._processes)  # they have run jobs: their initializer ran
    assert 1 <= len(pids) <= WARM_PROCESSES
    for pid in pids:
        assert os.getpriority(os.PRIO_PROCESS, pid) >= os.getpriority(os.PRIO_PROCESS, 0) + 10
    # Each runs on its share of the cores: numba and every BLAS or OpenMP pool it loaded.
    assert m.warmer._executor.submit(numba.get_num_threads).result(60) == warm_threads()
    pools = m.warmer._executor.submit(threadpoolctl.threadpool_info).result(60)
    assert pools and all(pool["num_threads"] <= warm_threads() for pool in pools), pools
    m.set_distance("fmm")
    m.wait(120)  # a cache hit, in the thread
    assert m.deformer.params.distance == "fmm" and m.deformer.cache_hit
    m.step()  # adopt_pose: the first solve lands on the pose
    tip = m.handles[k].vertices
    assert np.allclose(m.posed[tip], before[tip], atol=0.01)
    m.set_distance("euclidean")  # kept in memory: at once, no job
    assert m.deformer is first and not m.busy()
    # Once idle, the thread loads what the warming processes cached: a switch is then at once.
    heat = precompute_key(IRBFParams(n_centers=60, distance="heat"))
    deadline = time.time() + 300
    while time.time() < deadline and heat not in m._deformers:
        m.step()
        m.poll()
        time.sleep(0.05)
    assert heat in m._deformers, m.method_status("heat")
    m.set_distance("heat")
    assert m.deformer.params.distance == "heat" and not m.busy()
    m.step()
    assert np.allclose(m.posed[tip], before[tip], atol=0.01)
    m.shutdown()


def test_pending_warm_jobs_are_cancelled(fork, tmp_path):
    V, F = fork
    w = Warmer(cache=tmp_path / "cache", enabled=True)
    keys = []
    for n in range(30, 30 + 2 * WARM_PROCESSES + 3):
        params = IRBFParams(n_centers=n, distance="fmm")
        keys.append(precompute_key(params))
        w.schedule(keys[-1], V, F, params)
    w.cancel_pending()
    # At most the running jobs and those already handed to the processes remain.
    assert sum(w.status(k) != "" for k in keys) <= 2 * WARM_PROCESSES + 1
    assert w.status(keys[-1]) == ""
    w.shutdown()
    assert w.status(keys[0]) == ""


def test_a_warmed_method_missing_from_the_cache_is_not_loaded_beside_the_window(fork, tmp_path):
    # "ready" with no entry (a cache that could not be written): loading it would compute the
    # whole method in the editor's thread, so the model leaves it to a switch.
    m = opened_fork(fork, tmp_path, 40, warm_others=False)
    m.warmer.status = lambda key: "ready"
    for _ in range(40):  # past the settling frames: idle
        m.step()
        m.poll()
    assert m.precomputer.running("preload") is None
    assert precompute_key(IRBFParams(n_centers=40, distance="fmm")) in m._not_cached
    m.shutdown()
