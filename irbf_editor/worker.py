"""Background precomputation.

* :class:`Precomputer`: Deformers built in one background thread (``concurrent.futures``), for
  the distance method in use (and the one shown beside it). A job can be cancelled (its
  progress callback then says stop), reports its progress, and hands back its Deformer or its
  error; the model shows both in the panel. Without a background it runs jobs at once (tests,
  scripts).
* :class:`Warmer`: the other distance methods precomputed ahead, into the on-disk cache, by
  :func:`irbf_core.warm_cache` in separate low-priority processes (``os.nice``, "spawn"
  start; :data:`WARM_PROCESSES`, each on its share of the cores, :func:`warm_threads`), so
  that switching to a ready method is a cache hit (the editor's model then loads it into
  memory while it is idle). Pending jobs are cancelled when the mesh or a precomputation
  parameter changes.
"""
from __future__ import annotations

import logging
import os
import threading
from concurrent.futures import Future, ProcessPoolExecutor, ThreadPoolExecutor
from dataclasses import dataclass, field

log = logging.getLogger("irbf_editor")

#: Niceness of the warming processes (higher is lower priority).
WARM_NICENESS = 10
#: Warming processes: one per core up to two (scikit-fmm and the heat solves use one core each).
WARM_PROCESSES = max(1, min(2, os.cpu_count() or 1))


def warm_threads(processes=None):
    """Threads each warming process may use (BLAS, OpenMP, numba): the cores shared out
    between the processes. More threads than that made the processes wait on each other
    (:mod:`irbf_core.threads`)."""
    processes = WARM_PROCESSES if processes is None else processes
    return max(1, (os.cpu_count() or 1) // max(1, processes))


def _message(exc):
    from irbf_core import IRBFError

    return str(exc) if isinstance(exc, IRBFError) else f"{type(exc).__name__}: {exc}"


@dataclass
class Job:
    """One precomputation.

    Attributes
    ----------
    tag : str
        What it is for ("main": the method in use; "compare": the one shown beside it).
    key : tuple
        :func:`irbf_editor.document.precompute_key` of its parameters.
    future : concurrent.futures.Future
        Gives the Deformer.
    progress : tuple of (float, str)
        Last reported fraction and stage.
    """

    tag: str
    key: tuple
    future: Future
    cancel_event: threading.Event = field(default_factory=threading.Event)
    progress: tuple = (0.0, "queued")

    def cancel(self):
        self.cancel_event.set()
        self.future.cancel()

    @property
    def cancelled(self):
        return self.cancel_event.is_set() or self.future.cancelled()

    @property
    def error(self):
        """One-line message of the job's failure, or '' (also while running, or cancelled)."""
        from irbf_core import Cancelled

        if not self.future.done() or self.future.cancelled():
            return ""
        exc = self.future.exception()
        if exc is None or isinstance(exc, Cancelled):
            return ""
        return _message(exc)

    def result(self):
        """The Deformer, or None (failed, cancelled or still running)."""
        if not self.future.done() or self.cancelled or self.future.exception() is not None:
            return None
        return self.future.result()


class Precomputer:
    """Builds Deformers off the GUI thread, one at a time, newest job per tag wins.

    Parameters
    ----------
    background : bool
        False runs every job at once in the caller's thread.
    """

    def __init__(self, background=True):
        self.background = background
        self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="irbf-precompute") \
            if background else None
        self._jobs = []

    def start(self, tag, key, V, F, params, density=None, cache=False, support=None):
        """Queue a precomputation of (V, F) with ``params`` (and a support surface for points
        that are not a mesh, :class:`irbf_core.Deformer`); an earlier job of the same tag is
        cancelled. Returns the :class:`Job`."""
        self.cancel(tag)
        job = Job(tag, key, Future())

        def report(fraction, stage):
            job.progress = (float(fraction), str(stage))
            return not job.cancel_event.is_set()

        def build():
            from irbf_core import Deformer, warm_kernels

            # The frame's compiled kernels are made ready while the user waits for the
            # precomputation anyway: the first drag then poses within a frame. After an install
            # they compile for seconds, shown as a stage of their own; a large mesh's display
            # passes only once the mesh is known to need them.
            warm_kernels(progress=lambda fraction: report(fraction, "kernels"), large_display=False)
            deformer = Deformer(V, F, params, progress=report, density=density, cache=cache,
                                support=support)
            if deformer.large_display:
                warm_kernels(progress=lambda fraction: report(fraction, "kernels"))
            return deformer

        if self._executor is None:
            try:
                job.future.set_result(build())
            except Exception as exc:
                job.future.set_exception(exc)
        else:
            job.future = self._executor.submit(build)
        self._jobs.append(job)
        return job

    def cancel(self, tag=None):
        """Cancel the jobs of ``tag`` (all jobs when None)."""
        for job in self._jobs:
            if tag is None or job.tag == tag:
                job.cancel()

    def running(self, tag):
        """The live (not cancelled) job of ``tag``, or None."""
        for job in reversed(self._jobs):
            if job.tag == tag and not job.cancelled:
                return job
        return None

    def any_running(self, tags=None):
        """Whether a job (of one of ``tags``, when given) is queued or running in the
        background thread."""
        return self._executor is not None and any(
            not j.future.done() and (tags is None or j.tag in tags) for j in self._jobs)

    def finished(self):
        """Jobs that ended since the last call (done or cancelled), oldest first."""
        done = [j for j in self._jobs if j.future.done()]
        self._jobs = [j for j in self._jobs if not j.future.done()]
        return done

    def wait(self, timeout=None):
        """Block until every queued job ended."""
        from concurrent.futures import wait

        wait([j.future for j in self._jobs], timeout=timeout)

    def shutdown(self):
        self.cancel()
        if self._executor is not None:
            self._executor.shutdown(wait=False, cancel_futures=True)


# ---------------------------------------------------------------------- the warming process
def _start_warming_process(niceness, threads):
    """Initializer of the warming process: run at low priority on ``threads`` threads, and end
    with the editor (a worker whose editor was killed, or never shut it down, would otherwise
    keep a core)."""
    import threading
    import time

    from irbf_core import limit_process_threads

    limit_process_threads(threads)
    try:
        os.nice(niceness)
    except (AttributeError, OSError):  # no os.nice on this platform: run as is
        pass
    parent = os.getppid()

    def watch():
        while True:
            time.sleep(2.0)
            if os.getppid() != parent:
                os._exit(0)

    threading.Thread(target=watch, daemon=True).start()


def _warm(V, F, params_dict, density, cache, support=None):
    """In the warming process: the precomputation of one method into the on-disk cache."""
    from irbf_core import IRBFParams, warm_cache

    return warm_cache(V, F, IRBFParams.from_dict(params_dict), cache=cache, density=density,
                      support=support)


class Warmer:
    """Precomputes other distance methods into the on-disk cache in low-priority processes.

    Parameters
    ----------
    cache : bool or path
        The cache the editor's Deformers read (True: the platform's folder).
    enabled : bool
        False does nothing (no cache to fill, or tests).
    niceness : int
    """

    def __init__(self, cache=True, enabled=True, niceness=WARM_NICENESS):
        self.cache = cache
        self.enabled = bool(enabled and cache)
        self.niceness = niceness
        self._executor = None
        self._futures = {}  # precompute key -> Future

    def _pool(self):
        if self._executor is None:
            import multiprocessing

            self._executor = ProcessPoolExecutor(
                max_workers=WARM_PROCESSES, mp_context=multiprocessing.get_context("spawn"),
                initializer=_start_warming_process,
                initargs=(self.niceness, warm_threads(WARM_PROCESSES)))
        return self._executor

    def schedule(self, key, V, F, params, density=None, support=None):
        """Queue the precomputation of ``params`` (key ``key``) unless it is queued or done."""
        if not self.enabled:
            return None
        known = self._futures.get(key)
        if known is not None and not known.cancelled() and \
                (not known.done() or known.exception() is None):
            return known
        cache = str(self.cache) if self.cache is not True else True
        future = self._pool().submit(_warm, V, F, params.to_dict(), density, cache, support)
        self._futures[key] = future
        log.info("warming %s in the background", params.distance)
        return future

    def status(self, key):
        """'ready', 'computing', 'queued', 'failed: ...' or '' (never scheduled)."""
        future = self._futures.get(key)
        if future is None or future.cancelled():
            return ""
        if future.running():
            return "computing"
        if not future.done():
            return "queued"
        exc = future.exception()
        return "ready" if exc is None else f"failed: {_message(exc)}"

    def cancel_pending(self):
        """Cancel jobs not started yet (one already running goes on to fill the cache)."""
        for key, future in list(self._futures.items()):
            if not future.done() and future.cancel():
                del self._futures[key]
        for key in [k for k, f in self._futures.items() if f.cancelled()]:
            del self._futures[key]

    def forget(self):
        """A new mesh: cancel what is pending and forget every status."""
        self.cancel_pending()
        self._futures.clear()

    def shutdown(self):
        """Cancel pending jobs and end the warming process (the editor is closing)."""
        if self._executor is None:
            return
        executor, self._executor = self._executor, None
        processes = list(getattr(executor, "_processes", {}).values())
        executor.shutdown(wait=False, cancel_futures=True)
        for process in processes:  # the process this Warmer started, by its handle
            if process.is_alive():
                process.terminate()
        self._futures.clear()
