"""The timeline of a document: keys (handle transforms at a time), the pose at any time, and
the animation that ``irbf_core.bake`` turns into frames.

Functions on a :class:`~irbf_editor.document.Document`; the model records undo steps around
them. A handle's value at a time comes from the keys that hold it (interpolated about its
pivot, held before the first and after the last); a handle no key holds keeps its transform.
"""
from __future__ import annotations

import numpy as np

from irbf_core import Animation, IRBFError, interpolate

from .document import Key

#: Two key times closer than this are the same key.
TIME_EPSILON = 1e-6


def key_index(doc, time):
    """Index of the key at ``time`` or -1."""
    for j, key in enumerate(doc.keys):
        if abs(key.time - time) <= TIME_EPSILON:
            return j
    return -1


def add_key(doc, time):
    """Key every handle's transform at ``time`` (replacing a key already there); returns its
    index."""
    if not np.isfinite(time) or time < 0:
        raise IRBFError("a key needs a finite, non-negative time")
    if not doc.handles:
        raise IRBFError("add a handle before keying a pose")
    key = Key(float(time), {h.uid: h.transform.copy() for h in doc.handles})
    j = key_index(doc, time)
    if j >= 0:
        doc.keys[j] = key
    else:
        doc.keys.append(key)
        doc.keys.sort(key=lambda k: k.time)
    return key_index(doc, time)


def delete_key(doc, index):
    if not 0 <= index < len(doc.keys):
        raise IRBFError(f"no key {index} (there are {len(doc.keys)})")
    return doc.keys.pop(index)


def handle_transform_at(doc, handle, time):
    """The transform (4, 4) of ``handle`` at ``time`` from the keys that hold it."""
    held = [(k.time, k.transforms[handle.uid]) for k in doc.keys if handle.uid in k.transforms]
    if not held:
        return handle.transform.copy()
    times = np.array([t for t, _ in held])
    if time <= times[0]:
        return held[0][1].copy()
    if time >= times[-1]:
        return held[-1][1].copy()
    j = int(np.searchsorted(times, time, side="right")) - 1
    u = (time - times[j]) / (times[j + 1] - times[j])
    return interpolate(held[j][1], held[j + 1][1], u, handle.center)


def apply_time(doc, time):
    """Go to ``time``: the handles take their keyed transforms there."""
    doc.time = float(time)
    for h in doc.handles:
        if any(h.uid in k.transforms for k in doc.keys):
            h.transform = handle_transform_at(doc, h, time)


def animation(doc):
    """The :class:`irbf_core.Animation` of the document's keys over its handles (a handle a key
    lacks takes its value from the other keys at that time)."""
    if not doc.keys:
        raise IRBFError("no keys to animate: key a pose first")
    times = np.array([k.time for k in doc.keys])
    transforms = np.array([[k.transforms[h.uid] if h.uid in k.transforms
                            else handle_transform_at(doc, h, k.time) for h in doc.handles]
                           for k in doc.keys]).reshape(len(doc.keys), len(doc.handles), 4, 4)
    return Animation(times, transforms, np.array([h.center for h in doc.handles]).reshape(-1, 3))


def neighbour_key_time(doc, time, direction):
    """Time of the next key after ``time`` (direction +1) or the previous one (-1), or None."""
    times = [k.time for k in doc.keys]
    if direction > 0:
        later = [t for t in times if t > time + TIME_EPSILON]
        return min(later) if later else None
    earlier = [t for t in times if t < time - TIME_EPSILON]
    return max(earlier) if earlier else None


def time_range(doc):
    """(start, end) of the keys, (0, 0) without keys."""
    if not doc.keys:
        return 0.0, 0.0
    return doc.keys[0].time, doc.keys[-1].time
