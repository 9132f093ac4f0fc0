"""Opening and posing a large mesh: from file to ready, then a bend, per distance method.

    python benchmarks/large_meshes.py [--sizes 173k,1M] [--methods euclidean,fmm]
                                      [--support-faces 200000] [--proxy-threshold N]

The armadillos of ``benchmarks/_meshes.py`` (loop-subdivided above 43k vertices). Each row
builds the Deformer with the defaults (no cache), then poses the 60-degree bend of
``benchmarks/corpus.py`` (``_corpus.pose``) with 200 iterations and evaluates every vertex exactly.
Printed: the stages' seconds (``support`` is the decimation to the support surface; ``basis``
includes the proxies' rows, ``factor`` the constraint rows), whether the geometric steps ran on
a decimated support, the sphere count and the largest and 99.9th-percentile edge stretch.
``--support-faces`` sets :data:`irbf_core.precompute.SUPPORT_FACES` (a huge value: the mesh
itself); ``--proxy-threshold 1`` displays any mesh through proxies.
"""
from __future__ import annotations

import argparse
import tempfile
import time

from _corpus import pose
from _meshes import scaled_armadillo


def main():
    import irbf_core.precompute as precompute
    from irbf_core import Deformer, IRBFParams
    from irbf_core.metrics import stretch_summary

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="1M")
    ap.add_argument("--methods", default="euclidean,fmm")
    ap.add_argument("--support-faces", type=int, default=precompute.SUPPORT_FACES)
    ap.add_argument("--proxy-threshold", type=int, default=None)
    args = ap.parse_args()
    precompute.SUPPORT_FACES = args.support_faces
    stages = ["support", "volume", "spheres", "centers", "proxy", "distances", "basis", "factor"]
    print(f"{'mesh':6s} {'method':9s} {'surface':8s} {'open s':>7s} "
          + " ".join(f"{s:>9s}" for s in stages)
          + f" {'pose s':>7s} {'spheres':>7s} {'max':>6s} {'p99.9':>6s}")
    for size in args.sizes.split(","):
        V, F = scaled_armadillo(size)
        handles = pose(V, "bend60")
        for method in args.methods.split(","):
            params = IRBFParams(distance=method)
            if args.proxy_threshold is not None:
                params.proxy_threshold = args.proxy_threshold
            with tempfile.TemporaryDirectory() as cache:
                t = time.perf_counter()
                d = Deformer(V, F, params, cache=cache)
                d.set_handles(handles)
                d._solver_data()
                opened = time.perf_counter() - t
                t = time.perf_counter()
                d.solve(200)
                U = d.vertices()
                posed = time.perf_counter() - t
            stretch = stretch_summary(V, U, F)
            surface = "support" if d.pre.support_V is not None else "mesh"
            print(f"{size:6s} {method:9s} {surface:8s} {opened:7.1f} "
                  + " ".join(f"{d.timings.get(s, float('nan')):9.1f}" for s in stages)
                  + f" {posed:7.1f} {len(d.spheres):7d} {stretch['max_edge_stretch']:6.2f} "
                  f"{stretch['p999_edge_stretch']:6.3f}", flush=True)


if __name__ == "__main__":
    main()
