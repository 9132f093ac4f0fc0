import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
DATA = ROOT.parent / "shared" / "data"
# Caches and autosaves of the tests go to a folder of their own, never the user's.
os.environ.setdefault("IRBF_CACHE_DIR", tempfile.mkdtemp(prefix="irbf-test-cache-"))


def shared_data(*parts):
    """Path inside ../shared/data, or skip the test when the folder is absent."""
    path = DATA.joinpath(*parts)
    if not path.exists():
        pytest.skip(f"test data not found: {path}")
    return path


def capsule(radius=0.3, height=2.0, count=(24, 24)):
    """A watertight capsule along z (V, F), made by trimesh."""
    import trimesh

    m = trimesh.creation.capsule(height=height, radius=radius, count=list(count))
    return np.asarray(m.vertices, dtype=np.float64), np.asarray(m.faces, dtype=np.int64)


@pytest.fixture(scope="session")
def capsule_mesh():
    return capsule()


@pytest.fixture(scope="session")
def capsule_deformer(capsule_mesh):
    from irbf_core import Deformer, IRBFParams

    V, F = capsule_mesh
    return Deformer(V, F, IRBFParams(n_centers=60, grid_resolution=40))


def end_handles(V, fraction=0.1):
    """Vertex ids of the bottom and top ``fraction`` of a shape along z."""
    z = V[:, 2]
    lo, hi = np.quantile(z, [fraction, 1 - fraction])
    return np.flatnonzero(z <= lo), np.flatnonzero(z >= hi)


@pytest.fixture(scope="session")
def thin_limbed():
    """A quadruped (user frame) whose legs (radius 0.8% of the diagonal) and tail (0.5%,
    tapering) are thinner than the smallest sphere a largest-first packing of 200 spheres
    leaves (1.65% of the diagonal)."""
    from irbf_core.shapes import quadruped

    return quadruped(7, faces=12000, leg_radius=0.035, tail_radius=0.02)
