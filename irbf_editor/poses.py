"""The pose library of a document: named copies of the handles, applied later."""
from __future__ import annotations

import copy

import numpy as np

from irbf_core import IRBFError


def store_pose(doc, name):
    """Store the handles as pose ``name`` (replacing one of that name)."""
    name = str(name).strip()
    if not name:
        raise IRBFError("a pose needs a name")
    if not doc.handles:
        raise IRBFError("add a handle before storing a pose")
    doc.poses[name] = copy.deepcopy(doc.handles)
    return name


def apply_pose(doc, name):
    """Apply pose ``name``: its handles take their stored transforms (and anchor state);
    those the document no longer has (another region, deleted) are added back. Returns the
    number of handles set and added."""
    if name not in doc.poses:
        raise IRBFError(f"no pose named '{name}'")
    set_count = added = 0
    for stored in doc.poses[name]:
        k = doc.handle_index(stored.uid)
        if k >= 0 and np.array_equal(doc.handles[k].vertices, stored.vertices):
            doc.handles[k].transform = stored.transform.copy()
            doc.handles[k].anchor = stored.anchor
            set_count += 1
        else:
            h = copy.deepcopy(stored)
            if k >= 0:  # the uid now names another region: the copy gets a new one
                h.uid = doc.next_uid
                doc.next_uid += 1
            h.mirror = None
            doc.handles.append(h)
            added += 1
    doc.next_uid = max([doc.next_uid] + [h.uid + 1 for h in doc.handles])
    return set_count, added


def delete_pose(doc, name):
    if name not in doc.poses:
        raise IRBFError(f"no pose named '{name}'")
    del doc.poses[name]
