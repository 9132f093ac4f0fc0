"""The display of every vertex, every frame, from basis rows stored in 16 bits.

A frame's display is one product of the coefficients with every vertex's row of the basis,
``[x, y, z, 1, (phi W)(v)]``. It reads the whole (K, n) block of rows and does three
multiply-adds per value read, so memory bandwidth sets its time: 24 MB a frame in float32 on the
armadillo. The RBF rows are stored as int16 with one scale per row instead (half the bytes), the
scale folded into the coefficients, and the affine rows stay float32, so an affine map is drawn
exactly. The rounding is at most half a step per row, so a vertex is off by at most
``0.5 sum_k |X_k| scale_k`` (``tests/test_display.py``); on the armadillo bent by 60 degrees the
worst vertex was 4.5e-5 of the diagonal off (docs/changelog.md, 2026-12-17), a twentieth of a
pixel when the shape fills a 1000-pixel window. Saved meshes, constraint rows and what measures
the posed shape use the float32 rows.
"""
from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

import numba
import numpy as np

from .threads import numba_on_every_core, parallel_calls_are_safe

#: Largest magnitude of the int16 codes.
CODE_MAX = 32767
#: Codes from this size up may be read by every core, each core a contiguous share of the
#: vertices (its share of the output then stays in its own cache), when :class:`PathChooser`
#: measures that faster. Whether it is depends on the other core, not on the size alone
#: (docs/changelog.md, 2026-12-25; one pass over random codes, median / 90th percentile):
#: idle, 12 MB 0.66 / 0.91 ms on one core against 0.33 / 0.43 on two, 21 MB 2.11 / 2.39
#: against 0.91 / 1.15; beside one busy process 0.83 / 1.29 against 0.68 / 8.06 and 1.86 / 2.27
#: against 1.06 / 5.03, where the second core's share waits for the busy one's time slice.
#: Below this size the hand-off costs what it saves: inside a frame, whose solve leaves the
#: second core's thread asleep, the armadillo's 12 MB took 0.85-0.87 ms on either path idle,
#: and the probes of the slower one raised the worst frame from 4.3-7.4 ms to 6.7-14.9 ms.
PARALLEL_CODE_BYTES = 20_000_000


class PathChooser:
    """Serial or parallel for a pass repeated every frame, by the recent times of each: the
    path whose last ``window`` times have the lower mean (so a pass that sometimes waits for a
    busy core counts its waits). Every ``probe_every``-th call takes the other path, and while
    such probes come out faster than the preferred path's mean, the next call probes again:
    a change of the machine's load turns the choice within a few frames. Until each path has
    ``warmup`` times, they alternate.
    """

    def __init__(self, window=8, probe_every=32, warmup=3):
        self.times = {False: deque(maxlen=window), True: deque(maxlen=window)}
        self.probe_every, self.warmup = int(probe_every), int(warmup)
        self.calls = 0
        self._preferred = self._probing = None
        self._follow = False

    def parallel(self):
        """Whether the next call should take the parallel path."""
        self.calls += 1
        serial, parallel = self.times[False], self.times[True]
        if len(serial) < self.warmup or len(parallel) < self.warmup:
            self._preferred = self._probing = None
            return len(parallel) < len(serial)
        self._preferred = bool(np.mean(parallel) < np.mean(serial))
        self._probing = self._follow or self.calls % self.probe_every == 0
        return self._preferred != self._probing

    def record(self, parallel, seconds):
        """The time of the call just made on ``parallel``."""
        preferred = self.times[bool(self._preferred)]
        self._follow = bool(self._probing and self._preferred is not None
                            and parallel != self._preferred and seconds < np.mean(preferred))
        self.times[bool(parallel)].append(float(seconds))


@dataclass
class QuantizedRows:
    """The display rows of :func:`quantize_rows`.

    Attributes
    ----------
    affine : (4, n) float32 array
        Rows ``x, y, z, 1`` of every vertex.
    codes : (r, n) int16 array
        RBF rows divided by ``scale`` and rounded.
    scale : (r,) float64 array
        Per row: its largest magnitude over ``CODE_MAX`` (1 for an all-zero row).
    """

    affine: np.ndarray
    codes: np.ndarray
    scale: np.ndarray

    @property
    def nbytes(self):
        return self.affine.nbytes + self.codes.nbytes + self.scale.nbytes


def quantize_rows(display_T, affine_rows=4):
    """16-bit display rows from float rows ``display_T`` (K, n): the first ``affine_rows``
    kept in float32, the rest coded per row. Returns :class:`QuantizedRows`."""
    display_T = np.asarray(display_T)
    rbf = display_T[affine_rows:]
    peak = np.abs(rbf).max(axis=1).astype(np.float64) if rbf.shape[1] else np.zeros(rbf.shape[0])
    scale = np.where(peak > 0, peak / CODE_MAX, 1.0)
    codes = np.empty(rbf.shape, dtype=np.int16)
    for k in range(rbf.shape[0]):  # row by row: no (r, n) float64 temporary
        codes[k] = np.rint(rbf[k] / scale[k]).astype(np.int16)
    return QuantizedRows(affine=np.ascontiguousarray(display_T[:affine_rows], dtype=np.float32),
                         codes=codes, scale=scale)


def quantized_positions(rows, X, paths=None):
    """Positions (n, 3) float32 of every vertex for coefficients X (K, 3) (affine rows first).

    Parameters
    ----------
    rows : QuantizedRows
    X : (K, 3) float array
    paths : PathChooser or None
        Kept by the caller across frames: from :data:`PARALLEL_CODE_BYTES` up it picks one core
        or every core by their measured times. None reads the rows on one core.
    """
    X = np.asarray(X, dtype=np.float64)
    k = rows.affine.shape[0]
    out = X[:k].T.astype(np.float32) @ rows.affine  # (3, n)
    coefficients = (X[k:] * rows.scale[:, None]).astype(np.float32)
    choose = (paths is not None and rows.codes.nbytes >= PARALLEL_CODE_BYTES
              and parallel_calls_are_safe())
    parallel = choose and paths.parallel()
    t = time.perf_counter()
    if parallel:
        with numba_on_every_core():
            _accumulate_shares(rows.codes, coefficients, out, numba.get_num_threads())
    else:
        _accumulate(rows.codes, coefficients, out)
    if choose:
        paths.record(parallel, time.perf_counter() - t)
    return out.T


#: Code rows summed per pass over the vertices: each pass reads and writes the (3, n) output
#: once for this many rows instead of once per row, which is what bounds a one-row-at-a-time
#: loop (armadillo, 135 rows, one thread: 4.2 -> 2.0 ms; docs/changelog.md, 2026-12-18). A
#: constant, so the compiler unrolls the rows and vectorises along the vertices.
ROWS_PER_PASS = 8


@numba.njit(cache=True)
def _accumulate(codes, coefficients, out):
    """``out (3, n) += coefficients^T codes``: ``ROWS_PER_PASS`` rows at a time summed in
    float32 and added to the output, then the remaining rows one by one."""
    r, n = codes.shape
    o0, o1, o2 = out[0], out[1], out[2]
    k = 0
    while k + ROWS_PER_PASS <= r:
        c = coefficients[k:k + ROWS_PER_PASS]
        rows = codes[k:k + ROWS_PER_PASS]
        for v in range(n):
            s0 = np.float32(0.0)
            s1 = np.float32(0.0)
            s2 = np.float32(0.0)
            for j in range(ROWS_PER_PASS):
                q = np.float32(rows[j, v])
                s0 += c[j, 0] * q
                s1 += c[j, 1] * q
                s2 += c[j, 2] * q
            o0[v] += s0
            o1[v] += s1
            o2[v] += s2
        k += ROWS_PER_PASS
    _accumulate_rest(codes, coefficients, out, k, 0, n)


@numba.njit(cache=True)
def _accumulate_rest(codes, coefficients, out, first, s, e):
    """Rows ``first:`` of the accumulation one by one, over vertices ``s:e``."""
    o0, o1, o2 = out[0, s:e], out[1, s:e], out[2, s:e]
    for k in range(first, codes.shape[0]):
        c0, c1, c2 = coefficients[k, 0], coefficients[k, 1], coefficients[k, 2]
        row = codes[k, s:e]
        for v in range(e - s):
            q = np.float32(row[v])
            o0[v] += c0 * q
            o1[v] += c1 * q
            o2[v] += c2 * q


@numba.njit(cache=True)
def accumulate_rows_range(rows, coefficients, out, s, e):
    """``out[:, s:e] (3, e - s) += coefficients^T rows[:, s:e]`` for rows (r, n) of any real
    type (16-bit codes, float32 rows) and float32 coefficients (r, 3): the same sums, in the
    same order per column, as :func:`_accumulate`. The kernel of the parallel passes, each
    thread a range of columns: there the rows are named one by one, because inside numba's
    parallel loops a loop over them is not unrolled and the columns' loop runs unvectorised,
    6x slower (alone, the named rows run 1.5x slower than :func:`_accumulate`'s loop)."""
    r = rows.shape[0]
    last = r - r % ROWS_PER_PASS
    o0, o1, o2 = out[0, s:e], out[1, s:e], out[2, s:e]
    for k in range(0, last, ROWS_PER_PASS):
        r0, r1, r2, r3 = rows[k, s:e], rows[k + 1, s:e], rows[k + 2, s:e], rows[k + 3, s:e]
        r4, r5, r6, r7 = rows[k + 4, s:e], rows[k + 5, s:e], rows[k + 6, s:e], rows[k + 7, s:e]
        c = coefficients[k:k + ROWS_PER_PASS]
        for v in range(e - s):
            q0, q1, q2, q3 = (np.float32(r0[v]), np.float32(r1[v]), np.float32(r2[v]),
                              np.float32(r3[v]))
            q4, q5, q6, q7 = (np.float32(r4[v]), np.float32(r5[v]), np.float32(r6[v]),
                              np.float32(r7[v]))
            o0[v] += (c[0, 0] * q0 + c[1, 0] * q1 + c[2, 0] * q2 + c[3, 0] * q3
                      + c[4, 0] * q4 + c[5, 0] * q5 + c[6, 0] * q6 + c[7, 0] * q7)
            o1[v] += (c[0, 1] * q0 + c[1, 1] * q1 + c[2, 1] * q2 + c[3, 1] * q3
                      + c[4, 1] * q4 + c[5, 1] * q5 + c[6, 1] * q6 + c[7, 1] * q7)
            o2[v] += (c[0, 2] * q0 + c[1, 2] * q1 + c[2, 2] * q2 + c[3, 2] * q3
                      + c[4, 2] * q4 + c[5, 2] * q5 + c[6, 2] * q6 + c[7, 2] * q7)
    _accumulate_rest(rows, coefficients, out, last, s, e)


@numba.njit(cache=True, parallel=True)
def _accumulate_shares(codes, coefficients, out, parts):
    """:func:`_accumulate` with the vertices cut into ``parts`` contiguous shares, one per
    thread (:func:`accumulate_rows_range`). Every vertex adds its rows in the same order, so
    the result is the same to the bit."""
    n = codes.shape[1]
    size = (n + parts - 1) // parts
    for p in numba.prange(parts):
        accumulate_rows_range(codes, coefficients, out, p * size, min(n, (p + 1) * size))
