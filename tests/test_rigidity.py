"""The spheres' rigidity structures: what their energy sees of a deformation."""
import numpy as np
import pytest

from irbf_core.rigidity import STRUCTURES, edge_rows, rest_edges, sphere_weights, structure_edges, structure_points
from irbf_core.rotations import fit_rotations_svd


def structure_energy(structure, deform, radius=0.1):
    """Best-rotation energy sum_e |M e - e'|^2 of one sphere at the origin under ``deform``."""
    plus, minus = structure_points(np.zeros((1, 3)), np.array([radius]))
    pairs = structure_edges(structure)
    rest = edge_rows(plus, minus, pairs)[0]
    moved = edge_rows(deform(plus[0])[None], deform(minus[0])[None], pairs)[0]
    M = fit_rotations_svd(np.einsum("ej,ek->jk", moved, rest)[None])[0]
    return float(np.sum((rest @ M.T - moved) ** 2))


def test_edge_counts_and_rest_lengths():
    assert structure_edges("diameters").shape == (3, 2)
    assert structure_edges("octahedron").shape == (15, 2)
    r = np.array([0.5, 2.0])
    lengths = np.linalg.norm(rest_edges(r, "octahedron"), axis=2)
    assert np.allclose(lengths[:, :3], 2 * r[:, None])                # diameters
    assert np.allclose(lengths[:, 3:], np.sqrt(2) * r[:, None])       # octahedron rims
    with pytest.raises(ValueError):
        structure_edges("cube")


@pytest.mark.parametrize("structure", STRUCTURES)
def test_weights_are_normalised(structure):
    r = np.array([0.1, 0.2, 0.3])
    w = sphere_weights(r, 1.0, structure)
    assert w.shape == (3, structure_edges(structure).shape[0])
    assert np.isclose(np.sum(w * np.sum(rest_edges(r, structure) ** 2, axis=2)), 1.0)


@pytest.mark.parametrize("structure", STRUCTURES)
def test_rigid_motions_cost_nothing_and_linear_maps_are_isotropic(structure):
    rng = np.random.default_rng(1)
    R = fit_rotations_svd(rng.normal(size=(1, 3, 3)))[0]
    assert structure_energy(structure, lambda P: P @ R.T + [1.0, -2.0, 0.5]) < 1e-20
    # A stretch costs the same along any direction: c r^2 ||J - I||^2, c = 4 (+ 8 with rims).
    c = {"diameters": 4.0, "octahedron": 12.0}[structure]
    for axis in np.eye(3)[:2] @ R.T:
        J = np.eye(3) + 0.01 * np.outer(axis, axis)
        assert np.isclose(structure_energy(structure, lambda P: P @ J.T), c * 0.1 ** 2 * 0.01 ** 2, rtol=1e-3)


def test_only_the_octahedron_sees_a_bend_through_its_centre():
    # Bending of a beam along x in the x-y plane: u_x = -k x y, u_y = k x^2 / 2. Every
    # diameter keeps its length and direction, so three diameters cannot tell it from rest.
    k = 0.5

    def bend(P):
        x, y = P[:, 0], P[:, 1]
        return P + np.column_stack([-k * x * y, 0.5 * k * x * x, np.zeros_like(x)])

    assert structure_energy("diameters", bend) < 1e-12
    assert structure_energy("octahedron", bend) > 1e-6


def test_octahedron_equals_weighted_diameters_plus_bending():
    # The solver never builds the 15 edges: for any deformation, any rotation and any
    # prescribed transform, the octahedron's energy is the diameters' at weight 1 + 2 rho plus
    # 4 rho sum |m_i - m_j|^2 over the diameters' midpoints (irbf_core/rigidity.py).
    from irbf_core.rigidity import bending_rows, octahedron_weights

    rng = np.random.default_rng(3)
    radii = np.array([0.1, 0.25])
    plus, minus = structure_points(rng.normal(size=(2, 3)), radii)

    def deform(P):
        return P + 0.1 * np.sin(3 * P[..., [1, 2, 0]]) + 0.05 * P ** 2

    moved_plus, moved_minus = deform(plus), deform(minus)
    S = np.eye(3) + 0.1 * rng.normal(size=(2, 3, 3))
    M = fit_rotations_svd(rng.normal(size=(2, 3, 3)))
    rho, power = 0.25, 1.0

    def energy(structure, weights):
        pairs = structure_edges(structure)
        rest = edge_rows(*structure_points(np.zeros((2, 3)), radii), pairs)
        moved = edge_rows(moved_plus, moved_minus, pairs)
        target = np.einsum("bjk,bek->bej", np.einsum("bij,bjk->bik", M, S), rest)
        return float(np.sum(weights * np.sum((target - moved) ** 2, axis=2)))

    full = energy("octahedron", sphere_weights(radii, power, "octahedron", rho))
    w_diam, w_bend = octahedron_weights(radii, power, rho)
    bend = bending_rows(moved_plus, moved_minus)
    split = energy("diameters", w_diam) + float(np.sum(w_bend * np.sum(bend ** 2, axis=2)))
    assert full > 0 and np.isclose(full, split, rtol=1e-12)
    assert np.allclose(bending_rows(plus, minus), 0.0)  # nothing at rest
