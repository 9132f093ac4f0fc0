"""Thread use: the per-frame work runs on one thread, the precomputation on all of them.

The per-frame products are small (a few hundred by a few thousand). With more BLAS threads than
free cores they do not speed up; they wait: OpenBLAS workers spin for the cores a busy
neighbour (another program, or the editor's own background precomputation) holds, and a
140 x 140 Cholesky factorisation took 200 ms instead of 0.26 ms beside one busy process. So
everything a frame does (a new handle set's factorisation, the iterations, the display) runs
inside :func:`single_threaded`: BLAS limited to the calling thread (threadpoolctl) and numba's
parallel kernels to one thread, which also keeps the two thread pools from fighting.
Setting the limits costs about half a millisecond, so a frame sets them once: nested
:func:`single_threaded` blocks cost nothing. One exception: the display of a large mesh (through
proxies, or 16-bit rows from 20 MB up) streams tens of megabytes, so its numba passes run on
every core (:func:`numba_on_every_core`) while BLAS stays limited.

A process that shares the cores with others for its whole life (the editor's warming
processes) limits itself once (:func:`limit_process_threads`): two warming processes with two
threads each on two cores put FMM, MVC and Heat in the cache in 49.5 s, with one each in
37.8 s (the armadillo, docs/changelog.md, 2026-12-18).
"""
from __future__ import annotations

import contextlib
import os
import threading

_controller = None
_state = threading.local()


def _blas():
    global _controller
    if _controller is None:
        try:
            from threadpoolctl import ThreadpoolController
        except ImportError:  # without threadpoolctl the limits are not applied
            _controller = False
        else:
            _controller = ThreadpoolController()
    return _controller


@contextlib.contextmanager
def single_threaded():
    """Run the enclosed per-frame work on the calling thread only (BLAS and numba)."""
    import numba

    if getattr(_state, "depth", 0):  # inside another block: the limits are already set
        _state.depth += 1
        try:
            yield
        finally:
            _state.depth -= 1
        return
    controller = _blas()
    previous = numba.get_num_threads()
    numba.set_num_threads(1)
    _state.depth = 1
    try:
        if controller:
            with controller.limit(limits=1, user_api="blas"):
                yield
        else:
            yield
    finally:
        _state.depth = 0
        numba.set_num_threads(previous)


#: Environment variables the thread pools of libraries loaded later read when they start.
#: Not ``NUMBA_NUM_THREADS``: numba is loaded already, and it reads that variable again at
#: every compilation, where a value other than the one its threads started with raises (a
#: warming process then failed on any kernel its on-disk cache did not hold, as after an
#: install or an upgrade); its threads are limited by ``numba.set_num_threads``.
THREAD_ENVIRONMENT = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                      "BLIS_NUM_THREADS")


def limit_process_threads(threads):
    """Limit BLAS, OpenMP and numba to ``threads`` threads for the rest of the calling process
    (its calling thread, for numba): for a process that shares the cores with others all its
    life. Libraries already loaded are limited through threadpoolctl, those loaded later by
    the environment. Returns the number of threads."""
    import numba

    threads = max(1, int(threads))
    for name in THREAD_ENVIRONMENT:
        os.environ[name] = str(threads)
    # numba first: it starts its threading layer (OpenMP's pool among them), which is then
    # limited with the rest.
    numba.set_num_threads(min(threads, numba.config.NUMBA_NUM_THREADS))
    global _controller
    _controller = None  # the pools loaded so far, the threading layer's included
    controller = _blas()
    if controller:
        controller.limit(limits=threads)  # kept: the limits last as long as the process
    return threads


def parallel_calls_are_safe():
    """Whether numba's threading layer takes parallel kernels from two Python threads at once
    (the editor's frame and its background precomputation both run them). OpenMP and TBB do;
    the fallback ``workqueue`` layer aborts the process instead, and so does an unknown layer
    (no parallel kernel has run yet) count as unsafe."""
    import numba

    try:
        return numba.threading_layer() != "workqueue"
    except ValueError:
        return False


@contextlib.contextmanager
def numba_on_every_core():
    """Let numba's parallel kernels use every core, inside a :func:`single_threaded` block too
    (BLAS keeps its limit): for the display of a large mesh, whose passes stream tens of
    megabytes a frame. On a million vertices through proxies the frame took 79-81 ms with the
    display on one core and 46 ms on two; beside a busy process 85 ms against 71-79 ms, its
    worst frame 90-91 against 97-99 ms (docs/changelog.md, 2026-12-18). The small kernels of
    a frame stay on one thread, where waiting for a busy core costs more than the second core
    gives."""
    import numba

    previous = numba.get_num_threads()
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    try:
        yield
    finally:
        numba.set_num_threads(previous)
