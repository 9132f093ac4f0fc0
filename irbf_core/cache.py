"""On-disk cache of the precomputation (interior, spheres, centres, distances).

An entry is one ``.npz`` of plain arrays (no pickles: opening a foreign file cannot run code),
named by a key made of the mesh's content, the precomputation parameters and
:data:`CACHE_VERSION`. A digest of the arrays is stored beside them and checked on load, so a
truncated, foreign or stale entry is detected, ignored and rebuilt. The folder follows the
platform's convention (``platformdirs.user_cache_dir``), or ``$IRBF_CACHE_DIR``.
"""
from __future__ import annotations

import hashlib
import io
import json
import os
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from .mesh_io import atomic_write, mesh_hash
from .version import __version__

#: Bump when the cached arrays change meaning; old entries then stop matching.
CACHE_VERSION = 16


def cache_dir():
    """The cache folder (not created)."""
    env = os.environ.get("IRBF_CACHE_DIR")
    if env:
        return Path(env)
    import platformdirs

    return Path(platformdirs.user_cache_dir("irbf-editor", appauthor=False))


def cache_key(V, F, params: dict):
    """Hex key of a mesh (n, 3), (f, 3) and the parameters that shape the precomputation."""
    h = hashlib.sha256()
    h.update(mesh_hash(V, F).encode())
    h.update(json.dumps(params, sort_keys=True).encode())
    h.update(f"{__version__}/{CACHE_VERSION}".encode())
    return h.hexdigest()[:40]


def _digest(arrays):
    h = hashlib.sha256()
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(name.encode())
        h.update(str(a.dtype).encode())
        h.update(str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()


def save_entry(key, arrays, folder=None):
    """Store a dict of arrays under ``key`` atomically; returns the path (None on failure:
    a cache that cannot be written must never stop the work)."""
    folder = Path(folder) if folder else cache_dir()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        buffer = io.BytesIO()
        payload = dict(arrays)
        payload["__digest__"] = np.array(_digest(arrays))
        payload["__key__"] = np.array(key)
        np.savez(buffer, **payload)
        path = folder / f"{key}.npz"
        atomic_write(path, buffer.getvalue())
        return path
    except OSError:
        return None


@contextmanager
def entry_lock(key, folder=None, poll=None):
    """Hold the lock of entry ``key`` while it is computed, so that another process about to
    compute the same entry waits, then loads it, instead of computing it too (the editor's two
    warming processes start on one shape's shared voxel domain together).

    An advisory lock on ``<key>.lock`` (``fcntl.flock``): the system releases it when its holder
    ends, so a killed process never blocks another. ``poll()`` is called about every 50 ms
    while waiting; it may raise (a cancelled job). Where there is no ``fcntl`` (Windows) or the
    folder cannot be written, no lock is taken and the work goes on unlocked.
    """
    try:
        import fcntl
    except ImportError:
        fcntl = None
    handle = None
    if fcntl is not None:
        folder = Path(folder) if folder else cache_dir()
        try:
            folder.mkdir(parents=True, exist_ok=True)
            handle = open(folder / f"{key}.lock", "a")
        except OSError:
            handle = None
    try:
        while handle is not None:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                break
            except BlockingIOError:
                if poll is not None:
                    poll()
                time.sleep(0.05)
            except OSError:  # a file system without locks
                break
        yield
    finally:
        if handle is not None:
            handle.close()  # releases the lock


def has_entry(key, folder=None):
    """Whether an entry is stored under ``key`` (not checked: :func:`load_entry` does that)."""
    return ((Path(folder) if folder else cache_dir()) / f"{key}.npz").exists()


def load_entry(key, folder=None):
    """The arrays stored under ``key``, or None when absent, unreadable, foreign or corrupt
    (a corrupt entry is deleted so it is rebuilt)."""
    folder = Path(folder) if folder else cache_dir()
    path = folder / f"{key}.npz"
    if not path.exists():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            arrays = {name: z[name] for name in z.files}
        digest = str(arrays.pop("__digest__"))
        stored_key = str(arrays.pop("__key__"))
        if stored_key != key or digest != _digest(arrays):
            raise ValueError("digest mismatch")
        return arrays
    except Exception:  # truncated zip, foreign file, missing fields: rebuild
        try:
            path.unlink()
        except OSError:
            pass
        return None
