"""The benchmark figures: every shape gets its own labelled panel, at one shared scale."""
import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT, capsule

pytest.importorskip("PIL")

RENDER = """
import sys
sys.path.insert(0, {bench!r})
import numpy as np
from pathlib import Path
from _render import render
V, F = np.load({mesh!r})["V"], np.load({mesh!r})["F"]
wide = V * [2.0, 1.0, 1.0]
render(Path({out!r}), [("source", V), ("wide", wide), ("small", 0.5 * V)], F, (0.0, 1.0, -0.1))
"""


def test_survey_figure_has_one_panel_per_shape_at_one_scale(tmp_path):
    V, F = capsule()
    mesh, out = tmp_path / "capsule.npz", tmp_path / "figure.png"
    np.savez(mesh, V=V, F=F)
    script = RENDER.format(bench=str(ROOT / "benchmarks"), mesh=str(mesh), out=str(out))
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300)
    if run.returncode != 0 and "EGL" in run.stderr:
        pytest.skip("headless OpenGL unavailable")
    assert run.returncode == 0, run.stderr[-2000:]
    from PIL import Image

    image = np.asarray(Image.open(out).convert("RGB")).astype(int)
    strip = 28
    ink = np.any(image[strip:] < 235, axis=2)  # shaded surface, below the label strip
    columns = ink.any(axis=0)
    # Runs of inked columns: one per panel, separated by white margins.
    edges = np.flatnonzero(np.diff(np.concatenate([[0], columns.astype(int), [0]])))
    runs = list(zip(edges[::2], edges[1::2]))
    assert len(runs) == 3
    heights = [np.flatnonzero(ink[:, a:b].any(axis=1)) for a, b in runs]
    tall = [h[-1] - h[0] for h in heights]
    # The half-size copy is drawn at the same scale: about half as tall as the source.
    assert 0.4 < tall[2] / tall[0] < 0.6
    # The copy stretched along x is twice as wide on screen.
    assert 1.8 < (runs[1][1] - runs[1][0]) / (runs[0][1] - runs[0][0]) < 2.2
    # Labels are drawn in the strip above every panel.
    label_ink = np.any(image[:strip] < 100, axis=2)
    assert all(label_ink[:, a:b].any() for a, b in runs)
