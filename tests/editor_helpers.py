"""Shapes and set-ups shared by the editor's tests."""
import numpy as np

from irbf_core import load_mesh, save_mesh, tuning_fork


def saved_mesh(path, V, F):
    """Save (V, F) and return what the file holds (its content hash is what sessions check)."""
    save_mesh(path, V, F)
    return load_mesh(path)


def fork_file(folder, subdivisions=3):
    V, F = tuning_fork(subdivisions=subdivisions)
    path = folder / "fork.obj"
    save_mesh(path, V, F)
    return path


def symmetric_critter(resolution=48):
    """A body with two legs at y = +-0.45 and a head on the plane y = 0, by marching cubes on a
    grid symmetric about y = 0: the vertex set is mirror symmetric to rounding."""
    from irbf_core.shapes import _capsule_sdf, _smooth_union, implicit_mesh

    def sdf(X):
        d = np.linalg.norm((X - [0, 0, 0.8]) / [0.9, 0.6, 0.45], axis=1) * 0.45 - 0.45
        for y in (0.45, -0.45):
            d = _smooth_union(d, _capsule_sdf(X, np.array([0.2, y * 0.8, 0.6]), np.array([0.3, y, 0.0]), 0.15), 0.12)
        head = _capsule_sdf(X, np.array([0.7, 0.0, 1.0]), np.array([1.1, 0.0, 1.3]), 0.2)
        return _smooth_union(d, head, 0.12)

    lo, hi = np.array([-1.2, -1.5, -0.4]), np.array([1.5, 1.5, 2.0])  # y: the longest side
    return implicit_mesh(sdf, lo, hi, resolution)
