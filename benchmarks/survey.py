"""The deformation survey (Botsch & Sorkine 2008): IRBF per distance method beside libigl's ARAP.

    python benchmarks/survey.py [--models bar,cylinder,cactus,plane] [--methods euclidean,fmm,heat,mvc]
                                [--figures docs/figures] [--arap-iterations 100] [--set h=0.1,...]

libigl's ARAP (``igl.arap_precomputation`` / ``igl.arap_solve``) runs on the same constraints
twice: started from the rest pose, and from a biharmonic solution (``igl.harmonic``, k = 2), as
a fair user would. Metrics per run: max constraint error (fraction of the diagonal), volume ratio
(solids), the surface ARAP energy of the result (cotangent spokes, best rotation per vertex,
relative to the rest edge energy), mean and max distance to the libigl result started from the
biharmonic solution (fraction of the diagonal), precompute and solve seconds. With
``--figures`` a picture per model (source | ARAP | IRBF per method) is rendered headless.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
from _render import render
from _survey import load_survey, parse_settings, require_data, surface_arap_energy


def arap_pose(V, F, handles, iterations, start="rest"):
    import igl

    b = np.concatenate([h.vertices for h in handles]).astype(np.int64)
    bc = np.vstack([h.targets(V) for h in handles])
    t = time.perf_counter()
    data = igl.ARAPData()
    data.max_iter = int(iterations)
    igl.arap_precomputation(V, F, 3, b.astype(np.int32), data)
    pre = time.perf_counter() - t
    if start == "biharmonic":
        U0 = V + igl.harmonic(V, F, b, bc - V[b], 2)
    else:
        U0 = V.copy()
    t = time.perf_counter()
    U = igl.arap_solve(bc, data, U0)
    return U, pre, time.perf_counter() - t


def irbf_pose(V, F, handles, method, iterations=200, settings=None):
    from irbf_core import Deformer, IRBFParams

    t = time.perf_counter()
    d = Deformer(V, F, IRBFParams(distance=method, **(settings or {})))
    pre = time.perf_counter() - t
    d.set_handles(handles)
    t = time.perf_counter()
    d.solve(iterations)
    U = d.vertices()
    return U, pre, time.perf_counter() - t


#: Per model, the direction the camera looks along (world, z up): the bar from a corner so
#: that its twist shows, the cylinder and the plane from the side their bend happens in, the
#: cactus across its arm (it is thin along x).
VIEWS = {
    "bar": (-1.0, 1.0, -0.35),
    "cylinder": (0.0, 1.0, -0.15),
    "cactus": (-1.0, 0.0, -0.15),
    "plane": (0.25, 1.0, -0.75),
}


def main():
    from irbf_core.metrics import bounding_box_diagonal, max_constraint_error, volume_ratio

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--models", default="bar,cylinder,cactus,plane")
    ap.add_argument("--methods", default="euclidean,fmm,heat,mvc")
    ap.add_argument("--arap-iterations", type=int, default=100)
    ap.add_argument("--figures", default=None, help="folder for one PNG per model")
    ap.add_argument("--set", default="", help="IRBFParams for every IRBF run, key=value,...")
    args = ap.parse_args()
    settings = parse_settings(args.set)
    require_data()
    print(f"{'model':9s} {'method':16s} {'error %':>8s} {'volume':>7s} {'ARAP E':>8s} "
          f"{'mean d %':>8s} {'max d %':>8s} {'pre s':>6s} {'solve s':>7s}")
    for model in args.models.split(","):
        V, F, handles = load_survey(model)
        diag = bounding_box_diagonal(V)
        solid = model != "plane"
        reference, pre, solve = arap_pose(V, F, handles, args.arap_iterations, "biharmonic")
        runs = [("ARAP biharmonic", reference, pre, solve)]
        U, pre, solve = arap_pose(V, F, handles, args.arap_iterations, "rest")
        runs.append(("ARAP rest", U, pre, solve))
        for method in args.methods.split(","):
            U, pre, solve = irbf_pose(V, F, handles, method, settings=settings)
            runs.append((f"IRBF {method}", U, pre, solve))
        for label, U, pre, solve in runs:
            d = np.linalg.norm(U - reference, axis=1) / diag
            vol = f"{volume_ratio(V, U, F):7.3f}" if solid else f"{'-':>7s}"
            print(f"{model:9s} {label:16s} {100 * max_constraint_error(V, U, handles):8.3f} {vol} "
                  f"{surface_arap_energy(V, U, F):8.4f} {100 * d.mean():8.3f} {100 * d.max():8.3f} "
                  f"{pre:6.2f} {solve:7.2f}", flush=True)
        if args.figures:
            render(Path(args.figures) / f"survey_{model}.png",
                   [("source", V)] + [(label, U) for label, U, _, _ in runs], F, VIEWS[model])


if __name__ == "__main__":
    main()
