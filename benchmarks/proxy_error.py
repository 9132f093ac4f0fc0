"""What evaluating the display on a proxy costs in accuracy and buys in time.

    python benchmarks/proxy_error.py [--meshes 173k,692k,1M] [--proxies 25000,50000,100000]

A proxy size of 0 draws every vertex from its own 16-bit row (``irbf_core.display``), the
display below ``proxy_threshold``: ``--meshes 43k --proxies 0`` measures that rounding.

For every mesh and proxy size: the armadillo's lowest 3% of vertices stay put, the highest 3%
are rotated by 37 degrees and shifted by 15% of the diagonal (a large pose), 100 iterations.
The error is the distance between the per-frame display positions (proxy transfer, float32)
and the exact IRBF map of the same coefficients, as a fraction of the bounding-box diagonal;
"handle err" is how far the displayed handle is from its target (the solve's own residual is
part of it). The display time is the median over 10 frames of solve then display.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
from _meshes import scaled_armadillo
from _survey import require_data
from speed import handle_sets, moved


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--meshes", default="173k,692k,1M")
    ap.add_argument("--proxies", default="12500,25000,50000")
    args = ap.parse_args()
    require_data()
    from irbf_core import Deformer, Handle, IRBFParams

    header = (f"{'mesh':6s} {'vertices':>9s} {'proxies':>8s} {'eval ms':>8s} "
              f"{'err max':>9s} {'err p99':>9s} {'err mean':>9s} {'handle err':>10s}")
    print(header)
    print("-" * len(header))
    for name in args.meshes.split(","):
        V, F = scaled_armadillo(name)
        fixed, moving, axis = handle_sets(V)
        T = moved(V, axis, 15)
        c, s = 0.8, 0.6
        R = np.eye(3)
        i, j = (axis + 1) % 3, (axis + 2) % 3
        R[[i, i, j, j], [i, j, i, j]] = [c, -s, s, c]
        T[:3, :3] = R
        diag = float(np.linalg.norm(np.ptp(V, axis=0)))
        for size in [int(x) for x in args.proxies.split(",")]:
            d = Deformer(V, F, IRBFParams(proxy_threshold=1 if size else 0, proxy_size=max(size, 1)))
            d.set_handles([Handle(fixed), Handle(moving, T)])
            d.solve(100)
            times = []
            for _ in range(10):  # as in a frame: the solve, then the display
                d.solve(10)
                t = time.perf_counter()
                shown = d.display_vertices()
                times.append(time.perf_counter() - t)
            ms = 1e3 * float(np.median(times))
            exact = d.vertices()
            err = np.linalg.norm(shown - exact, axis=1) / diag
            target = V[moving] @ R.T + T[:3, 3]
            handle = np.linalg.norm(shown[moving] - target, axis=1).max() / diag
            print(f"{name:6s} {V.shape[0]:9d} {d.proxy.ids.size if d.proxy else V.shape[0]:8d} "
                  f"{ms:8.2f} {err.max():9.1e} {np.quantile(err, 0.99):9.1e} {err.mean():9.1e} "
                  f"{handle:10.1e}", flush=True)


if __name__ == "__main__":
    main()
