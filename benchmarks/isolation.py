"""Part isolation on the tuning fork: how far the free prong follows when the other is posed.

    python benchmarks/isolation.py [--distance fmm] [--settings "h=0.15" "lam=1e-5" ...]

The fork of ``tests/test_distances.py`` (gap 1.2% of the diagonal): the base (z < 0.3) is
anchored and the left prong's tip is lifted by 0.3 out of plane. "leak" is the largest motion
of the right prong's tip over the lift (the issue asks for <= 3%). "energy" is the solver's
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

import numpy as np
from _survey import ROOT  # noqa: F401  (puts the repository on sys.path)

DEFAULT_SETTINGS = ["", "affine_gauge=1", "h=0.1", "h=0.15", "h=0.25", "lam=1e-5", "lam=1e-10", "n_centers=300",
                    "max_spheres=1500,max_overlap=0.9", "rank_tol=1e-7"]


def parse(setting):
    out = {}
    for item in filter(None, setting.split(",")):
        key, value = item.split("=")
        value = value.strip()
        try:
            out[key.strip()] = int(value) if value.isdigit() else float(value)
        except ValueError:
            out[key.strip()] = value  # a name: structure=octahedron
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--distance", default="fmm")
    ap.add_argument("--settings", nargs="*", default=DEFAULT_SETTINGS)
    args = ap.parse_args()
    import irbf_core.solver as solver
    from irbf_core import Deformer, Handle, IRBFParams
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
        params = parse(setting)
        solver.AFFINE_GAUGE = params.pop("affine_gauge", 1e-9)
        d = Deformer(V, F, IRBFParams(distance=args.distance, **params))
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
