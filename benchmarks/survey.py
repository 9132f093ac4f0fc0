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
from _survey import load_survey, require_data, surface_arap_energy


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


#: Per model, the direction the camera looks along (world, z up): the bar from a corner so
#: that its twist shows, the cylinder and the plane from the side their bend happens in, the
#: cactus across its arm (it is thin along x).
VIEWS = {
    "bar": (-1.0, 1.0, -0.35),
    "cylinder": (0.0, 1.0, -0.15),
    "cactus": (-1.0, 0.0, -0.15),
    "plane": (0.25, 1.0, -0.75),
}


def render(path, shapes, F, look, panel=(400, 560)):
    """Side-by-side headless picture of (label, vertices) pairs, a label above each panel.

    Every shape is rendered alone by the same orthographic camera looking along ``look``,
    centred on the shape across the screen and on the whole set along it, so that scale and
    height are shared; the panels are cropped to their content and put side by side.
    """
    import polyscope as ps
    from PIL import Image, ImageDraw

    look = np.asarray(look, dtype=np.float64)
    look /= np.linalg.norm(look)
    right = np.cross(look, [0.0, 0.0, 1.0])  # the screen's right for a z-up camera
    right /= np.linalg.norm(right)
    ps.set_allow_headless_backends(True)
    if not ps.is_initialized():
        ps.init("openGL3_egl")
    ps.set_ground_plane_mode("none")
    ps.set_up_dir("z_up")
    ps.set_SSAA_factor(2)
    ps.set_view_projection_mode("orthographic")
    ps.set_window_size(*panel)
    allpoints = np.vstack([np.asarray(U) for _, U in shapes])
    common = 0.5 * (allpoints.min(axis=0) + allpoints.max(axis=0))
    extent = float(np.linalg.norm(np.ptp(allpoints, axis=0)))
    # Polyscope scales its view (the orthographic zoom among it) to the registered structures;
    # every panel has one, so the scene extents are pinned to the whole set's.
    ps.set_automatically_compute_scene_extents(False)
    ps.set_length_scale(extent)
    ps.set_bounding_box(allpoints.min(axis=0), allpoints.max(axis=0))

    def shoot(distance):
        images = []
        for label, U in shapes:
            U = np.asarray(U, dtype=np.float64)
            middle = 0.5 * ((U @ right).min() + (U @ right).max())
            target = common + (middle - common @ right) * right
            ps.remove_all_structures()
            color = ((0.35, 0.55, 0.85) if label == "source" else
                     (0.85, 0.6, 0.3) if label.startswith("ARAP") else (0.5, 0.75, 0.45))
            ps.register_surface_mesh(label, U, F, smooth_shade=True, color=color)
            ps.look_at(tuple(target - distance * look), tuple(target))
            images.append(np.asarray(ps.screenshot_to_buffer(transparent_bg=False))[..., :3])
        return images

    def content(image):
        ink = np.any(image < 255, axis=2)  # the background is pure white; highlights are not
        rows, cols = np.flatnonzero(ink.any(axis=1)), np.flatnonzero(ink.any(axis=0))
        return (rows[0], rows[-1], cols[0], cols[-1]) if rows.size else (0, 0, 0, 0)

    def touches_border(b):
        return b[0] == 0 or b[2] == 0 or b[1] == panel[1] - 1 or b[3] == panel[0] - 1

    # The orthographic zoom follows the camera distance. Back off until no shape is cut by
    # the panel's border, then fit the largest one to 85% of a panel.
    distance = 2.0 * extent
    for _ in range(8):
        boxes = [content(im) for im in shoot(distance)]
        if not any(touches_border(b) for b in boxes):
            break
        distance *= 1.6
    fill = max(max((b[1] - b[0]) / panel[1], (b[3] - b[2]) / panel[0]) for b in boxes)
    distance *= fill / 0.85
    images = shoot(distance)
    boxes = [content(im) for im in images]
    top, bottom = min(b[0] for b in boxes), max(b[1] for b in boxes)
    margin, strip = 12, 28
    crops = [Image.fromarray(im[top:bottom + 1, max(b[2] - margin, 0):b[3] + margin + 1])
             for im, b in zip(images, boxes)]
    width = sum(c.width for c in crops)
    framed = Image.new("RGB", (width, bottom - top + 1 + strip + margin), "white")
    draw = ImageDraw.Draw(framed)
    x = 0
    for (label, _), crop in zip(shapes, crops):
        framed.paste(crop, (x, strip))
        draw.text((x + crop.width / 2 - 3 * len(label), 8), label, fill="black")
        x += crop.width
    path.parent.mkdir(parents=True, exist_ok=True)
    framed.save(path)
    ps.set_automatically_compute_scene_extents(True)
    ps.set_view_projection_mode("perspective")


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
                   [("source", V)] + [(label, U) for label, U, _, _ in runs], F, VIEWS[model])


if __name__ == "__main__":
    main()
