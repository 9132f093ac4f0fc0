"""Point clouds, flat shapes and attached objects: the measurements of docs/objects.md.

    python benchmarks/objects.py --timing [--repeats 3]
    python benchmarks/objects.py --stretch [--meshes armadillo.obj,bunny.obj,...] [--figures docs/figures]
    python benchmarks/objects.py --flat
    python benchmarks/objects.py --normals [--meshes ...]

``--timing``: the armadillo ready to pose (file read and precomputation, no cache) as a mesh
and as a cloud of its vertices, with the normals in the file and without (estimated and
oriented), alternated in one run. ``--stretch``: each shared mesh's vertices posed as a cloud
(pose ``bend60`` of benchmarks/_corpus.py, the same handle points as the mesh's), the
8-nearest-neighbour stretch of the posed cloud, its distance from the mesh's own pose, and a
picture (rest cloud, posed cloud, posed mesh). ``--flat``: a strip in a tilted plane bent in
its plane, how far it leaves the plane and its area. ``--normals``: each shared mesh's
vertices as a cloud without normals: the share of estimated, oriented normals on the side of
the mesh's own (area-weighted) vertex normals.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _corpus import pose, view
from _survey import DATA

from irbf_core import Deformer, Handle, IRBFParams, load_mesh
from irbf_core.cloud_io import CloudFile, write_cloud
from irbf_core.metrics import neighbour_stretch
from irbf_core.objects import deformer_for, load_object
from irbf_core.volume import vertex_normals

DEFAULT_MESHES = ("armadillo.obj", "bunny.off", "elephant.obj", "homer.obj", "fertility.off",
                  "cheburashka.off")


def ready(path):
    """Seconds from reading ``path`` to a Deformer ready to pose (no cache), and the object."""
    t = time.perf_counter()
    obj = load_object(path)
    d = deformer_for(obj, IRBFParams(), cache=False)
    return time.perf_counter() - t, obj, d


def timing(repeats):
    mesh = DATA / "meshes" / "armadillo.obj"
    V, F = load_mesh(mesh)
    folder = Path(tempfile.mkdtemp(prefix="irbf-objects-"))
    bare, oriented = folder / "armadillo-points.xyz", folder / "armadillo-normals.ply"
    np.savetxt(bare, V)
    write_cloud(oriented, V, vertex_normals(V, F), CloudFile(V, None, "ply", {}))
    runs = {"mesh": [], "cloud, normals in the file": [], "cloud, normals estimated": []}
    paths = {"mesh": mesh, "cloud, normals in the file": oriented, "cloud, normals estimated": bare}
    for r in range(repeats):
        for name in runs:
            seconds, obj, d = ready(paths[name])
            runs[name].append(seconds)
            print(f"  run {r + 1} {name}: {seconds:.2f} s ({len(d.spheres)} spheres, "
                  f"{obj.surface[0].shape[0]} support vertices)", flush=True)
    base = float(np.median(runs["mesh"]))
    print(f"armadillo, {V.shape[0]} points, median of {repeats} (machine shared):")
    for name, values in runs.items():
        med = float(np.median(values))
        print(f"  {name:28s} {med:6.2f} s  ratio to the mesh {med / base:.2f}  "
              f"(runs: {', '.join(f'{v:.2f}' for v in values)})")


def stretch(meshes, figures, iterations=100):
    rows = []
    for name in meshes:
        V, F = load_mesh(DATA / "meshes" / name)
        diag = float(np.linalg.norm(np.ptp(V, axis=0)))
        handles = pose(V, "bend60")
        with tempfile.TemporaryDirectory() as folder:
            path = Path(folder) / (Path(name).stem + ".xyz")
            np.savetxt(path, V)
            t = time.perf_counter()
            obj = load_object(path)
            dc = deformer_for(obj, IRBFParams())
            t_cloud = time.perf_counter() - t
        dc.set_handles([Handle(h.vertices, h.transform) for h in handles])
        dc.solve(iterations)
        Uc = dc.vertices()
        dm = Deformer(V, F, IRBFParams())
        dm.set_handles([Handle(h.vertices, h.transform) for h in handles])
        dm.solve(iterations)
        Um = dm.vertices()
        sc, sm = neighbour_stretch(V, Uc), neighbour_stretch(V, Um)
        gap = np.linalg.norm(Uc - Um, axis=1) / diag
        rows.append((name, V.shape[0], sc.max(), np.quantile(sc, 0.999), sm.max(), gap.max(),
                     gap.mean(), t_cloud))
        print(f"{name:18s} {V.shape[0]:6d} points: cloud 8-NN stretch max {sc.max():.3f} "
              f"(p99.9 {np.quantile(sc, 0.999):.3f}), mesh's own pose {sm.max():.3f}; cloud vs "
              f"mesh pose max {100 * gap.max():.2f}% mean {100 * gap.mean():.2f}% of the diagonal; "
              f"cloud ready in {t_cloud:.1f} s", flush=True)
        if figures:
            from _render import render

            look, up = view(V)
            render(Path(figures) / f"cloud_{Path(name).stem}.png",
                   [("source", V), ("IRBF cloud", Uc), ("IRBF mesh", Um)], [None, None, F], look,
                   colors=[None, sc, None], color_range=(1.0, 2.0), up=up, point_radius=0.0025)
    worst = max(r[2] for r in rows)
    print(f"worst 8-NN stretch of a posed cloud: {worst:.3f}")


def flat():
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
    from test_flat import flat_bar, in_plane_bend

    import irbf_core.precompute as pre
    from irbf_core.flat import plane_distance
    from irbf_core.frame import UnitFrame
    from irbf_core.volume import surface_area

    for normal in ([0.0, 0.0, 1.0], [1.0, 2.0, 2.0], [0.3, -0.2, 0.9]):
        normal = np.asarray(normal) / np.linalg.norm(normal)
        V, F, uv, axes = flat_bar(normal)
        left, right = np.flatnonzero(uv[:, 0] < 0.4), np.flatnonzero(uv[:, 0] > 3.6)
        T = in_plane_bend(V, uv, axes, right)
        diag = float(np.linalg.norm(np.ptp(V, axis=0)))
        for label in ("plane frame + spheres on it", "without the spheres' projection",
                      "the solid's frame (before)"):
            frame_of, spheres_of = pre.shape_frame, pre.symmetric_spheres
            if label != "plane frame + spheres on it":
                pre.symmetric_spheres = lambda s: s
            if label == "the solid's frame (before)":
                pre.shape_frame = UnitFrame.of
            try:
                d = Deformer(V, F, IRBFParams())
                d.set_handles([Handle(left), Handle(right, T)])
                d.solve(50)
            finally:
                pre.shape_frame, pre.symmetric_spheres = frame_of, spheres_of
            U = d.vertices()
            off = plane_distance(U, normal, V[0]).max() / diag
            area = surface_area(U, F) / surface_area(V, F)
            print(f"normal {np.round(normal, 3)} {label:32s}: off the plane {off:.1e} of the "
                  f"diagonal, area ratio {area:.4f}, {len(d.spheres)} spheres")


def normals(meshes):
    from irbf_core.pointcloud import oriented_normals

    for name in meshes:
        V, F = load_mesh(DATA / "meshes" / name)
        t = time.perf_counter()
        N = oriented_normals(V)
        seconds = time.perf_counter() - t
        reference = vertex_normals(V, F)
        used = np.linalg.norm(reference, axis=1) > 0
        agree = np.einsum("ij,ij->i", N[used], reference[used]) > 0
        print(f"{name:18s} {V.shape[0]:6d} points: {100 * agree.mean():.2f}% of the normals point "
              f"the mesh's way ({seconds:.2f} s)", flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--timing", action="store_true")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--stretch", action="store_true")
    ap.add_argument("--meshes", default=",".join(DEFAULT_MESHES))
    ap.add_argument("--figures", default=None, help="folder for the pictures of --stretch")
    ap.add_argument("--flat", action="store_true")
    ap.add_argument("--normals", action="store_true")
    args = ap.parse_args()
    if args.timing:
        timing(args.repeats)
    if args.stretch:
        stretch(args.meshes.split(","), args.figures)
    if args.flat:
        flat()
    if args.normals:
        normals(args.meshes.split(","))


if __name__ == "__main__":
    main()
