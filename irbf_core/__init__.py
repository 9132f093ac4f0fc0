"""irbf_core: cage-free ARAP shape deformation with Interior RBF (Levi & Levin 2014).

The pipeline, one module each: ``mesh_io`` (load) -> ``volume`` (inside by winding number,
voxel interior) -> ``spheres`` and ``sampling`` (rigidity spheres, IRBF centres) ->
``distances`` (interior distances), gathered by ``precompute`` -> ``basis`` (IRBF rows) ->
``solver`` (local/global) -> ``deformer`` (the facade). ``params`` holds every setting and
what a change of each invalidates. No GUI imports here.
"""
from .cache import cache_dir
from .deformer import Deformer, warm_cache
from .distances import DISTANCE_LABELS, DISTANCE_METHODS
from .errors import Cancelled, IRBFError
from .handles import Handle, load_pose_json, load_sel_def, save_pose_json
from .mesh_io import atomic_write, load_mesh, mesh_hash, save_mesh
from .params import IRBFParams
from .sampling import SAMPLING_METHODS
from .version import __version__

__all__ = ["Deformer", "IRBFParams", "Handle", "IRBFError", "Cancelled", "load_mesh",
           "save_mesh", "load_pose_json", "save_pose_json", "load_sel_def", "atomic_write",
           "cache_dir", "mesh_hash", "warm_cache", "DISTANCE_METHODS", "DISTANCE_LABELS",
           "SAMPLING_METHODS", "__version__"]
