import contextlib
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


#: The headless window of the tests (:func:`egl`), and a desktop's (:func:`desktop_window`).
HEADLESS_WINDOW = (640, 360)
DESKTOP_WINDOW = (1280, 720)


@pytest.fixture(scope="session")
def egl():
    """Polyscope initialised once on its headless EGL backend (Mesa), at
    :data:`HEADLESS_WINDOW`; skips the test where headless OpenGL is unavailable. Mesa draws
    on the CPU, so a frame costs in proportion to its pixels; a test of the layout sets a
    desktop-sized window while it looks (:func:`desktop_window`)."""
    ps = pytest.importorskip("polyscope")
    try:
        ps.set_allow_headless_backends(True)
        if not ps.is_initialized():
            ps.init("openGL3_egl")
    except Exception as exc:  # Polyscope raises a plain RuntimeError without EGL
        pytest.skip(f"headless OpenGL unavailable: {exc}")
    ps.set_window_size(*HEADLESS_WINDOW)
    # frame_tick would otherwise skip callbacks that come faster than the display rate.
    ps.set_frame_tick_limit_fps_mode("ignore_limits")
    return ps


@contextlib.contextmanager
def desktop_window(ps, size=DESKTOP_WINDOW):
    """The headless window at a desktop size inside the block, then back to the small one."""
    ps.set_window_size(*size)
    try:
        yield
    finally:
        ps.set_window_size(*HEADLESS_WINDOW)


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


def tet_box(n=4, size=(0.6, 0.6, 2.0)):
    """A box of tetrahedra (P (v, 3), T (t, 4)): an n x n x 3n grid of cubes, six positively
    oriented tetrahedra each (Kuhn's split)."""
    axes = [np.linspace(-s / 2, s / 2, k + 1) for s, k in zip(size, (n, n, 3 * n))]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    idx = np.arange(grid[..., 0].size).reshape(grid.shape[:3])
    P = grid.reshape(-1, 3)
    corners = np.stack([idx[i:idx.shape[0] - 1 + i, j:idx.shape[1] - 1 + j, k:idx.shape[2] - 1 + k].ravel()
                        for i in (0, 1) for j in (0, 1) for k in (0, 1)], axis=1)
    paths = [(0, 1, 3, 7), (0, 1, 5, 7), (0, 2, 3, 7), (0, 2, 6, 7), (0, 4, 5, 7), (0, 4, 6, 7)]
    T = np.vstack([corners[:, list(p)] for p in paths])
    a, b, c, d = (P[T[:, i]] for i in range(4))
    negative = np.einsum("ij,ij->i", b - a, np.cross(c - a, d - a)) < 0
    T[negative] = T[negative][:, [0, 2, 1, 3]]
    return P, T


def sampled_cloud(V, F, count, seed=0):
    """``count`` area-uniform random points (count, 3) of the surface (V, F)."""
    import igl

    _, _, P = igl.random_points_on_mesh(count, V, F, seed=seed)
    return np.asarray(P, dtype=np.float64)
