"""irbf_core: cage-free ARAP shape deformation with Interior RBF (Levi & Levin 2014).

The pipeline, one module each: ``mesh_io`` (load; ``objects`` for point clouds and
tetrahedral meshes too, with ``cloud_io``, ``volume_io``, ``pointcloud``) -> ``volume`` (inside by winding number,
voxel interior) -> ``spheres`` and ``sampling`` (rigidity spheres, IRBF centres) ->
``distances`` (interior distances), gathered by ``precompute`` -> ``basis`` (IRBF rows) ->
``solver`` (local/global) -> ``deformer`` (the facade). ``params`` holds every setting and
what a change of each invalidates; ``flat`` handles shapes on one plane, ``attach`` the
objects that ride along. No GUI imports here.
"""
from .animation import Animation, bake, load_keys_json
from .attach import attached_normals, attachment_tracker, evaluate_anywhere, outside_rule
from .cache import cache_dir
from .cloud_graph import CloudGraph
from .deformer import Deformer, warm_cache, warm_kernels
from .distances import DISTANCE_LABELS, DISTANCE_METHODS
from .errors import Cancelled, IRBFError
from .flat import flat_plane, is_flat, planar_axes
from .export import (frame_path, is_sequence_pattern, read_glb_animation, write_glb,
                     plural, stale_frames, write_sequence)
from .handles import (Handle, PoseFile, load_pose_file, load_pose_json, load_sel_def,
                      parse_sphere_scales, save_pose_json)
from .mesh_io import atomic_write, load_mesh, mesh_hash, save_mesh
from .metrics import VertexStretch, neighbour_edges, neighbour_stretch
from .objects import (PoseObject, deformer_for, load_attachment, load_object, posed_normals,
                      save_object, shape_ratios)
from .params import IRBFParams
from .precompute import is_cached
from .regions import (SurfaceGraph, default_region_radius, geodesic_disc, grow_region, part_at,
                      shrink_region)
from .sampling import SAMPLING_METHODS
from .shapes import creature, tuning_fork
from .symmetry import (detect_symmetry, mirror_map, mirror_plane, mirror_region, reflect_points,
                       reflect_transform)
from .threads import limit_process_threads, single_threaded
from .transforms import interpolate, nudge, transform_fields, transform_from_fields
from .version import __version__

__all__ = ["Deformer", "IRBFParams", "Handle", "IRBFError", "Cancelled", "load_mesh",
           "save_mesh", "load_pose_json", "load_pose_file", "PoseFile", "parse_sphere_scales", "save_pose_json", "load_sel_def", "atomic_write",
           "cache_dir", "mesh_hash", "warm_cache", "warm_kernels", "single_threaded",
           "limit_process_threads", "DISTANCE_METHODS", "DISTANCE_LABELS",
           "SAMPLING_METHODS", "VertexStretch", "creature", "tuning_fork",
           "SurfaceGraph", "default_region_radius", "geodesic_disc", "grow_region", "shrink_region",
           "part_at", "detect_symmetry", "mirror_map", "mirror_plane", "mirror_region",
           "reflect_points", "reflect_transform", "interpolate", "nudge", "transform_fields",
           "transform_from_fields", "Animation", "bake", "load_keys_json", "write_glb",
           "write_sequence", "stale_frames", "plural", "read_glb_animation", "is_sequence_pattern", "frame_path",
           "PoseObject", "load_object", "load_attachment", "save_object", "deformer_for",
           "posed_normals", "shape_ratios", "evaluate_anywhere", "attachment_tracker",
           "attached_normals", "outside_rule", "CloudGraph", "neighbour_edges",
           "neighbour_stretch", "flat_plane", "is_flat", "planar_axes", "is_cached", "__version__"]
