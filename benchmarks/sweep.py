"""Parameter sweep on the survey solids: volume ratio and constraint error per setting.

    python benchmarks/sweep.py --grid h=0.1,0.2,0.3 lam=1e-7,1e-6,1e-5 [--iterations 300]
                               [--models bar,cylinder,cactus,plane]

Precomputation parameters (n_centers, sphere_method, ...) and solve parameters (h, lam,
constraint_weight, weight_power, structure) may both be swept; a precomputation is shared by all
the solve settings that follow it. Prints one row per setting and model (volume ratio for solids,
max constraint error as a fraction of the diagonal, surface ARAP energy as in survey.py), then
the worst case per setting.
"""
from __future__ import annotations

import argparse
import itertools

from _survey import SOLIDS, load_survey, pose_metrics, require_data


def parse_grid(items):
    from irbf_core import IRBFParams

    defaults = IRBFParams()
    grid = {}
    for item in items:
        key, values = item.split("=", 1)
        kind = type(getattr(defaults, key))
        grid[key] = [kind(v) for v in values.split(",")]
    return grid


def main():
    from irbf_core import Deformer, IRBFParams

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--grid", nargs="*", default=[], help="key=v1,v2,... (IRBFParams fields)")
    ap.add_argument("--iterations", type=int, default=300)
    ap.add_argument("--models", default=",".join(SOLIDS))
    args = ap.parse_args()
    require_data()
    grid = parse_grid(args.grid)
    heavy = {k: v for k, v in grid.items() if k in IRBFParams.PRECOMPUTE_KEYS}
    light = {k: v for k, v in grid.items() if k not in IRBFParams.PRECOMPUTE_KEYS}
    models = {name: load_survey(name) for name in args.models.split(",")}
    print(f"{'setting':60s} {'model':9s} {'spheres':>7s} {'volume':>7s} {'error':>7s} {'ARAP E':>7s}")
    summary = []
    for heavy_values in itertools.product(*heavy.values()) if heavy else [()]:
        base = dict(zip(heavy, heavy_values))
        deformers = {}
        for name, (V, F, handles) in models.items():
            deformers[name] = Deformer(V, F, IRBFParams(**base))
        for light_values in itertools.product(*light.values()) if light else [()]:
            setting = {**base, **dict(zip(light, light_values))}
            label = " ".join(f"{k}={v}" for k, v in setting.items()) or "defaults"
            worst_vol, worst_err, worst_arap = 0.0, 0.0, 0.0
            for name, (V, F, handles) in models.items():
                d = deformers[name]
                d.set_params(**dict(zip(light, light_values)))
                d.reset_pose()
                d.set_handles(handles)
                d.solve(args.iterations)
                m = pose_metrics(V, d.vertices(), F, handles, solid=name in SOLIDS)
                if name in SOLIDS:
                    worst_vol = max(worst_vol, abs(m["volume_ratio"] - 1))
                worst_err = max(worst_err, m["max_constraint_error"])
                worst_arap = max(worst_arap, m["surface_arap"])
                print(f"{label:60s} {name:9s} {len(d.spheres):7d} {m['volume_ratio']:7.3f} "
                      f"{m['max_constraint_error']:7.4f} {m['surface_arap']:7.4f}", flush=True)
            summary.append((worst_vol, worst_err, worst_arap, label))
    print("\nworst |volume - 1|, constraint error and surface ARAP energy per setting, best first:")
    for worst_vol, worst_err, worst_arap, label in sorted(summary):
        print(f"  {worst_vol:6.3f} {worst_err:7.4f} {worst_arap:7.4f}  {label}")


if __name__ == "__main__":
    main()
