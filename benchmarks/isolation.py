"""Part isolation: how far a part follows when the part across a thin slot is posed.

    python benchmarks/isolation.py [--distance fmm] [--settings "h=0.15" "lam=1e-5" ...]
    python benchmarks/isolation.py --family N [--first K] [--methods fmm,heat,mvc] [--set k=v,...]
                                   [--figures DIR]

With ``--family`` the shapes are N members of irbf_core.shapes.touching_parts (seeds K to
K + N - 1: forks, jaws, fingers and bridged bars, slots of 0.3-2 voxels, some bent, all turned
off the grid's axes). Each member's joint is anchored and one part's tip lifted out of the
profile's plane; "leak" is the largest motion of the other part's tip over the lift, with the
energy of that pose and of the pose with the other tip held ("held" > "energy": the leak is the
model's minimum). Per method: every member, the median and the worst.

Without ``--family``, the tuning fork:

The fork of ``tests/test_distances.py`` (gap 1.2% of the diagonal): the base (z < 0.3) is
anchored and the left prong's tip is lifted by 0.3 out of plane. "leak" is the largest motion
of the right prong's tip over the lift (the target is <= 3%). "energy" is the solver's
energy after 200 iterations, and "held" the same energy, under the same two handles, of the
solution with the right tip held too. held > energy means the leak is the model's minimum,
not a solver that stopped early. "prong distortion" is the mean squared distance of the map's
Jacobian to the nearest rotation over 40k random points inside the right prong (central
differences of ``Deformer.evaluate``), for the leaking and the held solution: what the six
structure points per sphere may not see. ``affine_gauge=1`` freezes the affine part at the
identity (``irbf_core.solver.AFFINE_GAUGE``).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _survey import parse_settings

DEFAULT_SETTINGS = ["", "affine_gauge=1", "h=0.1", "h=0.15", "h=0.25", "lam=1e-5", "lam=1e-10", "n_centers=300",
                    "max_spheres=1500,max_overlap=0.9", "rank_tol=1e-7"]


def irbf_params(distance, settings):
    """IRBFParams of ``distance`` with ``settings`` (a dict); an unknown name or a bad value
    exits with one line."""
    from irbf_core import IRBFParams
    from irbf_core.errors import IRBFError

    try:
        return IRBFParams.from_dict({"distance": distance, **settings})
    except IRBFError as error:
        raise SystemExit(f"isolation.py: {error} (IRBFParams names, or affine_gauge)") from None


def family_leak(V, F, info, params, iterations=200):
    """(leak, energy, held energy, posed vertices (n, 3)) of a touching-parts member (see the
    module doc)."""
    from irbf_core import Deformer, Handle

    lift = np.eye(4)
    lift[:3, 3] = info["lift"]
    anchor, moved, other = info["anchor"], info["moved"], info["other"]
    d = Deformer(V, F, params)
    d.set_handles([Handle(anchor), Handle(moved, lift), Handle(other)])
    d.solve(iterations)
    held_X = d.X.copy()
    d.set_handles([Handle(anchor), Handle(moved, lift)])
    d.X = held_X
    held = d.energy()
    d.reset_pose()
    d.solve(iterations)
    U = d.vertices()
    leak = np.linalg.norm(U[other] - V[other], axis=1).max() / np.linalg.norm(info["lift"])
    return leak, d.energy(), held, U


def member_figure(path, V, F, info, posed):
    """Rest and posed shapes of a member side by side, turned back into the profile's frame
    (the parts upright, the lift towards the viewer's left), coloured by edge stretch."""
    from _render import render

    from irbf_core.metrics import VertexStretch

    stretch = VertexStretch(V, F)
    turn = info["turn"]
    shapes = [("rest", V @ turn)] + [(label, U @ turn) for label, U in posed]
    colors = [None] + [stretch(U) for _, U in posed]
    path.parent.mkdir(parents=True, exist_ok=True)
    render(path, shapes, F, look=(0.5, -1.0, 0.25), colors=colors, up=2)


def family(args):
    import irbf_core.solver as solver
    from irbf_core.shapes import touching_parts

    settings = parse_settings(args.set)
    solver.AFFINE_GAUGE = settings.pop("affine_gauge", 1e-9)
    seeds = range(args.first, args.first + args.family)
    members = [(seed, *touching_parts(seed)) for seed in seeds]
    print(f"{'member':8s} {'kind':8s} {'slot vox':>8s} {'bent':>5s} " + " ".join(
        f"{m + ' leak %':>12s} {'energy':>10s} {'held':>10s}" for m in args.methods.split(",")))
    leaks = {m: [] for m in args.methods.split(",")}
    for seed, V, F, info in members:
        cells, posed = [], []
        for method in args.methods.split(","):
            leak, e, held, U = family_leak(V, F, info, irbf_params(method, settings))
            leaks[method].append(leak)
            cells.append(f"{100 * leak:12.1f} {e:10.3e} {held:10.3e}")
            posed.append((f"{method}: leak {100 * leak:.1f}%", U))
        if args.figures:
            member_figure(Path(args.figures) / f"family_{seed}.png", V, F, info, posed)
        print(f"{seed:<8d} {info['kind']:8s} {info['slot_voxels']:8.2f} {str(info['bent']):>5s} "
              + " ".join(cells), flush=True)
    print()
    for method, values in leaks.items():
        v = 100 * np.array(values)
        print(f"{method:10s} median {np.median(v):5.1f}%  worst {v.max():5.1f}%  "
              f"members <= 3%: {int(np.sum(v <= 3))}/{v.size}")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--distance", default="fmm")
    ap.add_argument("--settings", nargs="*", default=DEFAULT_SETTINGS)
    ap.add_argument("--family", type=int, default=0, help="members of the touching-parts family")
    ap.add_argument("--first", type=int, default=0, help="seed of the first member")
    ap.add_argument("--methods", default="euclidean,fmm,heat,mvc")
    ap.add_argument("--set", default="", help="IRBFParams for the family, key=value,...")
    ap.add_argument("--figures", help="with --family: a picture per member in this folder")
    args = ap.parse_args()
    if args.family:
        return family(args)
    import irbf_core.solver as solver
    from irbf_core import Deformer, Handle
    from irbf_core.rotations import fit_rotations_svd
    from irbf_core.shapes import tuning_fork
    from irbf_core.volume import winding_number_inside

    V, F = tuning_fork(gap=0.02)
    base = np.flatnonzero(V[:, 2] < 0.3)
    left = np.flatnonzero((V[:, 2] > 1.45) & (V[:, 0] < 0))
    right = np.flatnonzero((V[:, 2] > 1.45) & (V[:, 0] > 0))
    lift = np.eye(4)
    lift[1, 3] = 0.3
    rng = np.random.default_rng(0)
    P = rng.uniform(V.min(axis=0), V.max(axis=0), (40000, 3))
    P = P[winding_number_inside(V, F, P) & (P[:, 0] > 0.01) & (P[:, 2] > 0.25)]

    def distortion(d, step=1e-3):
        J = np.stack([(d.evaluate(P + step * e) - d.evaluate(P - step * e)) / (2 * step)
                      for e in np.eye(3)], axis=2)
        r = J - fit_rotations_svd(J)
        return float(np.einsum("nij,nij->n", r, r).mean())

    print(f"{'setting':34s} {'leak %':>7s} {'leak @10 it %':>13s} {'energy':>11s} {'held':>11s} "
          f"{'prong distortion, leaking / held':>32s}")
    for setting in args.settings:
        params = parse_settings(setting)
        solver.AFFINE_GAUGE = params.pop("affine_gauge", 1e-9)
        d = Deformer(V, F, irbf_params(args.distance, params))
        d.set_handles([Handle(base), Handle(left, lift), Handle(right)])
        d.solve(200)
        held_X = d.X.copy()
        held_distortion = distortion(d)
        d.set_handles([Handle(base), Handle(left, lift)])
        d.X = held_X
        held = d.energy()
        d.reset_pose()
        d.solve(10)
        early = np.linalg.norm(d.vertices()[right] - V[right], axis=1).max() / 0.3
        d.solve(190)
        leak = np.linalg.norm(d.vertices()[right] - V[right], axis=1).max() / 0.3
        print(f"{setting or 'defaults':34s} {100 * leak:7.1f} {100 * early:13.1f} {d.energy():11.5e} "
              f"{held:11.5e} {distortion(d):15.2e} / {held_distortion:.2e}", flush=True)
    solver.AFFINE_GAUGE = 1e-9


if __name__ == "__main__":
    main()
