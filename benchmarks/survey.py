"""The deformation survey (Botsch & Sorkine 2008): IRBF per distance method beside libigl's ARAP.

    python benchmarks/survey.py [--models bar,cylinder,cactus,plane] [--methods euclidean,fmm,heat,mvc]
                                [--figures docs/figures] [--arap-iterations 100]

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
from _survey import load_survey, require_data


def surface_arap_energy(V, U, F):
    """Relative ARAP energy of the surface: sum_i sum_j w_ij |(u_i - u_j) - R_i (v_i - v_j)|^2
    over cotangent spokes, R_i the best rotation per vertex, divided by sum w |v_i - v_j|^2."""
    import igl
    import scipy.sparse as sp

    from irbf_core.rotations import fit_rotations_svd

    L = sp.coo_matrix(igl.cotmatrix(V, F))
    off = L.row != L.col
    i, j, w = L.row[off], L.col[off], L.data[off]
    er, ed = V[i] - V[j], U[i] - U[j]
    C = np.zeros((V.shape[0], 3, 3))
    np.add.at(C, i, w[:, None, None] * ed[:, :, None] * er[:, None, :])
    R = fit_rotations_svd(C)
    r = ed - np.einsum("kab,kb->ka", R[i], er)
    return float(np.sum(w * np.einsum("ka,ka->k", r, r)) / np.sum(w * np.einsum("ka,ka->k", er, er)))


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


def irbf_pose(V, F, handles, method, iterations=200):
    from irbf_core import Deformer, IRBFParams

    t = time.perf_counter()
    d = Deformer(V, F, IRBFParams(distance=method))
    pre = time.perf_counter() - t
    d.set_handles(handles)
    t = time.perf_counter()
    d.solve(iterations)
    U = d.vertices()
    return U, pre, time.perf_counter() - t


def render(path, shapes, F):
    """Side-by-side headless picture of (label, vertices) pairs."""
    import polyscope as ps

    ps.set_allow_headless_backends(True)
    if not ps.is_initialized():
        ps.init("openGL3_egl")
    ps.remove_all_structures()
    ps.set_ground_plane_mode("shadow_only")
    ps.set_up_dir("z_up")
    ps.set_front_dir("neg_y_front")
    ps.set_window_size(320 * len(shapes), 520)
    offset = 0.0
    for label, U in shapes:
        U = np.asarray(U, dtype=np.float64).copy()
        width = float(np.ptp(U[:, 0]))
        U[:, 0] += offset - U[:, 0].min()
        offset += width * 1.25 + 0.05 * float(np.linalg.norm(np.ptp(U, axis=0)))
        ps.register_surface_mesh(label, U, F, smooth_shade=True,
                                 color=(0.35, 0.55, 0.85) if label == "source" else
                                 (0.85, 0.6, 0.3) if label.startswith("ARAP") else (0.5, 0.75, 0.45))
    ps.reset_camera_to_home_view()
    path.parent.mkdir(parents=True, exist_ok=True)
    ps.screenshot(str(path), transparent_bg=False)


def main():
    from irbf_core.metrics import bounding_box_diagonal, max_constraint_error, volume_ratio

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--models", default="bar,cylinder,cactus,plane")
    ap.add_argument("--methods", default="euclidean,fmm,heat,mvc")
    ap.add_argument("--arap-iterations", type=int, default=100)
    ap.add_argument("--figures", default=None, help="folder for one PNG per model")
    args = ap.parse_args()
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
            U, pre, solve = irbf_pose(V, F, handles, method)
            runs.append((f"IRBF {method}", U, pre, solve))
        for label, U, pre, solve in runs:
            d = np.linalg.norm(U - reference, axis=1) / diag
            vol = f"{volume_ratio(V, U, F):7.3f}" if solid else f"{'-':>7s}"
            print(f"{model:9s} {label:16s} {100 * max_constraint_error(V, U, handles):8.3f} {vol} "
                  f"{surface_arap_energy(V, U, F):8.4f} {100 * d.mean():8.3f} {100 * d.max():8.3f} "
                  f"{pre:6.2f} {solve:7.2f}", flush=True)
        if args.figures:
            render(Path(args.figures) / f"survey_{model}.png",
                   [("source", V)] + [(label, U) for label, U, _, _ in runs if label != "ARAP rest"], F)


if __name__ == "__main__":
    main()
