"""irbf_core: cage-free ARAP shape deformation with Interior RBF (Levi & Levin 2014).

The pipeline, one module each: ``mesh_io`` (load) -> ``volume`` (inside by winding number,
voxel interior) -> ``spheres`` and ``sampling`` (rigidity spheres, IRBF centres) ->
``distances`` (interior distances) -> ``basis`` (IRBF rows) -> ``solver`` (local/global) ->
``deformer`` (the facade). No GUI imports here.
"""
from .cache import cache_dir
from .deformer import Deformer, IRBFParams, warm_cache
from .distances import DISTANCE_LABELS, DISTANCE_METHODS
from .errors import Cancelled, IRBFError
from .handles import Handle, load_pose_json, load_sel_def, save_pose_json
from .mesh_io import atomic_write, load_mesh, save_mesh
from .metrics import VertexStretch
from .sampling import SAMPLING_METHODS
from .shapes import creature, tuning_fork

__version__ = "0.1.0"

__all__ = ["Deformer", "IRBFParams", "Handle", "IRBFError", "Cancelled", "load_mesh",
           "save_mesh", "load_pose_json", "save_pose_json", "load_sel_def", "atomic_write",
           "cache_dir", "warm_cache", "DISTANCE_METHODS", "DISTANCE_LABELS", "SAMPLING_METHODS",
           "VertexStretch", "creature", "tuning_fork", "__version__"]
