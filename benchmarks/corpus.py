"""The corpus: every shared mesh and the survey, posed several ways, every distance method beside
libigl's ARAP on the same constraints, on the surface and over tetrahedra.

    python benchmarks/corpus.py [--meshes all | NAME,...] [--generated quadruped:0,head:0,...]
                                [--methods euclidean,fmm,heat,mvc] [--poses bend30,...]
                                [--iterations 200] [--seed 0] [--figures docs/figures/corpus]
                                [--json out/corpus.json] [--set key=value,...]

Poses are in ``benchmarks/_corpus.py`` (bends of 30, 60 and 90 degrees about different axes, a
twist, a three-handle pose; the survey models also get their own pose, ``survey``). Columns:
max and 99.9th-percentile edge stretch ``max(|e'|/|e|, |e|/|e'|)``, volume ratio (closed
meshes), max constraint error (% of the diagonal), precompute and solve seconds. libigl's ARAP
runs 100 iterations from the rest pose: on the surface (``ARAP surf``) and over the tetgen
tetrahedra of closed meshes (``ARAP tets``, energy over elements). With ``--figures`` one
picture per mesh: a row per pose (source, ARAP, IRBF per method), coloured by the stretch at
each vertex (blue 1, red 3 and above).
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
from _corpus import (MESHES, POSES, SURVEY, arap_surface, arap_tets, load_corpus_mesh, pose,
                     stretch, tetrahedralize, view)
from _survey import DATA, ROOT, parse_settings


def irbf_deformer(V, F, method, settings):
    from irbf_core import Deformer, IRBFParams

    t = time.perf_counter()
    d = Deformer(V, F, IRBFParams(distance=method, **settings))
    return d, time.perf_counter() - t


def irbf_pose(d, handles, iterations):
    d.reset_pose()
    d.set_handles(handles)
    t = time.perf_counter()
    d.solve(iterations)
    U = d.vertices()
    return U, time.perf_counter() - t


def main():
    from irbf_core.metrics import VertexStretch, max_constraint_error, volume_ratio
    from irbf_core.topology import boundary_edge_count

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--meshes", default="all", help="shared mesh file names and survey/NAME, or all")
    ap.add_argument("--generated", default="", help="quadruped:SEED, head:SEED (open) and closed_head:SEED entries")
    ap.add_argument("--methods", default="euclidean,fmm,heat,mvc")
    ap.add_argument("--poses", default=",".join(POSES))
    ap.add_argument("--iterations", type=int, default=200)
    ap.add_argument("--arap-iterations", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-tets", action="store_true", help="skip libigl's ARAP over tetrahedra")
    ap.add_argument("--figures", default=None)
    ap.add_argument("--json", default=None, help="write every row here")
    ap.add_argument("--set", default="", help="IRBFParams overrides, key=value,...")
    args = ap.parse_args()
    names = []
    if args.meshes == "all":
        names = [m for m in MESHES if (DATA / "meshes" / m).exists()]
        names += [f"survey/{s}" for s in SURVEY if (DATA / "survey" / f"{s}.off").exists()]
    elif args.meshes:
        names = args.meshes.split(",")
    names += [g for g in args.generated.split(",") if g]
    methods = [m for m in args.methods.split(",") if m]
    unknown = [p for p in args.poses.split(",") if p and p not in POSES]
    if unknown:  # the survey models get their own pose, "survey", without asking
        ap.error(f"unknown pose '{unknown[0]}' (use some of: {', '.join(POSES)})")
    settings = parse_settings(args.set)
    rows = []
    header = (f"{'mesh':22s} {'pose':7s} {'method':10s} {'max':>7s} {'p99.9':>6s} {'volume':>7s} "
              f"{'err %':>6s} {'pre s':>6s} {'solve s':>7s}")
    print(header, flush=True)
    for name in names:
        V, F, own = load_corpus_mesh(name)
        closed = boundary_edge_count(F) == 0
        poses = ([("survey", own)] if own is not None else []) + \
            [(p, pose(V, p, args.seed)) for p in args.poses.split(",") if p]
        tets = None if args.no_tets or not closed else tetrahedralize(V, F)
        deformers = {}
        for method in methods:
            deformers[method] = irbf_deformer(V, F, method, settings)
        vertex_stretch = VertexStretch(V, F)
        figure_rows, titles = [], []
        for pose_name, handles in poses:
            runs = []
            surface = arap_surface(V, F, handles, args.arap_iterations)
            if surface is not None:
                runs.append(("ARAP surf", *surface))
            volume = arap_tets(V, F, handles, args.arap_iterations, tets) if tets is not None else None
            if volume is not None:
                runs.append(("ARAP tets", *volume))
            for method in methods:
                d, pre = deformers[method]
                U, solve = irbf_pose(d, handles, args.iterations)
                runs.append((method, U, pre, solve))
            for label, U, pre, solve in runs:
                finite = bool(np.all(np.isfinite(U)))
                worst, p999 = stretch(V, U, F) if finite else (float("inf"), float("inf"))
                vol = volume_ratio(V, U, F) if closed and finite else float("nan")
                err = max_constraint_error(V, U, handles) if finite else float("inf")
                row = {"mesh": name, "pose": pose_name, "method": label, "max_edge_stretch": worst,
                       "p999_edge_stretch": p999, "volume_ratio": vol, "constraint_error": err,
                       "precompute_s": pre, "solve_s": solve}
                rows.append(row)
                vol_text = f"{vol:7.3f}" if np.isfinite(vol) else f"{'-':>7s}"
                print(f"{name:22s} {pose_name:7s} {label:10s} {worst:7.2f} {p999:6.2f} {vol_text} "
                      f"{100 * err:6.3f} {pre:6.2f} {solve:7.2f}", flush=True)
            if args.figures:
                from _render import render

                look, up = view(V)
                shapes = [("source", V)] + [(label, U) for label, U, _, _ in runs]
                colors = [None] + [vertex_stretch(U) if np.all(np.isfinite(U)) else None
                                   for _, U, _, _ in runs]
                scale = [0] + [k + 1 for k, (label, *_) in enumerate(runs) if label.startswith("ARAP")]
                figure_rows.append(render(None, shapes, F, look, panel=(300, 380), colors=colors,
                                          up=up, scale_from=scale))
                titles.append(pose_name)
        if args.figures and figure_rows:
            from _render import stack

            stem = name.replace("/", "_").replace(":", "-").rsplit(".", 1)[0]
            stack(Path(args.figures) / f"corpus_{stem}.png", figure_rows, titles)
        if args.json:  # after every mesh, so that a long run keeps what it measured
            path = Path(args.json)
            if not path.is_absolute():
                path = ROOT / path
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps({"settings": settings, "iterations": args.iterations,
                                        "seed": args.seed, "rows": rows}, indent=1))
    summarize(rows, methods)


def summarize(rows, methods):
    """Per method: how many (mesh, pose) pairs meet the targets, and the worst of each column."""
    by_pose = {}
    for r in rows:
        by_pose.setdefault((r["mesh"], r["pose"]), {})[r["method"]] = r
    print()
    print(f"{'method':10s} {'pairs':>5s} {'max<=max(4,2xARAP)':>19s} {'p99.9<=2':>9s} "
          f"{'worst max':>9s} {'worst p99.9':>11s} {'vol min':>7s} {'vol max':>7s}")
    for method in ["ARAP surf", "ARAP tets"] + methods:
        got = [(pair, runs) for pair, runs in by_pose.items() if method in runs]
        if not got:
            continue
        ok_max = sum(runs[method]["max_edge_stretch"] <= max(4.0, 2.0 * runs["ARAP surf"]["max_edge_stretch"]
                                                             if "ARAP surf" in runs else 4.0)
                     for _, runs in got)
        ok_p = sum(runs[method]["p999_edge_stretch"] <= 2.0 for _, runs in got)
        worst = max(runs[method]["max_edge_stretch"] for _, runs in got)
        worst_p = max(runs[method]["p999_edge_stretch"] for _, runs in got)
        vols = [runs[method]["volume_ratio"] for _, runs in got if np.isfinite(runs[method]["volume_ratio"])]
        vmin, vmax = (min(vols), max(vols)) if vols else (float("nan"), float("nan"))
        print(f"{method:10s} {len(got):5d} {ok_max:19d} {ok_p:9d} {worst:9.2f} {worst_p:11.2f} "
              f"{vmin:7.3f} {vmax:7.3f}")


if __name__ == "__main__":
    main()
