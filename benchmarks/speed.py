"""Scaling study: IRBF frame and precompute time against one libigl ARAP iteration, 5k to 1M.

    python benchmarks/speed.py [--sizes 5k,16k,43k,62k,173k,250k,692k,1M] [--frames 30]
                               [--plot docs/scaling.png] [--no-arap]

Meshes are the armadillo decimated or loop-subdivided (``benchmarks/_meshes.py``). Every
measurement runs in its own process, so that its peak memory (resident set) is its own.

A frame is what the editor does each time a gizmo moves: ``solve`` at 10 local/global
iterations (warm-started from the previous frame) plus the display positions of every vertex,
inside the editor's thread limits (``single_threaded``: BLAS and the solve's kernels on one
thread; the display of a large mesh on every core: ``irbf_core.threads``).
Above 300k vertices the display goes through 25k proxies (``irbf_core/proxy.py``; its error is
printed by ``benchmarks/proxy_error.py``). libigl's ARAP is ``igl.arap_precomputation`` /
``igl.arap_solve`` with ``max_iter = 1``. Handles: the lowest 3% of the vertices (along the
longest axis) stay put, the highest 3% move by 1% of the diagonal each frame.
"""
from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time

import numpy as np
from _meshes import SIZES, scaled_armadillo
from _survey import ROOT, require_data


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


def bench_irbf(V, F, frames, proxy_threshold=None):
    from irbf_core import Deformer, Handle, IRBFParams, single_threaded

    fixed, moving, axis = handle_sets(V)
    t = time.perf_counter()
    params = IRBFParams() if proxy_threshold is None else IRBFParams(proxy_threshold=proxy_threshold)
    d = Deformer(V, F, params)
    precompute = time.perf_counter() - t
    d.set_handles([Handle(fixed), Handle(moving, moved(V, axis, 0))])
    d.solve(10)  # compiles the kernels, factors
    d.display_vertices()
    solve, evaluate = [], []
    transforms = [moved(V, axis, k) for k in range(frames)]
    for T in transforms:
        d.set_handles([Handle(fixed), Handle(moving, T)])
        with single_threaded():  # the thread limits of EditorModel.step
            t0 = time.perf_counter()
            d.solve(10)
            t1 = time.perf_counter()
            d.display_vertices()
            t2 = time.perf_counter()
        solve.append(t1 - t0)
        evaluate.append(t2 - t1)
    return {"precompute": precompute, "solve": float(np.median(solve)),
            "eval": float(np.median(evaluate)), "spheres": len(d.spheres), "centers": d.m,
            "proxies": 0 if d.proxy is None else int(d.proxy.ids.size)}


def bench_arap(V, F, repeats=3):
    import igl

    fixed, moving, axis = handle_sets(V)
    b = np.concatenate([fixed, moving]).astype(np.int64)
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


def child(kind, size, frames, proxy_threshold=None):
    """Run one measurement in this process and print it as JSON (with the peak memory)."""
    V, F = scaled_armadillo(size)
    result = bench_irbf(V, F, frames, proxy_threshold) if kind == "irbf" else bench_arap(V, F)
    result["vertices"] = int(V.shape[0])
    result["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    print(json.dumps(result))


def measure(kind, size, frames, proxy_threshold=None):
    extra = [] if proxy_threshold is None else ["--proxy-threshold", str(proxy_threshold)]
    out = subprocess.run([sys.executable, __file__, "--child", kind, size, "--frames", str(frames)]
                         + extra, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = [r["vertices"] for r in rows]
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4.2))
    left.loglog(n, [1e3 * r["frame"] for r in rows], "o-", label="IRBF frame (10 iterations + display)")
    left.loglog(n, [1e3 * r["eval"] for r in rows], ".--", label="IRBF display only")
    arap = [(r["vertices"], 1e3 * r["arap_iteration"]) for r in rows if "arap_iteration" in r]
    if arap:
        left.loglog(*zip(*arap), "s-", label="libigl ARAP, one iteration")
    left.axhline(1e3 / 30, color="gray", lw=0.8, ls=":", label="30 frames per second")
    left.set_xlabel("vertices")
    left.set_ylabel("ms")
    left.set_title("Per-frame time")
    left.legend(fontsize=8)
    left.grid(True, which="both", alpha=0.3)
    right.loglog(n, [r["precompute"] for r in rows], "o-", label="IRBF precompute (s)")
    right.loglog(n, [r["peak_mb"] / 1024 for r in rows], "^-", label="IRBF peak memory (GB)")
    arap_pre = [(r["vertices"], r["arap_precompute"]) for r in rows if "arap_precompute" in r]
    if arap_pre:
        right.loglog(*zip(*arap_pre), "s-", label="ARAP precompute (s)")
        right.loglog(*zip(*[(r["vertices"], r["arap_peak_mb"] / 1024) for r in rows
                            if "arap_peak_mb" in r]), "v-", label="ARAP peak memory (GB)")
    right.axhline(2.0, color="gray", lw=0.8, ls=":", label="2 GB")
    right.set_xlabel("vertices")
    right.set_title("Precompute and memory")
    right.legend(fontsize=8)
    right.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default=",".join(SIZES))
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--plot", default=None, help="write the plot (PNG) here")
    ap.add_argument("--no-arap", action="store_true", help="IRBF only")
    ap.add_argument("--proxy-threshold", type=int, default=None,
                    help="override IRBFParams.proxy_threshold (0: never use proxies)")
    ap.add_argument("--child", nargs=2, metavar=("KIND", "SIZE"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    require_data()
    if args.child:
        child(args.child[0], args.child[1], args.frames, args.proxy_threshold)
        return
    header = (f"{'mesh':5s} {'vertices':>9s} {'proxies':>7s} {'pre s':>6s} {'peak MB':>7s} "
              f"{'solve10 ms':>10s} {'eval ms':>7s} {'frame ms':>8s} {'fps':>5s} "
              f"{'ARAP pre s':>10s} {'ARAP MB':>7s} {'ARAP it ms':>10s} {'frame/ARAP':>10s}")
    print(header)
    print("-" * len(header))
    rows = []
    for size in args.sizes.split(","):
        scaled_armadillo(size)  # built once, outside the measured processes
        irbf = measure("irbf", size, args.frames, args.proxy_threshold)
        row = {**irbf, "frame": irbf["solve"] + irbf["eval"]}
        line = (f"{size:5s} {irbf['vertices']:9d} {irbf['proxies']:7d} {irbf['precompute']:6.1f} "
                f"{irbf['peak_mb']:7.0f} {1e3 * irbf['solve']:10.2f} {1e3 * irbf['eval']:7.2f} "
                f"{1e3 * row['frame']:8.2f} {1.0 / row['frame']:5.0f}")
        if not args.no_arap:
            arap = measure("arap", size, args.frames)
            row.update(arap_precompute=arap["precompute"], arap_iteration=arap["iteration"],
                       arap_peak_mb=arap["peak_mb"])
            line += (f" {arap['precompute']:10.1f} {arap['peak_mb']:7.0f} "
                     f"{1e3 * arap['iteration']:10.1f} {row['frame'] / arap['iteration']:10.3f}")
        print(line, flush=True)
        rows.append(row)
    if args.plot:
        plot(rows, ROOT / args.plot if not args.plot.startswith("/") else args.plot)
        print(f"plot: {args.plot}")


if __name__ == "__main__":
    main()
