"""Make docs/editor.png: the editor on its demo creature, headless, posed through the same
commands the mouse and keys trigger: three feet anchored, the head turned (L over the head
takes it whole), a front leg raised and the tail up, the rigidity spheres shown.

    python docs/screenshot.py [OUT.png]
"""
from pathlib import Path
import sys

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import polyscope as ps  # noqa: E402

from irbf_editor.app import build  # noqa: E402

out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parent / "editor.png"
view = build(["--no-cache", "--no-warm"], backend="openGL3_egl")
ps.set_window_size(1600, 900)
ps.set_frame_tick_limit_fps_mode("ignore_limits")
m = view.model
m.wait()


def ticks(n):
    for _ in range(n):
        ps.frame_tick()


def near(p):
    return m.V[np.argmin(np.linalg.norm(m.V - np.asarray(p), axis=1))]


ticks(3)
V = m.V
feet = V[:, 2] < 0.05
front = (V[:, 0] > 0.4) & (V[:, 1] < -0.2)
m.add_handle_vertices(np.flatnonzero(feet & ~front), anchor=True, name="three feet")
head = m.add_part_handle(near([1.45, 0.0, 1.98]))
leg = m.add_part_handle(near([0.8, -0.55, 0.0]))
tail = m.add_part_handle(near([-1.6, 0.0, 1.5]))
m.set_handle_fields(head, [-0.1, -0.3, 0.1], [0, -20, 45], [1, 1, 1])
m.set_handle_fields(leg, [0.35, -0.15, 0.5], [-30, -50, 0], [1, 1, 1])
m.set_handle_fields(tail, [-0.1, 0.1, 0.45], [20, 45, 0], [1, 1, 1])
m.select_handle(head)
m.set_display(show_spheres=True, sphere_transparency=0.3, gizmo_mode="rotate")
view.open_sections = {"File": False, "Handles": True, "Transform of the selected handle": True,
                      "Interior distance": False, "Display": False, "Stats": True}
ticks(60)
ps.look_at((2.2, -4.6, 2.4), (0.0, 0.0, 0.9))  # three quarters from the front
view.frame_shape()
m.update_stats()
ticks(4)
ps.screenshot(str(out), transparent_bg=False, include_UI=True)
print("wrote", out, m.stats)
