"""Precomputation time per interior distance, from file open to ready-to-solve, on real meshes.

    python benchmarks/distances.py [--meshes armadillo.obj,bunny.off] [--methods euclidean,fmm,heat,mvc]

Each row opens the file, builds the Deformer with the default settings (no cache), sets two
handles and factors: what a user waits for before the first drag. Then the same open through
a warm cache.
"""
from __future__ import annotations

import argparse
import tempfile
import time

from _survey import DATA, require_data


def main():
    from irbf_core import Deformer, Handle, IRBFParams, load_mesh

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--meshes", default="armadillo.obj")
    ap.add_argument("--methods", default="euclidean,fmm,heat,mvc")
    args = ap.parse_args()
    require_data()
    print(f"{'mesh':18s} {'method':10s} {'open..ready s':>13s} {'distances s':>11s} {'cached open s':>13s}")
    for mesh in args.meshes.split(","):
        for method in args.methods.split(","):
            with tempfile.TemporaryDirectory() as cache:
                t = time.perf_counter()
                V, F = load_mesh(DATA / "meshes" / mesh)
                d = Deformer(V, F, IRBFParams(distance=method), cache=cache)
                d.set_handles([Handle([0]), Handle([V.shape[0] - 1])])
                d._solver_data()
                total = time.perf_counter() - t
                distances = d.timings.get("distances", float("nan"))
                t = time.perf_counter()
                V, F = load_mesh(DATA / "meshes" / mesh)
                Deformer(V, F, IRBFParams(distance=method), cache=cache)
                cached = time.perf_counter() - t
            print(f"{mesh:18s} {method:10s} {total:13.2f} {distances:11.2f} {cached:13.2f}", flush=True)


if __name__ == "__main__":
    main()
