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


def pose_metrics(V, U, F, handles):
    from irbf_core.metrics import max_constraint_error, volume_ratio

    return {"volume_ratio": volume_ratio(V, U, F), "max_constraint_error": max_constraint_error(V, U, handles)}


def timed(fn, *args, repeat=1, **kwargs):
    """(result, median seconds) of ``repeat`` calls."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn(*args, **kwargs)
        times.append(time.perf_counter() - t)
    return out, float(np.median(times))
