"""What the corpus benchmark and the quality tests share: the meshes, the poses (reproducible
from a seed), libigl's ARAP on the surface and over tetrahedra, and the distortion measures.

Poses, on the axes of the bounding box sorted by extent (a longest, b, c):

- ``bend30``, ``bend60``: the lowest 8% along a anchored, the highest 8% turned 30 / 60
  degrees about b through the anchor's centroid.
- ``bend90``: the same, 90 degrees about c.
- ``twist``: the lowest 8% anchored, the highest 8% turned 90 degrees about a through its own
  centroid.
- ``three``: the lowest 8% anchored, the highest 8% bent 45 degrees about c, and a third handle
  (the vertices within 4% of the diagonal of a vertex drawn from the middle band by the seed)
  moved by 8% of the diagonal along b.
"""
from __future__ import annotations

import time

import numpy as np
from _survey import DATA

POSES = ("bend30", "bend60", "bend90", "twist", "three")
#: The shared meshes, in a fixed order.
MESHES = ("armadillo.obj", "arm.obj", "beetle.off", "bumpy.off", "bunny.off", "cheburashka.off",
          "decimated-knight.off", "decimated-max.obj", "elephant.obj", "fertility.off",
          "homer.obj", "truck.obj")
SURVEY = ("bar", "cactus", "cylinder", "plane")


def rotation(axis, degrees):
    """3x3 rotation about a unit ``axis`` by ``degrees``."""
    k = np.asarray(axis, dtype=np.float64)
    k = k / np.linalg.norm(k)
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    a = np.deg2rad(degrees)
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def about(R, pivot):
    """4x4 of the rotation R about the point ``pivot``."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = pivot - R @ pivot
    return T


def axes(V):
    """Bounding-box axes sorted by extent, longest first: (a, b, c) indices."""
    return tuple(int(i) for i in np.argsort(np.ptp(V, axis=0))[::-1])


def pose(V, name, seed=0):
    """Handles (list of irbf_core.Handle) of pose ``name`` (one of :data:`POSES`) on ``V``."""
    from irbf_core import Handle

    a, b, c = axes(V)
    t = (V[:, a] - V[:, a].min()) / np.ptp(V[:, a])
    anchor, tip = np.flatnonzero(t < 0.08), np.flatnonzero(t > 0.92)
    pivot = V[anchor].mean(axis=0)
    e = np.eye(3)
    if name in ("bend30", "bend60"):
        T = about(rotation(e[b], 30 if name == "bend30" else 60), pivot)
        return [Handle(anchor, name="anchor"), Handle(tip, T, name="tip")]
    if name == "bend90":
        return [Handle(anchor, name="anchor"), Handle(tip, about(rotation(e[c], 90), pivot), name="tip")]
    if name == "twist":
        return [Handle(anchor, name="anchor"),
                Handle(tip, about(rotation(e[a], 90), V[tip].mean(axis=0)), name="tip")]
    if name == "three":
        diag = float(np.linalg.norm(np.ptp(V, axis=0)))
        band = np.flatnonzero((t > 0.4) & (t < 0.6))
        centre = V[np.random.default_rng(seed).choice(band)]
        middle = np.flatnonzero(np.linalg.norm(V - centre, axis=1) < 0.04 * diag)
        middle = np.setdiff1d(middle, np.r_[anchor, tip])
        T = np.eye(4)
        T[b, 3] = 0.08 * diag
        return [Handle(anchor, name="anchor"), Handle(tip, about(rotation(e[c], 45), pivot), name="tip"),
                Handle(middle, T, name="middle")]
    raise ValueError(f"unknown pose {name}")


def view(V):
    """(look direction, up axis) of a pose's picture: along b, the bends' rotation axis, a
    little from above c, with a drawn upwards."""
    a, b, c = axes(V)
    look = np.eye(3)[b] + 0.25 * np.eye(3)[c]
    return look, a


def stretch(V, U, F):
    """(max, 99.9th percentile) of the edge stretch ``max(|e'|/|e|, |e|/|e'|)``."""
    from irbf_core.metrics import stretch_summary

    s = stretch_summary(V, U, F)
    return s["max_edge_stretch"], s["p999_edge_stretch"]


def _arap(V, F_or_T, handles, iterations, energy=None):
    import igl

    b = np.concatenate([h.vertices for h in handles]).astype(np.int64)
    bc = np.vstack([h.targets(V) for h in handles])
    data = igl.ARAPData()
    data.max_iter = int(iterations)
    if energy is not None:
        data.energy = energy
    t = time.perf_counter()
    try:
        igl.arap_precomputation(V, F_or_T, 3, b, data)
    except RuntimeError:  # a part without constraints leaves libigl's system singular
        return None
    pre = time.perf_counter() - t
    t = time.perf_counter()
    U = igl.arap_solve(bc, data, V.copy())
    return U, pre, time.perf_counter() - t


def arap_surface(V, F, handles, iterations=100):
    """libigl's ARAP on the surface, started from rest: (U, precompute s, solve s), or None
    when libigl cannot solve it (a part with no constraint)."""
    return _arap(V, np.ascontiguousarray(F, dtype=np.int64), handles, iterations)


def tetrahedralize(V, F):
    """libigl's tetgen of a closed surface, keeping its vertices first: (TV, TT) or None when
    tetgen refuses the surface (open, self-intersecting)."""
    import igl.copyleft.tetgen as tetgen

    try:
        TV, TT, *_ = tetgen.tetrahedralize(np.ascontiguousarray(V, dtype=np.float64),
                                           np.ascontiguousarray(F, dtype=np.int64), flags="pq1.5YQ")
    except Exception:
        return None
    TV, TT = np.asarray(TV), np.asarray(TT, dtype=np.int64)
    if TT.shape[0] == 0 or TV.shape[0] < V.shape[0] or not np.allclose(TV[:V.shape[0]], V):
        return None
    return TV, TT


def arap_tets(V, F, handles, iterations=100, tets=None):
    """libigl's ARAP over tetrahedra (energy over elements) of the tetgen mesh of (V, F),
    started from rest: (U of the surface vertices, precompute s, solve s), or None."""
    import igl

    tets = tetrahedralize(V, F) if tets is None else tets
    if tets is None:
        return None
    TV, TT = tets
    result = _arap(TV, TT, handles, iterations, energy=igl.ARAP_ENERGY_TYPE_ELEMENTS)
    if result is None:
        return None
    U, pre, solve = result
    return U[:V.shape[0]], pre, solve


def load_corpus_mesh(name):
    """(V, F, handles or None) of a corpus entry: a shared mesh, ``survey/NAME`` (with its own
    pose), or ``quadruped:SEED`` / ``head:SEED`` / ``closed_head:SEED`` (generated)."""
    from irbf_core import load_mesh, load_sel_def

    if name.startswith("survey/"):
        model = name.split("/", 1)[1]
        V, F = load_mesh(DATA / "survey" / f"{model}.off")
        return V, F, load_sel_def(DATA / "survey" / f"{model}.sel", DATA / "survey" / f"{model}.def",
                                  V.shape[0])
    if ":" in name:
        from irbf_core.shapes import closed_head, open_head, quadruped

        kind, seed = name.split(":")
        make = {"quadruped": quadruped, "head": open_head, "closed_head": closed_head}
        if kind not in make:
            raise SystemExit(f"{name}: unknown generated shape (use {', '.join(make)}:SEED)")
        V, F = make[kind](int(seed))
        return V, F, None
    V, F = load_mesh(DATA / "meshes" / name)
    return V, F, None
