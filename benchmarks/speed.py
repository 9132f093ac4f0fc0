"""Interactive frame time of IRBF against one iteration of libigl's ARAP, same mesh and handles.

    python benchmarks/speed.py [--meshes armadillo,armadillo-x4] [--frames 30]

A frame is what the editor does each time a gizmo moves: ``solve`` at 10 local/global iterations
(warm-started from the previous frame) plus evaluating every vertex for display. libigl's ARAP is
``igl.arap_precomputation`` / ``igl.arap_solve`` with ``max_iter = 1``. Handles: the lowest 3% of
the vertices (along the longest axis) stay put, the highest 3% move a little each frame.
``armadillo-x4`` is the armadillo after one loop subdivision (about 173k vertices).
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from _survey import DATA, require_data


def load(name):
    import igl

    from irbf_core import load_mesh

    V, F = load_mesh(DATA / "meshes" / "armadillo.obj")
    if name == "armadillo-x4":
        V, F = igl.loop(V, F)
    return V, F


def handle_sets(V):
    axis = int(np.argmax(np.ptp(V, axis=0)))
    lo, hi = np.quantile(V[:, axis], [0.03, 0.97])
    return np.flatnonzero(V[:, axis] <= lo), np.flatnonzero(V[:, axis] >= hi), axis


def moved(V, axis, k):
    """Handle transform of frame k: a growing sideways shift of 1% of the diagonal per frame."""
    T = np.eye(4)
    side = (axis + 1) % 3
    T[side, 3] = 0.01 * (k + 1) * float(np.linalg.norm(np.ptp(V, axis=0)))
    return T


def bench_irbf(V, F, frames):
    from irbf_core import Deformer, Handle

    fixed, moving, axis = handle_sets(V)
    t = time.perf_counter()
    d = Deformer(V, F)
    precompute = time.perf_counter() - t
    d.set_handles([Handle(fixed), Handle(moving, moved(V, axis, 0))])
    d.solve(10)  # compiles the kernels, factors
    solve, evaluate = [], []
    for k in range(frames):
        d.set_handles([Handle(fixed), Handle(moving, moved(V, axis, k))])
        t0 = time.perf_counter()
        d.solve(10)
        t1 = time.perf_counter()
        d.display_vertices()
        t2 = time.perf_counter()
        solve.append(t1 - t0)
        evaluate.append(t2 - t1)
    return {"precompute": precompute, "solve": float(np.median(solve)),
            "eval": float(np.median(evaluate)), "spheres": len(d.spheres), "centers": d.m}


def bench_arap(V, F, repeats=5):
    import igl

    fixed, moving, axis = handle_sets(V)
    b = np.concatenate([fixed, moving]).astype(np.int32)
    data = igl.ARAPData()
    data.max_iter = 1
    t = time.perf_counter()
    igl.arap_precomputation(V, F, 3, b, data)
    precompute = time.perf_counter() - t
    U = V.copy()
    times = []
    for k in range(repeats):
        T = moved(V, axis, k)
        bc = np.vstack([V[fixed], V[moving] @ T[:3, :3].T + T[:3, 3]])
        t = time.perf_counter()
        U = igl.arap_solve(bc, data, U)
        times.append(time.perf_counter() - t)
    return {"precompute": precompute, "iteration": float(np.median(times))}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--meshes", default="armadillo,armadillo-x4")
    ap.add_argument("--frames", type=int, default=30)
    args = ap.parse_args()
    require_data()
    header = (f"{'mesh':14s} {'vertices':>9s} {'spheres':>7s} {'IRBF pre s':>10s} {'solve10 ms':>10s} "
              f"{'eval ms':>8s} {'frame ms':>8s} {'ARAP pre s':>10s} {'ARAP it ms':>10s} {'frame/ARAP':>10s}")
    print(header)
    print("-" * len(header))
    for name in args.meshes.split(","):
        V, F = load(name)
        irbf = bench_irbf(V, F, args.frames)
        arap = bench_arap(V, F)
        frame = irbf["solve"] + irbf["eval"]
        print(f"{name:14s} {V.shape[0]:9d} {irbf['spheres']:7d} {irbf['precompute']:10.2f} "
              f"{1e3 * irbf['solve']:10.2f} {1e3 * irbf['eval']:8.2f} {1e3 * frame:8.2f} "
              f"{arap['precompute']:10.2f} {1e3 * arap['iteration']:10.1f} "
              f"{frame / arap['iteration']:10.3f}", flush=True)


if __name__ == "__main__":
    main()
