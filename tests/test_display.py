"""The 16-bit display rows: affine maps drawn exactly, rounding bounded by half a step per row,
and a real pose drawn within a small fraction of a pixel of the exact map."""
import numpy as np

from conftest import end_handles
from irbf_core import Handle
from irbf_core.display import CODE_MAX, quantize_rows, quantized_positions


def random_rows(seed=0, r=30, n=500):
    rng = np.random.default_rng(seed)
    rows = np.empty((4 + r, n), dtype=np.float32)
    rows[:3] = rng.uniform(-0.5, 0.5, size=(3, n))
    rows[3] = 1.0
    rows[4:] = rng.normal(scale=rng.uniform(0.01, 1.0, size=(r, 1)), size=(r, n))
    rows[-1] = 0.0  # a row that is zero everywhere codes to zeros, not NaN
    return rows


def test_codes_round_each_row_to_half_a_step():
    rows = random_rows()
    q = quantize_rows(rows)
    assert q.codes.dtype == np.int16 and np.abs(q.codes).max() <= CODE_MAX
    decoded = q.codes * q.scale[:, None]
    err = np.abs(decoded - rows[4:].astype(np.float64))
    assert np.all(err <= 0.5 * q.scale[:, None] * (1 + 1e-6) + 1e-12)
    assert np.all(q.codes[-1] == 0) and np.isfinite(q.scale).all()
    assert q.nbytes < 0.6 * rows.nbytes  # the point of it: about half the bytes a frame reads


def test_an_affine_map_is_drawn_exactly():
    rows = random_rows(1)
    X = np.zeros((rows.shape[0], 3))
    A = np.array([[0.8, -0.6, 0.0], [0.6, 0.8, 0.0], [0.0, 0.0, 1.3]])
    X[:3], X[3] = A.T, [0.1, -0.2, 0.3]
    shown = quantized_positions(quantize_rows(rows), X)
    expected = rows[:3].T.astype(np.float64) @ A.T + X[3]
    assert shown.dtype == np.float32 and shown.shape == (rows.shape[1], 3)
    assert np.abs(shown - expected).max() < 1e-6


def test_the_rbf_part_matches_the_float_product_within_the_rounding_bound():
    rows = random_rows(2)
    rng = np.random.default_rng(3)
    X = rng.normal(size=(rows.shape[0], 3))
    q = quantize_rows(rows)
    shown = quantized_positions(q, X)
    exact = (rows.T.astype(np.float64) @ X)
    bound = 0.5 * (np.abs(X[4:]) * q.scale[:, None]).sum(axis=0) + 1e-5 * np.abs(exact).max()
    assert np.all(np.abs(shown - exact) <= bound)


def test_a_bent_shape_is_drawn_within_a_tenth_of_a_pixel(capsule_deformer, capsule_mesh):
    V, F = capsule_mesh
    d = capsule_deformer  # shared: other tests leave their settings on it
    d.set_params(constraint_mode="auto")
    d.reset_pose()
    bottom, top = end_handles(V)
    c = V[bottom].mean(axis=0)
    angle = np.pi / 3
    R = np.array([[np.cos(angle), 0, np.sin(angle)], [0, 1, 0], [-np.sin(angle), 0, np.cos(angle)]])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, c - R @ c
    d.set_handles([Handle(bottom), Handle(top, T)])
    d.solve(60)
    diag = np.linalg.norm(np.ptp(V, axis=0))
    moved = np.linalg.norm(d.vertices() - V, axis=1).max()
    assert moved > 0.2 * diag  # a real bend, not the rest pose
    # 1e-4 of the diagonal: a tenth of a pixel when the shape fills a 1000-pixel window.
    assert np.abs(d.display_vertices() - d.vertices()).max() < 1e-4 * diag
    d.reset_pose()


def test_large_rows_are_read_by_every_core_with_the_same_result(monkeypatch):
    # Above PARALLEL_CODE_BYTES the vertices are cut into one share per core; each vertex
    # sums its rows in the same order, so the picture is the same to the bit, at any count.
    import numba

    import irbf_core.display as display

    rows = random_rows(4, r=43, n=10_001)  # eight-row passes and a rest; vertices no share count divides
    X = np.random.default_rng(5).normal(size=(rows.shape[0], 3))
    q = quantize_rows(rows)
    one_pass = quantized_positions(q, X)
    coefficients = (X[4:] * q.scale[:, None]).astype(np.float32)
    for parts in (1, 2, 3, 7):
        out = X[:4].T.astype(np.float32) @ q.affine
        display._accumulate_shares(q.codes, coefficients, out, parts)
        assert np.array_equal(out.T, one_pass)
    threads = []
    real = display._accumulate_shares

    def recording(*args):
        threads.append((numba.get_num_threads(), args[-1]))
        return real(*args)

    monkeypatch.setattr(display, "PARALLEL_CODE_BYTES", 0)
    monkeypatch.setattr(display, "_accumulate_shares", recording)
    from irbf_core import single_threaded

    monkeypatch.setattr(display, "parallel_calls_are_safe", lambda: True)
    paths = display.PathChooser()
    with single_threaded():  # inside a frame's limits, the large display still gets the cores
        serial, shared = quantized_positions(q, X, paths), quantized_positions(q, X, paths)
        assert numba.get_num_threads() == 1  # and the frame's limit is back after it
    assert threads == [(numba.config.NUMBA_NUM_THREADS, numba.config.NUMBA_NUM_THREADS)]
    assert np.array_equal(shared, one_pass) and np.array_equal(serial, one_pass)
    assert len(paths.times[False]) == 1 and len(paths.times[True]) == 1
    # Under a threading layer that cannot take two Python threads' kernels at once, or with
    # no chooser, the rows are read by the one-pass kernel.
    threads.clear()
    assert np.array_equal(quantized_positions(q, X), one_pass) and threads == []
    monkeypatch.setattr(display, "parallel_calls_are_safe", lambda: False)
    assert np.array_equal(quantized_positions(q, X, paths), one_pass) and threads == []


def test_the_display_takes_the_path_measured_faster_and_follows_a_change_of_load():
    from irbf_core.display import PathChooser

    paths = PathChooser(window=8, probe_every=16, warmup=3)
    cost = {False: 1.0, True: 3.0}  # the parallel pass waits for a busy core

    def frames(n):
        taken = []
        for _ in range(n):
            parallel = paths.parallel()
            paths.record(parallel, cost[parallel])
            taken.append(parallel)
        return np.array(taken)

    first = frames(6)
    assert first.sum() == 3  # both measured before either is trusted
    taken = frames(64)
    assert taken.sum() == 4  # the slower path only as a probe, every 16th call
    cost[True] = 0.4  # the other core is free again
    taken = frames(64)
    assert taken[:17].sum() >= 6  # a faster probe is followed by more: it turns within frames
    assert taken[-32:].sum() == 30  # the serial pass only as a probe now
    # A pass that is fast half the time and stalls the other half keeps the steady one.
    stalls = iter([0.5, 6.0] * 200)
    cost[False] = 1.0
    taken = []
    for _ in range(200):
        parallel = paths.parallel()
        paths.record(parallel, next(stalls) if parallel else 1.0)
        taken.append(parallel)
    assert sum(taken[-100:]) <= 15
