"""How soon every distance method is ready after a mesh opens, and what a switch then costs,
through the editor's model as the window drives it (rendering excluded).

    python benchmarks/warm.py [--mesh armadillo.obj] [--processes N] [--busy N]

A fresh cache folder, the default settings: the mesh opens with the Euclidean distance, the
other methods are precomputed by the editor's warming processes (``--processes``, default
the editor's own setting), then loaded into memory by the editor's thread while it is idle.
Reported: the seconds from the first method ready ("open") to each other method in the cache
and in memory, and the time of a switch to each method after that (the handles posed, so the
switch carries a pose). ``--busy N`` runs N busy Python processes beside it.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time

from _survey import DATA, require_data

BUSY_PYTHON = "x = 0\nwhile True:\n    x = (x * 31 + 7) % 1000003\n"


def main():
    import numpy as np

    from dataclasses import replace

    from irbf_core import DISTANCE_METHODS
    from irbf_editor import worker
    from irbf_editor.document import precompute_key
    from irbf_editor.model import EditorModel

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mesh", default="armadillo.obj")
    ap.add_argument("--processes", type=int, default=None, help="warming processes")
    ap.add_argument("--busy", type=int, default=0, help="busy neighbour processes")
    ap.add_argument("--timeout", type=float, default=600.0)
    args = ap.parse_args()
    require_data()
    if args.processes is not None:
        worker.WARM_PROCESSES = args.processes
    others = [subprocess.Popen([sys.executable, "-c", BUSY_PYTHON]) for _ in range(args.busy)]
    try:
        with tempfile.TemporaryDirectory() as cache:
            model = EditorModel(cache=cache, background=True)
            t0 = time.perf_counter()
            model.open_mesh(DATA / "meshes" / args.mesh)
            while model.deformer is None:
                model.poll()
                time.sleep(0.05)
            opened = time.perf_counter()
            V = model.V
            axis = int(np.argmax(np.ptp(V, axis=0)))
            lo, hi = np.quantile(V[:, axis], [0.03, 0.97])
            model.add_handle_vertices(np.flatnonzero(V[:, axis] <= lo), anchor=True)
            model.add_handle_vertices(np.flatnonzero(V[:, axis] >= hi))
            T = np.eye(4)
            T[(axis + 1) % 3, 3] = 0.1 * model.diagonal()
            model.set_handle_transform(1, T)
            model.step()
            ready = {}
            pending = [m for m in DISTANCE_METHODS if m != model.params.distance]
            loaded = {}
            keys = {m: precompute_key(replace(model.params, distance=m)) for m in pending}
            while len(loaded) < len(keys) and time.perf_counter() - opened < args.timeout:
                model.step()  # as the window's frames do: the model goes idle, then preloads
                model.poll()
                for m in list(pending):
                    status = model.method_status(m)
                    if status == "ready":
                        ready[m] = time.perf_counter() - opened
                        pending.remove(m)
                    elif status.startswith("failed"):
                        raise SystemExit(f"{m}: {status}")
                for m, key in keys.items():
                    if m not in loaded and key in model._deformers:
                        loaded[m] = time.perf_counter() - opened
                time.sleep(0.02)
            switches = {}
            for m in [*ready, "euclidean"]:
                t = time.perf_counter()
                model.set_distance(m)
                while model.deformer is None or model.deformer.params.distance != m:
                    model.poll()
                    time.sleep(0.005)
                model.step()
                switches[m] = time.perf_counter() - t
            model.shutdown()
    finally:
        for p in others:
            p.kill()
    print(f"{args.mesh}: {V.shape[0]} vertices, {worker.WARM_PROCESSES} warming process(es), "
          f"{args.busy} busy neighbour(s); open (first method ready) {opened - t0:.1f} s")
    print(f"{'method':10s} {'in the cache after open s':>25s} {'in memory after open s':>22s} "
          f"{'switch s':>9s}")
    for m in switches:
        first = "(first)" if m == "euclidean" else "timeout"
        after = f"{ready[m]:.1f}" if m in ready else first
        memory = f"{loaded[m]:.1f}" if m in loaded else first
        print(f"{m:10s} {after:>25s} {memory:>22s} {switches[m]:9.2f}")


if __name__ == "__main__":
    main()
