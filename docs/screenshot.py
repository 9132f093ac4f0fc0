"""Make docs/editor.png: the editor on its demo, headless, posed through the same commands the
mouse triggers (an anchor on the hind legs, the head turned and a front leg raised).

    python docs/screenshot.py
"""
from pathlib import Path
import sys

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import polyscope as ps  # noqa: E402

from irbf_editor.app import build  # noqa: E402

view = build(["--no-cache"], backend="openGL3_egl")
ps.set_window_size(1600, 900)
ps.set_frame_tick_limit_fps_mode("ignore_limits")
m = view.model
m.wait()
V = m.V
for _ in range(3):
    ps.frame_tick()
feet = V[:, 2] < 0.2
front_leg = feet & (V[:, 0] > 0.4) & (V[:, 1] < -0.2)  # the leg facing the camera
m.add_handle(V[feet & ~front_leg].mean(axis=0), 0.0, anchor=True)
m.handles[-1].vertices = np.flatnonzero(feet & ~front_leg)  # three feet stay on the ground
m.add_handle(V[np.argmax(V[:, 0])], 0.3)
head = len(m.handles) - 1
m.add_handle(V[front_leg].mean(axis=0), 0.2)
leg = len(m.handles) - 1
for _ in range(3):
    ps.frame_tick()


def rot(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


moves = {head: (rot([0, 0, 1], 0.4), [-0.05, 0.15, 0.1]),
         leg: (rot([0, 1, 0], -0.5), [0.25, 0.0, 0.3])}
for k, (R, t) in moves.items():
    g, last = view.gizmos[k]
    for s in np.linspace(0, 1, 10)[1:]:
        G = last.copy()
        angle = np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1)) * s
        axis = [0, 0, 1] if k == head else [0, 1, 0]
        G[:3, :3] = rot(axis, angle if k == head else -angle) @ last[:3, :3]
        G[:3, 3] = last[:3, 3] + s * np.asarray(t)
        g.set_transform(G)
        for _ in range(6):
            ps.frame_tick()
    view.end_drag()
m.update_stats()
for _ in range(20):
    ps.frame_tick()
ps.frame_tick()
out = Path(__file__).resolve().parent / "editor.png"
ps.screenshot(str(out), transparent_bg=False, include_UI=True)
print("wrote", out, m.stats)
