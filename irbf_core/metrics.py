"""Quality measures of a deformation."""
from __future__ import annotations

import numpy as np


def signed_volume(V, F):
    """Enclosed volume of a triangle mesh by the divergence theorem (sign from orientation)."""
    V = np.asarray(V, dtype=np.float64)
    a, b, c = V[F[:, 0]], V[F[:, 1]], V[F[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


def volume_ratio(V_rest, V_posed, F):
    """Volume of the posed mesh over the rest volume (1 is perfect preservation)."""
    return signed_volume(V_posed, F) / signed_volume(V_rest, F)


def bounding_box_diagonal(V):
    V = np.asarray(V, dtype=np.float64)
    return float(np.linalg.norm(V.max(axis=0) - V.min(axis=0)))


def max_constraint_error(V_rest, V_posed, handles):
    """Largest distance between a handle vertex and its target, over the bounding-box diagonal."""
    worst = 0.0
    for h in handles:
        err = np.linalg.norm(np.asarray(V_posed)[h.vertices] - h.targets(V_rest), axis=1)
        worst = max(worst, float(err.max()))
    return worst / bounding_box_diagonal(V_rest)


def boundary_edge_count(F):
    """Number of edges used by exactly one triangle (0 for a closed surface)."""
    F = np.asarray(F)
    edges = np.sort(np.vstack([F[:, [0, 1]], F[:, [1, 2]], F[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return int(np.sum(counts == 1))
