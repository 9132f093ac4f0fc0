"""Choosing defaults by measurement: one setting against everything it must not break, on the
tuning set only (the shapes defaults may be chosen on; the rest of the corpus and the family
members from seed 1000 on are held out).

    python benchmarks/tune.py [--methods euclidean,fmm] [--grid lam=1e-8,1e-7 ...] [--quick]

The tuning set: the survey solids (volume ratio, constraint error), the armadillo, generated
quadrupeds 0-2, open head 0 and the thin-limbed quadruped of the tests (worst max and
99.9th-percentile edge stretch over bend60, bend90 and twist), the tuning fork and touching-parts
members 0-9 (leak of the free part, in % of the lift). Settings that change only the basis or the
solve share one precomputation per shape. Prints one row per method and setting.
"""
from __future__ import annotations

import argparse
import itertools

import numpy as np
from _corpus import pose, stretch
from _survey import SOLIDS, load_survey


def tuning_shapes(quick=False):
    from irbf_core import load_mesh
    from irbf_core.shapes import open_head, quadruped
    from _survey import DATA

    shapes = {}
    if (DATA / "meshes" / "armadillo.obj").exists():
        shapes["armadillo"] = load_mesh(DATA / "meshes" / "armadillo.obj")
    shapes["thin quadruped"] = quadruped(7, faces=12000, leg_radius=0.035, tail_radius=0.02)
    for seed in (0,) if quick else (0, 1, 2):
        shapes[f"quadruped {seed}"] = quadruped(seed)
    if not quick:
        shapes["head 0"] = open_head(0)
    return shapes


def leak_of(d, V, anchor, moved, other, lift, iterations=200):
    from irbf_core import Handle

    T = np.eye(4)
    T[:3, 3] = lift
    d.reset_pose()
    d.set_handles([Handle(anchor), Handle(moved, T)])
    d.solve(iterations)
    return float(np.linalg.norm(d.vertices()[other] - V[other], axis=1).max() / np.linalg.norm(lift))


def main():
    from irbf_core import Deformer, IRBFParams
    from irbf_core.metrics import max_constraint_error, volume_ratio
    from irbf_core.shapes import touching_parts, tuning_fork

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--methods", default="euclidean,fmm")
    ap.add_argument("--grid", nargs="*", default=[], help="key=v1,v2 (IRBFParams fields)")
    ap.add_argument("--iterations", type=int, default=200)
    ap.add_argument("--quick", action="store_true", help="fewer shapes and family members")
    ap.add_argument("--members", type=int, default=10)
    args = ap.parse_args()
    defaults = IRBFParams()
    grid = {}
    for item in args.grid:
        key, values = item.split("=", 1)
        grid[key] = [type(getattr(defaults, key))(v) for v in values.split(",")]
    heavy = [k for k in grid if k in IRBFParams.PRECOMPUTE_KEYS]
    survey = {name: load_survey(name) for name in SOLIDS}
    shapes = tuning_shapes(args.quick)
    V_fork, F_fork = tuning_fork(gap=0.02)
    fork = (V_fork, F_fork, np.flatnonzero(V_fork[:, 2] < 0.3),
            np.flatnonzero((V_fork[:, 2] > 1.45) & (V_fork[:, 0] < 0)),
            np.flatnonzero((V_fork[:, 2] > 1.45) & (V_fork[:, 0] > 0)), np.array([0.0, 0.3, 0.0]))
    members = [touching_parts(seed) for seed in range(3 if args.quick else args.members)]
    print(f"{'method':10s} {'setting':34s} {'vol dev':>7s} {'err %':>6s} {'max':>6s} {'med max':>7s} "
          f"{'p99.9':>6s} {'fork %':>6s} {'fam med %':>9s} {'fam max %':>9s}", flush=True)
    for method in args.methods.split(","):
        heavy_grid = [dict(zip(heavy, v)) for v in itertools.product(*[grid[k] for k in heavy])] or [{}]
        light = [k for k in grid if k not in heavy]
        for base in heavy_grid:
            params = IRBFParams(distance=method, **base)
            made = {}

            def deformer(key, V, F):
                if key not in made:
                    made[key] = Deformer(V, F, params)
                return made[key]

            for values in itertools.product(*[grid[k] for k in light]) or [()]:
                change = dict(zip(light, values))
                vol_dev, err, maxes, p999 = 0.0, 0.0, [], 0.0
                for name, (V, F, handles) in survey.items():
                    d = deformer(("survey", name), V, F)
                    d.set_params(**change)
                    d.reset_pose()
                    d.set_handles(handles)
                    d.solve(args.iterations)
                    U = d.vertices()
                    vol_dev = max(vol_dev, abs(volume_ratio(V, U, F) - 1))
                    err = max(err, max_constraint_error(V, U, handles))
                for name, (V, F) in shapes.items():
                    d = deformer(("shape", name), V, F)
                    d.set_params(**change)
                    for p in ("bend60", "bend90", "twist"):
                        d.reset_pose()
                        d.set_handles(pose(V, p))
                        d.solve(args.iterations)
                        s_max, s_p = stretch(V, d.vertices(), F)
                        maxes.append(s_max)
                        p999 = max(p999, s_p)
                d = deformer(("fork",), fork[0], fork[1])
                d.set_params(**change)
                fork_leak = leak_of(d, *fork[:1], *fork[2:], iterations=args.iterations)
                leaks = []
                for k, (V, F, info) in enumerate(members):
                    d = deformer(("member", k), V, F)
                    d.set_params(**change)
                    leaks.append(leak_of(d, V, info["anchor"], info["moved"], info["other"],
                                         info["lift"], args.iterations))
                label = " ".join(f"{k}={v}" for k, v in {**base, **change}.items()) or "defaults"
                print(f"{method:10s} {label:34s} {vol_dev:7.3f} {100 * err:6.3f} {max(maxes):6.2f} "
                      f"{np.median(maxes):7.2f} {p999:6.2f} {100 * fork_leak:6.1f} "
                      f"{100 * np.median(leaks):9.1f} {100 * max(leaks):9.1f}", flush=True)


if __name__ == "__main__":
    main()
