"""Summaries of corpus runs (the JSON of ``benchmarks/corpus.py --json``): per mesh and method,
the worst max and 99.9th-percentile edge stretch over the poses, the volume range and the
largest constraint error, in a Markdown table; with two runs, "before -> after".

    python benchmarks/corpus_table.py out/corpus.json [out/rerun.json ...] [--compare OLD.json]

A later run's rows replace the earlier runs' rows of the same mesh, pose and method.
"""
from __future__ import annotations

import argparse
import json
from collections import defaultdict

import numpy as np


def load(paths):
    """The rows of every run; a later run's row replaces an earlier one of the same mesh, pose
    and method (a re-run of some meshes laid over a whole corpus)."""
    rows = {}
    for p in paths:
        for r in json.loads(open(p).read())["rows"]:
            rows[(r["mesh"], r["pose"], r["method"])] = r
    return list(rows.values())


def worst(rows):
    out = defaultdict(dict)
    for r in rows:
        cell = out[r["mesh"]].setdefault(r["method"], {"max": 0.0, "p999": 0.0, "vmin": np.inf,
                                                       "vmax": -np.inf, "err": 0.0, "n": 0,
                                                       "ok": 0, "pre": 0.0, "solve": 0.0})
        cell["max"] = max(cell["max"], r["max_edge_stretch"])
        cell["p999"] = max(cell["p999"], r["p999_edge_stretch"])
        if r["volume_ratio"] is not None and np.isfinite(r["volume_ratio"]):
            cell["vmin"] = min(cell["vmin"], r["volume_ratio"])
            cell["vmax"] = max(cell["vmax"], r["volume_ratio"])
        cell["err"] = max(cell["err"], r["constraint_error"])
        cell["n"] += 1
        cell["pre"] = max(cell["pre"], r["precompute_s"])
        cell["solve"] = max(cell["solve"], r["solve_s"])
    # targets per pose: max <= max(4, 2 x ARAP surface), p99.9 <= 2
    by_pose = defaultdict(dict)
    for r in rows:
        by_pose[(r["mesh"], r["pose"])][r["method"]] = r
    for (mesh, _), runs in by_pose.items():
        arap = runs.get("ARAP surf", {}).get("max_edge_stretch", 2.0)
        for method, r in runs.items():
            if r["max_edge_stretch"] <= max(4.0, 2.0 * arap) and r["p999_edge_stretch"] <= 2.0:
                out[mesh][method]["ok"] += 1
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--compare", nargs="*", default=None, help="runs of the earlier code")
    args = ap.parse_args()
    new = worst(load(args.runs))
    old = worst(load(args.compare)) if args.compare else None
    methods = ["ARAP surf", "ARAP tets", "euclidean", "fmm", "heat", "mvc"]
    print("| mesh | " + " | ".join(methods) + " |")
    print("|---|" + "---|" * len(methods))
    for mesh in new:
        cells = []
        for m in methods:
            c = new[mesh].get(m)
            if c is None:
                cells.append("-")
                continue
            text = f"{c['max']:.1f} / {c['p999']:.2f}"
            if old is not None and m in old.get(mesh, {}) and not m.startswith("ARAP"):
                o = old[mesh][m]
                text = f"{o['max']:.1f} / {o['p999']:.2f} -> " + text
            cells.append(text)
        print(f"| {mesh} | " + " | ".join(cells) + " |")
    print()
    print("Poses meeting both targets (max <= max(4, 2x ARAP surf), p99.9 <= 2), per method:")
    for m in methods:
        ok = sum(c[m]["ok"] for c in new.values() if m in c)
        n = sum(c[m]["n"] for c in new.values() if m in c)
        line = f"  {m}: {ok}/{n}"
        if old is not None:
            ok0 = sum(c[m]["ok"] for c in old.values() if m in c)
            n0 = sum(c[m]["n"] for c in old.values() if m in c)
            line = f"  {m}: {ok0}/{n0} -> {ok}/{n}"
        print(line)


if __name__ == "__main__":
    main()
