"""Shared helpers for the benchmarks: where the survey data is and how to pose a model."""
from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
DATA = ROOT.parent / "shared" / "data"
SURVEY = DATA / "survey"
SOLIDS = ("bar", "cylinder", "cactus")


def require_data():
    if not SURVEY.is_dir():
        sys.exit(f"benchmark data not found at {DATA} (expected ../shared/data next to the repo)")


def load_survey(name):
    """(V, F, handles) of a survey model."""
    from irbf_core import load_mesh, load_sel_def

    V, F = load_mesh(SURVEY / f"{name}.off")
    handles = load_sel_def(SURVEY / f"{name}.sel", SURVEY / f"{name}.def", V.shape[0])
    return V, F, handles


def surface_arap_energy(V, U, F):
    """Relative ARAP energy of the surface: sum_i sum_j w_ij |(u_i - u_j) - R_i (v_i - v_j)|^2
    over cotangent spokes, R_i the best rotation per vertex, divided by sum w |v_i - v_j|^2."""
    import igl
    import scipy.sparse as sp

    from irbf_core.rotations import fit_rotations_svd

    L = sp.coo_matrix(igl.cotmatrix(V, F))
    off = L.row != L.col
    i, j, w = L.row[off], L.col[off], L.data[off]
    er, ed = V[i] - V[j], U[i] - U[j]
    C = np.zeros((V.shape[0], 3, 3))
    np.add.at(C, i, w[:, None, None] * ed[:, :, None] * er[:, None, :])
    R = fit_rotations_svd(C)
    r = ed - np.einsum("kab,kb->ka", R[i], er)
    return float(np.sum(w * np.einsum("ka,ka->k", r, r)) / np.sum(w * np.einsum("ka,ka->k", er, er)))


def pose_metrics(V, U, F, handles, solid=True):
    """Volume ratio (solids only, else NaN), max constraint error and surface ARAP energy."""
    from irbf_core.metrics import max_constraint_error, volume_ratio

    return {"volume_ratio": volume_ratio(V, U, F) if solid else float("nan"),
            "max_constraint_error": max_constraint_error(V, U, handles),
            "surface_arap": surface_arap_energy(V, U, F)}


def timed(fn, *args, repeat=1, **kwargs):
    """(result, median seconds) of ``repeat`` calls."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn(*args, **kwargs)
        times.append(time.perf_counter() - t)
    return out, float(np.median(times))


def parse_settings(text):
    """IRBFParams from ``"key=value,key=value"``: ints, floats, or names (``distance=fmm``)."""
    out = {}
    for item in filter(None, (text or "").split(",")):
        key, value = item.split("=")
        key, value = key.strip(), value.strip()
        try:
            out[key] = int(value) if value.lstrip("-").isdigit() else float(value)
        except ValueError:
            out[key] = value
    return out
