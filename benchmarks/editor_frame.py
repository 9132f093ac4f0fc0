"""The editor's per-frame work without rendering: ``EditorModel.step`` during a drag.

    python benchmarks/editor_frame.py [--mesh armadillo.obj] [--frames 60] [--iterations 5,10,20]

An anchor on the lowest 3% of the mesh, a handle on the highest 3%, moved a little each frame
like a gizmo drag; median milliseconds of the whole step (handle update, solve, evaluation of
every vertex for display) and how far the handle lags behind its target.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from _survey import DATA, require_data


def main():
    from irbf_editor import EditorModel

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mesh", default="armadillo.obj")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--iterations", default="5,10,20")
    args = ap.parse_args()
    require_data()
    print(f"{'mesh':16s} {'it/frame':>8s} {'step ms':>8s} {'solve ms':>8s} {'eval ms':>8s} "
          f"{'lag % diag':>10s}")
    for its in [int(x) for x in args.iterations.split(",")]:
        m = EditorModel(cache=False, background=False)
        m.open_mesh(DATA / "meshes" / args.mesh)
        m.iterations_per_frame = its
        V = m.V
        axis = int(np.argmax(np.ptp(V, axis=0)))
        lo, hi = np.quantile(V[:, axis], [0.03, 0.97])
        diag = float(np.linalg.norm(np.ptp(V, axis=0)))
        m.add_handle(V[np.argmin(V[:, axis])], hi - lo, anchor=True)
        m.handles[-1].vertices = np.flatnonzero(V[:, axis] <= lo)
        k = m.add_handle(V[np.argmax(V[:, axis])], 0.0)
        m.handles[k].vertices = np.flatnonzero(V[:, axis] >= hi)
        m._changed()
        m.settle()
        steps, solves, evals, lags = [], [], [], []
        side = (axis + 1) % 3
        for f in range(args.frames):
            T = np.eye(4)
            T[side, 3] = 0.004 * (f + 1) * diag  # 0.4% of the diagonal per frame
            m.set_handle_transform(k, T)
            t = time.perf_counter()
            m.step()
            steps.append(time.perf_counter() - t)
            solves.append(m.stats["solve_ms"])
            evals.append(m.stats["eval_ms"])
            h = m.handles[k]
            target = V[h.vertices] @ T[:3, :3].T + T[:3, 3]
            lags.append(np.linalg.norm(m.posed[h.vertices] - target, axis=1).max() / diag)
        print(f"{args.mesh:16s} {its:8d} {1e3 * np.median(steps):8.2f} {np.median(solves):8.2f} "
              f"{np.median(evals):8.2f} {100 * np.median(lags):10.3f}", flush=True)


if __name__ == "__main__":
    main()
