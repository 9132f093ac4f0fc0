"""The editor's per-frame work without rendering, through the public API as the editor drives it,
beside libigl's ARAP measured in the same run.

    python benchmarks/editor_frame.py [--mesh armadillo.obj] [--frames 120] [--iterations 10]
                                      [--busy N] [--busy-kind python|blas] [--distance NAME]
                                      [--set fine_width=0.5,...] [--distortion]

A frame is what ``EditorModel.step`` does during a drag: move the handles
(``set_handle_transforms``), ``iterations`` warm-started local/global iterations and the display
positions of every vertex. An anchor holds the lowest 3% of the mesh along its longest axis and
a handle the highest 3%, moved 0.4% of the diagonal per frame. Every 20th frame the handle set
changes (a vertex more in the handle): that frame also refactors. Reported: the median and the
worst frame, the display's median share of a frame, the first frame after a new handle set
(median and worst), the very first frame after opening, and one iteration of libigl's ARAP
(``igl.arap_solve`` with ``max_iter = 1``) on the same mesh and constraints. ``--busy N`` runs
N busy neighbour processes for the whole measurement: a Python loop (one core each), or numpy
matrix products (``blas``: BLAS threads); ``--busy-niceness 10`` runs them at the priority of
the editor's warming processes. ``--distortion`` also times the heat map after each frame.
"""
from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import time

import numpy as np
from _survey import DATA, parse_settings, require_data

BUSY_PYTHON = "x = 0\nwhile True:\n    x = (x * 31 + 7) % 1000003\n"
BUSY_BLAS = "import numpy as np\na = np.random.rand(600, 600)\nwhile True:\n    a = a @ a\n    a /= np.abs(a).max()\n"


def busy_neighbours(count, kind, niceness=0):
    import subprocess
    import sys

    code = BUSY_BLAS if kind == "blas" else BUSY_PYTHON
    nice = (lambda: os.nice(niceness)) if niceness else None
    return [subprocess.Popen([sys.executable, "-c", code], preexec_fn=nice) for _ in range(count)]


def arap_iteration(V, F, handles, repeat=5):
    import igl

    b = np.concatenate([h.vertices for h in handles]).astype(np.int64)
    bc = np.vstack([h.targets(V) for h in handles])
    data = igl.ARAPData()
    data.max_iter = 1
    igl.arap_precomputation(V, np.asarray(F, dtype=np.int64), 3, b, data)
    U = V.copy()
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        U = igl.arap_solve(bc, data, U)
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def main():
    from irbf_core import (Deformer, Handle, IRBFParams, VertexStretch, load_mesh, single_threaded,
                           warm_kernels)

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mesh", default="armadillo.obj")
    ap.add_argument("--frames", type=int, default=120)
    ap.add_argument("--iterations", type=int, default=10)
    ap.add_argument("--distance", default="euclidean")
    ap.add_argument("--set", default="", help="other IRBFParams, key=value,... (fine_width=0.5)")
    ap.add_argument("--busy", type=int, default=0, help="busy neighbour processes")
    ap.add_argument("--busy-kind", choices=["python", "blas"], default="python")
    ap.add_argument("--busy-niceness", type=int, default=0,
                    help="niceness of the neighbours (10: as the editor's warming processes)")
    ap.add_argument("--distortion", action="store_true",
                    help="also the heat map's per-vertex stretch after each frame, as the editor "
                         "computes it with 'colour by distortion' on (timed apart)")
    args = ap.parse_args()
    require_data()
    V, F = load_mesh(DATA / "meshes" / args.mesh)
    warm_kernels()
    d = Deformer(V, F, IRBFParams.from_dict({"distance": args.distance, **parse_settings(args.set)}),
                 cache=True)
    axis = int(np.argmax(np.ptp(V, axis=0)))
    side = (axis + 1) % 3
    lo, hi = np.quantile(V[:, axis], [0.03, 0.97])
    anchor, tip = np.flatnonzero(V[:, axis] <= lo), np.flatnonzero(V[:, axis] >= hi)
    diag = float(np.linalg.norm(np.ptp(V, axis=0)))
    others = busy_neighbours(args.busy, args.busy_kind, args.busy_niceness)
    try:
        time.sleep(0.5 if others else 0.0)

        displays, distortions = [], []
        stretch = VertexStretch(V, F) if args.distortion else None

        def frame(T, handles=None):
            t = time.perf_counter()
            with single_threaded():  # as EditorModel.step: the thread limits set once a frame
                if handles is not None:
                    d.set_handles(handles)
                else:
                    d.set_handle_transforms([np.eye(4), T])
                d.solve(args.iterations)
                shown = time.perf_counter()
                d.display_vertices()
            end = time.perf_counter()
            displays.append(end - shown)
            if stretch is not None:  # EditorModel._update_distortion, after the timed step
                t_heat = time.perf_counter()
                stretch(d.display_vertices(precise=True))
                distortions.append(time.perf_counter() - t_heat)
            return end - t

        T = np.eye(4)
        first_open = frame(T, [Handle(anchor), Handle(tip, T)])
        frames, refactor = [], []
        extra = np.setdiff1d(np.arange(V.shape[0]), np.r_[anchor, tip])
        for f in range(args.frames):
            T = np.eye(4)
            T[side, 3] = 0.004 * (f + 1) * diag
            if f and f % 20 == 0:
                tip = np.append(tip, extra[f])  # a new handle set: refactor in this frame
                refactor.append(frame(T, [Handle(anchor), Handle(tip, T)]))
            else:
                frames.append(frame(T))
        arap = arap_iteration(V, F, [Handle(anchor), Handle(tip, T)])
    finally:
        for p in others:
            p.kill()
    frames, refactor = 1e3 * np.array(frames), 1e3 * np.array(refactor)
    if refactor.size == 0:  # fewer than 21 frames: no new handle set
        refactor = np.array([np.nan])
    print(f"{args.mesh} ({V.shape[0]} vertices), {args.distance}, {len(d.spheres)} spheres, "
          f"{args.iterations} iterations per frame, {args.busy} busy {args.busy_kind} neighbour(s) "
          f"at niceness {args.busy_niceness}, "
          f"{os.cpu_count()} cores")
    print(f"{'median frame':>14s} {'of it display':>14s} {'worst frame':>12s} "
          f"{'new set median':>15s} {'new set worst':>14s} {'first frame':>12s} {'ARAP it':>8s} "
          f"{'median / ARAP':>14s}")
    print(f"{np.median(frames):11.2f} ms {1e3 * np.median(displays):11.2f} ms "
          f"{frames.max():9.2f} ms {np.median(refactor):12.2f} ms {refactor.max():11.2f} ms "
          f"{1e3 * first_open:9.2f} ms {1e3 * arap:5.1f} ms {np.median(frames) / (1e3 * arap):14.3f}")
    if distortions:
        print(f"heat map (precise display and per-vertex stretch) after each frame: median "
              f"{1e3 * np.median(distortions):.2f} ms, worst {1e3 * np.max(distortions):.2f} ms")


if __name__ == "__main__":
    mp.freeze_support()
    main()
