"""Armadillos from 5k to 1M vertices: decimated below its 43k vertices, loop-subdivided above.

The sizes are what a user meets: a scan decimated for speed, the original, and subdivided
versions standing in for the dense scans of today. Meshes are built once and kept under
``out/meshes`` (not in the repository: they are derived from ../shared/data).
"""
from __future__ import annotations

import numpy as np
from _survey import DATA, ROOT

#: name -> (decimated face count or None for the original, loop subdivisions)
SIZES = {
    "5k": (10_000, 0),
    "16k": (31_250, 0),
    "43k": (None, 0),
    "62k": (31_250, 1),
    "173k": (None, 1),
    "250k": (31_250, 2),
    "692k": (None, 2),
    "1M": (31_250, 3),
}


def scaled_armadillo(name):
    """(V, F) of the armadillo at size ``name`` (a key of :data:`SIZES`)."""
    import igl

    from irbf_core import load_mesh

    path = ROOT / "out" / "meshes" / f"armadillo-{name}.npz"
    if path.exists():
        with np.load(path) as a:
            return a["V"], a["F"]
    faces, levels = SIZES[name]
    V, F = load_mesh(DATA / "meshes" / "armadillo.obj")
    if faces is not None:
        V, F = igl.decimate(V, F, faces)[:2]
    for _ in range(levels):
        V, F = igl.loop(V, F)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez(path, V=V, F=F)
    return V, F
