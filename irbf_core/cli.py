"""The ``irbf`` command line.

    irbf pose MESH (--handles POSE.json | --sel FILE.sel --def FILE.def) [--distance NAME]
              [--centers N] [--iterations N] [--attach IN:OUT ...] [--report REPORT.json] -o OUT
    irbf animate MESH --keys KEYS.json [--fps N] [--distance NAME] -o OUT.glb | OUT_%04d.obj

Errors print one line on stderr (which file, what is wrong) and exit with status 2.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from .errors import Cancelled, IRBFError

#: Iterations of ``irbf pose`` by default: the survey poses converge (volume ratio stable to
#: 1e-3) within 200 local/global iterations from the rest pose.
POSE_ITERATIONS = 200


def _progress_printer(stream):
    last = {"stage": None}

    def report(fraction, stage):
        if stage != last["stage"]:
            last["stage"] = stage
            stream.write(f"  {100 * fraction:5.1f}%  {stage}\n")
            stream.flush()

    return report


def _build_parser():
    from .distances import DISTANCE_METHODS
    from .params import IRBFParams

    defaults = IRBFParams()
    ap = argparse.ArgumentParser(prog="irbf", description="Cage-free ARAP posing with Interior RBF.")
    sub = ap.add_subparsers(dest="command", required=True)
    pose = sub.add_parser("pose", help="pose a mesh by handles and write the result")
    pose.add_argument("mesh", help="input mesh (.obj .ply .off .stl .glb), point cloud (.ply .xyz "
                                   ".obj .off without faces) or tetrahedral mesh (.mesh .msh .vtk .vtu)")
    src = pose.add_argument_group("handles (one of)")
    src.add_argument("--handles", help='POSE.json: {"handles": [{"vertices": [...], "transform": 4x4}]}; '
                                       "the editor's Export POSE.json also holds its parameters and "
                                       "sphere scales, used unless an option below is given")
    src.add_argument("--sel", help="survey .sel file (per vertex 0 fixed, 1 free, 2 handle)")
    src.add_argument("--def", dest="def_", metavar="DEF", help="survey .def file (4x4 handle transform)")
    # Defaults None: an option given overrides the POSE.json's parameters, one left out does not.
    pose.add_argument("--distance", default=None, choices=sorted(DISTANCE_METHODS),
                      help=f"interior distance (default: the POSE.json's, else {defaults.distance})")
    pose.add_argument("--centers", type=int, default=None,
                      help=f"number of IRBF centres (default {defaults.n_centers})")
    pose.add_argument("--fine-width", type=float, default=None,
                      help="a second kernel at this fraction of h, for parts beside an anchor "
                           "(0: off; 0.5 keeps touching parts apart, docs/parameters.md)")
    pose.add_argument("--fine-gap", type=float, default=None,
                      help="with --fine-width: only centres beside a gap this deep (fraction of "
                           f"h) get the second kernel (0: every centre; default {defaults.fine_gap})")
    pose.add_argument("--iterations", type=int, default=POSE_ITERATIONS,
                      help=f"local/global iterations (default {POSE_ITERATIONS})")
    pose.add_argument("--constraints", default=None, choices=["auto", "soft", "hard"],
                      help=f"default {defaults.constraint_mode}")
    pose.add_argument("--attach", action="append", default=[], metavar="IN:OUT",
                      help="a mesh or cloud that rides along, written to OUT (repeatable)")
    pose.add_argument("--report", help="write a JSON report of sizes, errors and timings here")
    pose.add_argument("-o", "--output", required=True, help="output mesh; format by extension")
    pose.add_argument("--force", action="store_true", help="allow the output to replace the input mesh")
    pose.add_argument("--no-cache", action="store_true",
                      help="recompute instead of reusing the on-disk precomputation")
    pose.add_argument("--quiet", action="store_true", help="no progress on stderr")
    pose.add_argument("--debug", action="store_true", help="show tracebacks of unexpected errors")
    _add_animate_parser(sub, defaults)
    return ap


def _add_animate_parser(sub, defaults):
    from .distances import DISTANCE_METHODS

    anim = sub.add_parser("animate", help="bake keyframed handles into an animation (.glb or a mesh sequence)")
    anim.add_argument("mesh", help="input mesh (.obj .ply .off .stl .glb)")
    anim.add_argument("--keys", required=True,
                      help='KEYS.json: {"handles": [{"vertices": [...]}], "keys": [{"time": t, '
                           '"transforms": [4x4 per handle]}]}')
    anim.add_argument("--fps", type=float, default=30.0, help="frames per second (default 30)")
    anim.add_argument("--distance", default=defaults.distance, choices=sorted(DISTANCE_METHODS))
    anim.add_argument("--centers", type=int, default=defaults.n_centers, help="number of IRBF centres")
    anim.add_argument("--fine-width", type=float, default=defaults.fine_width,
                      help="a second kernel at this fraction of h (0: off; docs/parameters.md)")
    anim.add_argument("--fine-gap", type=float, default=defaults.fine_gap,
                      help="with --fine-width: only centres beside a gap this deep (fraction of h)")
    anim.add_argument("--report", help="write a JSON report of frames, iterations and timings here")
    anim.add_argument("-o", "--output", required=True,
                      help="OUT.glb (morph targets), or a numbered pattern such as OUT_%%04d.obj")
    anim.add_argument("--no-cache", action="store_true",
                      help="recompute instead of reusing the on-disk precomputation")
    anim.add_argument("--quiet", action="store_true", help="no progress on stderr")
    anim.add_argument("--debug", action="store_true", help="show tracebacks of unexpected errors")


def cmd_animate(args):
    from .animation import bake, load_keys_json
    from .deformer import Deformer, IRBFParams
    from .export import is_sequence_pattern, plural, write_glb, write_sequence
    from .handles import Handle
    from .mesh_io import load_mesh
    from .objects import object_kind

    out = Path(args.output)
    sequence = is_sequence_pattern(out)
    if not sequence and out.suffix.lower() != ".glb":
        raise IRBFError(f"{out}: write a .glb, or a numbered sequence such as OUT_%04d.obj")
    if not sequence and out.resolve() == Path(args.mesh).resolve():
        raise IRBFError(f"{out}: is the input mesh; choose another output")
    if not out.parent.resolve().is_dir():  # before the work, not after it
        raise IRBFError(f"{out}: folder {out.parent} does not exist")
    kind = object_kind(args.mesh)
    if kind != "mesh":
        raise IRBFError(f"{args.mesh}: a {'point cloud' if kind == 'cloud' else 'tetrahedral mesh'};"
                        " irbf animate animates a surface mesh (irbf pose poses this one)")
    timings = {}
    t = time.perf_counter()
    V, F = load_mesh(args.mesh)
    timings["load"] = time.perf_counter() - t
    handles, animation = load_keys_json(args.keys, V)
    params = IRBFParams(distance=args.distance, n_centers=args.centers, fine_width=args.fine_width,
                        fine_gap=args.fine_gap)
    progress = None if args.quiet else _progress_printer(sys.stderr)
    t = time.perf_counter()
    deformer = Deformer(V, F, params, progress=progress, cache=not args.no_cache)
    timings["precompute"] = time.perf_counter() - t
    t = time.perf_counter()
    deformer.set_handles([Handle(h.vertices, T) for h, T in zip(handles, animation.transforms[0])])
    times, frames, iterations = bake(deformer, animation, args.fps)
    timings["bake"] = time.perf_counter() - t
    t = time.perf_counter()
    if sequence:
        write_sequence(out, F, frames)
    else:
        write_glb(out, F, V, frames, times, name=Path(args.mesh).stem)
    timings["write"] = time.perf_counter() - t
    report = {"mesh": str(args.mesh), "output": str(out), "vertices": int(V.shape[0]),
              "frames": int(times.size), "fps": float(args.fps), "duration_s": float(times[-1] - times[0]),
              "distance": args.distance, "centers": int(deformer.m),
              "iterations_per_frame": {"mean": float(iterations.mean()), "max": int(iterations.max())},
              "cache_hit": bool(deformer.cache_hit), "timings_s": timings}
    if args.report:
        from .mesh_io import atomic_write
        atomic_write(args.report, json.dumps(report, indent=2).encode())
    if not args.quiet:
        sys.stderr.write(f"wrote {out}: {plural(times.size, 'frame')} at {args.fps:g} fps "
                         f"(precompute {timings['precompute']:.2f} s, bake {timings['bake']:.2f} s, "
                         f"write {timings['write']:.2f} s)\n")
    return 0


def parse_attachments(values, main_input, main_output):
    """``[(IN, OUT), ...]`` from ``--attach IN:OUT`` values (split at the last colon);
    IRBFError for a value without both, or an OUT that is an input or another output."""
    pairs = []
    inputs = {Path(main_input).resolve()}
    outputs = {Path(main_output).resolve()}
    for value in values:
        if ":" not in value:
            raise IRBFError(f"--attach {value}: give IN:OUT (the object to attach and where to write it)")
        src, dst = value.rsplit(":", 1)
        if not src or not dst:
            raise IRBFError(f"--attach {value}: give IN:OUT (the object to attach and where to write it)")
        inputs.add(Path(src).resolve())
        pairs.append((Path(src), Path(dst)))
    for _, dst in pairs:
        if dst.resolve() in inputs:
            raise IRBFError(f"{dst}: is an input; choose another output for --attach")
        if dst.resolve() in outputs:
            raise IRBFError(f"{dst}: is written twice; choose another output for --attach")
        outputs.add(dst.resolve())
        if not dst.parent.resolve().is_dir():
            raise IRBFError(f"{dst}: folder {dst.parent} does not exist")
    return pairs


def pose_params(args, posefile):
    """The IRBFParams of ``irbf pose``: the POSE.json's (the editor's, when it wrote them), then
    the options given on the command line."""
    from .params import IRBFParams

    base = IRBFParams()
    if posefile.params is not None:
        try:
            base = IRBFParams.from_dict(posefile.params)
        except (TypeError, ValueError, IRBFError) as exc:
            raise IRBFError(f"{args.handles}: bad parameters ({exc})") from None
    given = {"distance": args.distance, "n_centers": args.centers, "constraint_mode": args.constraints,
             "fine_width": args.fine_width, "fine_gap": args.fine_gap}
    return replace(base, **{k: v for k, v in given.items() if v is not None}).check()


def sphere_scale_matrices(scales, nb, source):
    """Prescribed sphere transforms (nb, 3, 3) from a POSE.json's ``[(index, (3,) scale)]``."""
    S = np.tile(np.eye(3), (nb, 1, 1))
    for b, scale in scales:
        if b >= nb:
            raise IRBFError(f"{source}: sphere scale for sphere {b}, but these parameters give "
                            f"{nb} spheres (the POSE.json was made with others)")
        S[b] = np.diag(scale)
    return S


def cmd_pose(args):
    from .attach import attached_normals, evaluate_anywhere, outside_rule
    from .handles import PoseFile, check_handles, load_pose_file, load_sel_def
    from .metrics import boundary_edge_count, max_constraint_error, stretch_summary
    from .objects import (deformer_for, load_attachment, load_object, posed_normals,
                          save_object, shape_ratios)

    if bool(args.handles) == bool(args.sel or args.def_):
        raise IRBFError("give either --handles POSE.json or both --sel and --def")
    if not args.handles and not (args.sel and args.def_):
        raise IRBFError("--sel and --def go together")
    out = Path(args.output)
    if out.resolve() == Path(args.mesh).resolve() and not args.force:
        raise IRBFError(f"{out}: is the input mesh; choose another output (or pass --force)")
    attach_pairs = parse_attachments(args.attach, args.mesh, out)
    timings = {}
    t = time.perf_counter()
    obj = load_object(args.mesh)
    attached = [(load_attachment(src), dst) for src, dst in attach_pairs]
    V, F = obj.points, obj.faces
    timings["load"] = time.perf_counter() - t
    posefile = (load_pose_file(args.handles) if args.handles
                else PoseFile(load_sel_def(args.sel, args.def_, V.shape[0])))
    handles = posefile.handles
    check_handles(handles, V.shape[0], source=args.handles or args.sel)
    if args.iterations < 0:
        raise IRBFError(f"--iterations must be >= 0 (got {args.iterations})")
    params = pose_params(args, posefile)
    progress = None if args.quiet else _progress_printer(sys.stderr)
    t = time.perf_counter()
    deformer = deformer_for(obj, params, progress=progress, cache=not args.no_cache)
    timings["precompute"] = time.perf_counter() - t
    if posefile.sphere_scales:
        deformer.set_sphere_transforms(sphere_scale_matrices(posefile.sphere_scales,
                                                             len(deformer.spheres), args.handles))
    deformer.set_handles(handles)
    t = time.perf_counter()
    deformer._solver_data()
    timings["factor"] = time.perf_counter() - t
    t = time.perf_counter()
    deformer.solve(args.iterations)
    timings["solve"] = time.perf_counter() - t
    t = time.perf_counter()
    U = deformer.vertices()
    normals = None if obj.normals is None else posed_normals(deformer, V, obj.normals)
    timings["eval"] = time.perf_counter() - t
    if not np.all(np.isfinite(U)):
        raise IRBFError(f"{args.mesh}: the solve produced non-finite positions; try soft constraints")
    save_object(out, obj, U, normals)
    t = time.perf_counter()
    attached_report = []
    for a, dst in attached:
        rule = outside_rule(deformer, a.points)
        Ua = evaluate_anywhere(deformer, a.points, rule)
        Na = None if a.normals is None else attached_normals(deformer, a.points, a.normals, rule)
        save_object(dst, a, Ua, Na)
        attached_report.append({"input": a.path, "output": str(dst), "kind": a.kind,
                                "points": int(a.points.shape[0]),
                                "outside": int((~rule.inside).sum())})
    timings["attach"] = time.perf_counter() - t
    if not args.report and args.quiet:
        return 0  # nobody reads the measures: on millions of vertices they take seconds
    ratios = shape_ratios(obj, V, U, deformer)
    constraint_error = max_constraint_error(V, U, handles)
    if args.report:
        report = {
            "mesh": str(args.mesh), "output": str(out), "kind": obj.kind,
            "vertices": int(V.shape[0]), "faces": int(F.shape[0]),
            "centers": int(deformer.m), "spheres": int(len(deformer.spheres)),
            "distance": params.distance, "iterations": int(args.iterations),
            "constraint_mode": deformer.constraint_mode,
            "constrained_vertices": int(sum(h.vertices.size for h in handles)),
            "max_constraint_error": constraint_error,
            "volume_ratio": ratios["volume_ratio"],
            "area_ratio": ratios["area_ratio"],
            "flat": bool(deformer.pre.is_flat),
            # max_edge_stretch, p999_edge_stretch (None for a cloud: no edges)
            **(stretch_summary(V, U, F) if F.shape[0] else
               {"max_edge_stretch": None, "p999_edge_stretch": None}),
            "boundary_edges": boundary_edge_count(obj.surface[1]),
            "energy": deformer.energy(),
            "params": deformer.params.to_dict(),
            "cache_hit": bool(deformer.cache_hit),
            "timings_s": timings,
        }
        if obj.kind == "cloud":
            report["normals_estimated"] = bool(obj.normals_estimated)
            report["support_vertices"] = int(obj.support[0].shape[0])
        if obj.kind == "volume":
            report["tetrahedra"] = int(obj.tets.shape[0])
        if attached_report:
            report["attached"] = attached_report
        from .mesh_io import atomic_write
        atomic_write(args.report, json.dumps(report, indent=2).encode())
    if not args.quiet:
        measure = (f"volume ratio {ratios['volume_ratio']:.4f}" if ratios["volume_ratio"] is not None
                   else f"area ratio {ratios['area_ratio']:.4f}" if ratios["area_ratio"] is not None
                   else "no volume or area to compare")
        sys.stderr.write(f"wrote {out}: {measure}, max constraint "
                         f"error {100 * constraint_error:.3f}% of the diagonal\n")
    return 0


def main(argv=None):
    parser = _build_parser()
    args = parser.parse_args(argv)
    try:
        if args.command == "pose":
            return cmd_pose(args)
        if args.command == "animate":
            return cmd_animate(args)
    except IRBFError as exc:
        sys.stderr.write(f"irbf: error: {exc}\n")
        return 2
    except Cancelled as exc:
        sys.stderr.write(f"irbf: {exc}\n")
        return 130
    except KeyboardInterrupt:
        sys.stderr.write("irbf: interrupted\n")
        return 130
    except MemoryError:
        sys.stderr.write("irbf: error: out of memory (try fewer centres or a smaller mesh)\n")
        return 2
    except Exception as exc:  # the promise is one line, never a traceback
        if getattr(args, "debug", False):
            raise
        first = str(exc).splitlines()[0] if str(exc) else ""
        sys.stderr.write(f"irbf: internal error: {type(exc).__name__}: {first} (rerun with --debug)\n")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
