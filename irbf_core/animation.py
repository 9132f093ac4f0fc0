"""Keyframe animation of handles: keys, interpolation between them, and baking frames.

A key is the transforms of all handles at one time. Between two keys each handle's transform
is interpolated about its pivot (:func:`irbf_core.transforms.interpolate`: translation and
scale linearly, rotation by slerp); before the first key and after the last one it holds.
Baking solves every frame warm-started from the previous one, until the frame has converged;
a frame on a key is solved as ``irbf pose`` solves that pose (from the rest pose, rotations
seeded from the handles, :data:`KEY_ITERATIONS` iterations), so keys are exact: warm-started
local/global iterations converge irregularly, and a frame can look converged while it is still
1e-3 of the diagonal away.

Keys files (``irbf animate --keys``)::

    {"handles": [{"vertices": [i, ...]}, ...],
     "keys": [{"time": t, "transforms": [4x4 per handle, row-major]}, ...]}
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import IRBFError
from .transforms import interpolate

#: Iterations per solve while baking, and the most a frame may take to converge.
BAKE_CHUNK = 10
BAKE_MAX_ITERATIONS = 400
#: A frame has converged when its vertices (a sample) are estimated to be within this fraction
#: of the bounding-box diagonal of where the iterations lead.
BAKE_TOLERANCE = 1e-4
#: Vertices followed for the convergence test.
BAKE_SAMPLE = 512
#: Iterations of a frame that falls on a key, from the rest pose (those of ``irbf pose``).
KEY_ITERATIONS = 200


@dataclass
class Animation:
    """Keys of ``nh`` handles.

    Attributes
    ----------
    times : (k,) float64 array
        Increasing key times in seconds.
    transforms : (k, nh, 4, 4) float64 array
    pivots : (nh, 3) float64 array
        The point each handle turns about (its rest centroid).
    """

    times: np.ndarray
    transforms: np.ndarray
    pivots: np.ndarray

    def __post_init__(self):
        self.times = np.asarray(self.times, dtype=np.float64).reshape(-1)
        self.transforms = np.asarray(self.transforms, dtype=np.float64)
        self.pivots = np.asarray(self.pivots, dtype=np.float64).reshape(-1, 3)
        k = self.times.size
        if k == 0:
            raise IRBFError("an animation needs at least one key")
        if self.transforms.shape != (k, self.pivots.shape[0], 4, 4):
            raise IRBFError(f"keys need one 4x4 transform per handle ({self.pivots.shape[0]}); "
                            f"got shape {self.transforms.shape}")
        if not np.all(np.isfinite(self.times)) or np.any(np.diff(self.times) <= 0):
            raise IRBFError("key times must be finite and increasing")
        if not np.all(np.isfinite(self.transforms)):
            raise IRBFError("key transforms contain NaN or infinity")

    @property
    def start(self):
        return float(self.times[0])

    @property
    def end(self):
        return float(self.times[-1])

    def pose_at(self, t):
        """Transforms (nh, 4, 4) of the handles at time ``t``."""
        times = self.times
        if t <= times[0]:
            return self.transforms[0].copy()
        if t >= times[-1]:
            return self.transforms[-1].copy()
        j = int(np.searchsorted(times, t, side="right")) - 1
        u = (t - times[j]) / (times[j + 1] - times[j])
        A, B = self.transforms[j], self.transforms[j + 1]
        return np.array([interpolate(A[h], B[h], u, self.pivots[h]) for h in range(A.shape[0])])

    def frame_times(self, fps):
        """Times (nf,) of the frames at ``fps`` from the first key to the last, both included
        (a key at a whole frame falls on a frame)."""
        if not (np.isfinite(fps) and fps > 0):
            raise IRBFError(f"fps must be positive (got {fps})")
        count = int(np.floor((self.end - self.start) * fps + 1e-9)) + 1
        return self.start + np.arange(count) / float(fps)


def load_keys_json(path, V):
    """Handles (list of :class:`irbf_core.Handle`, identity transforms) and the
    :class:`Animation` of a keys file for the mesh vertices ``V`` (n, 3) (pivots: the handles'
    rest centroids); IRBFError naming the file on bad content."""
    from .handles import Handle, check_handles

    n_vertices = np.asarray(V).shape[0]
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise IRBFError(f"{path}: no such file") from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise IRBFError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("handles"), list) \
            or not isinstance(doc.get("keys"), list):
        raise IRBFError(f"{path}: expected an object with lists 'handles' and 'keys'")
    handles = []
    for k, item in enumerate(doc["handles"]):
        if not isinstance(item, dict) or "vertices" not in item:
            raise IRBFError(f"{path}: handle {k} needs a 'vertices' list")
        try:
            vertices = np.asarray(item["vertices"], dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise IRBFError(f"{path}: handle {k} has non-numeric vertices") from None
        if vertices.size and not np.all(vertices == np.round(vertices)):
            raise IRBFError(f"{path}: handle {k} has non-integer vertex indices")
        handles.append(Handle(vertices.astype(np.int64), name=str(item.get("name", ""))))
    check_handles(handles, n_vertices, source=str(path))
    if not doc["keys"]:
        raise IRBFError(f"{path}: needs at least one key")
    times, transforms = [], []
    for j, key in enumerate(doc["keys"]):
        try:
            times.append(float(key["time"]))
            T = np.asarray(key["transforms"], dtype=np.float64)
        except (KeyError, TypeError, ValueError):
            raise IRBFError(f"{path}: key {j} needs a time and numeric transforms") from None
        if T.shape != (len(handles), 4, 4):
            raise IRBFError(f"{path}: key {j} needs {len(handles)} 4x4 transforms (got shape {T.shape})")
        transforms.append(T)
    order = np.argsort(times, kind="stable")
    times = np.asarray(times)[order]
    if np.any(np.diff(times) <= 0):
        raise IRBFError(f"{path}: two keys share a time")
    transforms = np.asarray(transforms)[order]
    check = [Handle(h.vertices, T) for key in transforms for h, T in zip(handles, key)]
    check_handles(check, n_vertices, source=str(path))
    return handles, Animation(times, transforms, pivots_of(V, handles))


def pivots_of(V, handles):
    """Rest centroids (nh, 3) of the handles' vertices."""
    V = np.asarray(V, dtype=np.float64)
    return np.array([V[h.vertices].mean(axis=0) for h in handles]).reshape(-1, 3)


def solve_converged(deformer, tracker, diagonal, chunk=BAKE_CHUNK, max_iterations=BAKE_MAX_ITERATIONS,
                    tolerance=BAKE_TOLERANCE):
    """Solve in chunks of iterations until the tracked points are within ``tolerance`` of the
    diagonal of where the iterations lead; returns the iterations run.

    The distance left is estimated from the last two chunks' moves ``c1, c2`` as for a
    geometric sequence, ``c2 r / (1 - r)`` with ``r = c2 / c1``: a slow but steady drift is not
    taken for convergence.
    """
    before = tracker()
    done = 0
    last = None
    goal = tolerance * diagonal
    while done < max_iterations:
        deformer.solve(chunk)
        done += chunk
        now = tracker()
        move = float(np.max(np.linalg.norm(now - before, axis=1)))
        before = now
        if move <= 1e-3 * goal:
            break
        if last is not None and last > 0:
            rate = min(move / last, 0.999)
            if move * rate / (1.0 - rate) <= goal and move <= goal:
                break
        last = move
    return done


def bake(deformer, animation, fps, progress=None, **solve_options):
    """Frames of the animation: every frame's handle transforms set, solved warm-started from
    the previous frame until converged (:func:`solve_converged`), a key's frame from the rest
    pose like ``irbf pose``; evaluated exactly.

    Parameters
    ----------
    deformer : Deformer
        With its handles set (their transforms are overwritten).
    animation : Animation
    fps : float
    progress : callable or None
        ``progress(done, total)``.

    Returns
    -------
    times : (nf,) float64 array
    frames : (nf, n, 3) float32 array
    iterations : (nf,) int array
        Solver iterations each frame took.
    """
    times = animation.frame_times(fps)
    V = deformer.V
    diagonal = float(np.linalg.norm(np.ptp(V, axis=0)))
    step = max(1, V.shape[0] // BAKE_SAMPLE)
    tracker = deformer.point_tracker(V[::step])
    frames = np.empty((times.size, V.shape[0], 3), dtype=np.float32)
    iterations = np.zeros(times.size, dtype=np.int64)
    on_key = np.min(np.abs(times[:, None] - animation.times[None, :]), axis=1) <= 1e-9
    for f, t in enumerate(times):
        deformer.set_handle_transforms(animation.pose_at(t))
        if on_key[f]:
            deformer.reset_pose()
            deformer.solve(KEY_ITERATIONS)
            iterations[f] = KEY_ITERATIONS
        else:
            iterations[f] = solve_converged(deformer, tracker, diagonal, **solve_options)
        frames[f] = deformer.vertices()
        if progress is not None:
            progress(f + 1, times.size)
    return times, frames, iterations
