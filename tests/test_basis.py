import numpy as np
import pytest

from irbf_core.basis import (affine_coefficients, basis_rbf, evaluate, fine_coefficient_rows, irbf_basis,
                             normalized_rbf)
from irbf_core.distances import make_interior_distance


@pytest.mark.parametrize("kernel", ["gaussian", "imq"])
def test_normalized_rbf_sums_to_one_and_affine_maps_are_exact(kernel):
    rng = np.random.default_rng(0)
    C = rng.normal(size=(30, 3))
    P = rng.normal(size=(200, 3))
    d = make_interior_distance("euclidean", None, None, C)
    D = d(P)
    assert np.allclose(D, np.linalg.norm(P[:, None] - C[None], axis=2))
    phi = normalized_rbf(D, 0.1, kernel=kernel)
    assert np.allclose(phi.sum(1), 1.0, atol=1e-12)
    assert np.all(phi >= 0)
    # every point's nearest centre has weight, even where a Gaussian underflows elsewhere
    assert np.all(phi[np.arange(len(P)), D.argmin(1)] > 0)
    T = np.eye(4)
    T[:3, :3] = rng.normal(size=(3, 3))
    T[:3, 3] = rng.normal(size=3)
    X = affine_coefficients(T, 30)
    assert np.allclose(irbf_basis(P, D, 0.1, kernel=kernel) @ X, P @ T[:3, :3].T + T[:3, 3])
    assert np.allclose(evaluate(P, phi.astype(np.float32), X), P @ T[:3, :3].T + T[:3, 3])


def test_constant_coefficients_translate():
    # All a_j equal to v translate by v: translation is represented twice (the gauge trap).
    rng = np.random.default_rng(1)
    C, P = rng.normal(size=(10, 3)), rng.normal(size=(50, 3))
    phi = normalized_rbf(np.linalg.norm(P[:, None] - C[None], axis=2), 0.2)
    X = np.zeros((14, 3))
    X[:3] = np.eye(3)
    X[4:] = [0.5, -1.0, 2.0]
    assert np.allclose(evaluate(P, phi, X), P + [0.5, -1.0, 2.0])


def test_a_fine_width_adds_a_narrower_block_on_the_same_centres():
    rng = np.random.default_rng(2)
    C, P = rng.normal(size=(12, 3)), rng.normal(size=(40, 3))
    D = np.linalg.norm(P[:, None] - C[None], axis=2)
    assert np.array_equal(basis_rbf(D, 0.3), normalized_rbf(D, 0.3))
    both = basis_rbf(D, 0.3, fine_width=0.5)
    assert both.shape == (40, 24)
    assert np.allclose(both[:, :12], normalized_rbf(D, 0.3))
    assert np.allclose(both[:, 12:], normalized_rbf(D, 0.15))
    assert np.allclose(both[:, 12:].sum(1), 1.0)
    # the narrow block is more local: its weights concentrate on the nearest centre
    near = D.argmin(1)
    assert np.all(both[np.arange(40), 12 + near] > both[np.arange(40), near])


def test_a_two_scale_deformer_moves_rigidly_and_penalises_its_fine_block():
    from irbf_core import Deformer, Handle, IRBFParams
    from irbf_core.errors import IRBFError
    from scipy.spatial.transform import Rotation
    from irbf_core.shapes import u_shape

    with pytest.raises(IRBFError, match="fine_width"):
        IRBFParams(fine_width=1.5).check()
    V, F = u_shape()
    d = Deformer(V, F, IRBFParams(n_centers=30, grid_resolution=32, fine_width=0.5, fine_gap=0.0))
    assert d.rbf_directions.shape[0] == 60 and d.rank > 29 and d.basis.fine_count == 30
    rows = fine_coefficient_rows(d.basis)
    assert rows.shape == (30, 4 + d.rank)
    # the penalty rows read the fine block of the coefficients a = W z
    X = np.random.default_rng(3).normal(size=(4 + d.rank, 3))
    d.X = X
    assert np.allclose(rows @ X, d.rbf_coefficients()[30:])
    # both ends moved by one rigid motion: the solution is that motion, met with no RBF part
    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec([0.2, 0.5, 0.1]).as_matrix()
    T[:3, 3] = [0.1, -0.2, 0.3]
    ends = [np.flatnonzero(V[:, 2] < 0.1), np.flatnonzero(V[:, 2] > 1.1)]
    d.reset_pose()
    d.set_handles([Handle(ends[0], T), Handle(ends[1], T)])
    d.solve(60)
    size = np.linalg.norm(V.max(0) - V.min(0))
    assert np.abs(d.vertices() - (V @ T[:3, :3].T + T[:3, 3])).max() < 1e-3 * size


def test_a_fine_block_on_some_centres_is_those_columns_of_the_whole_one():
    rng = np.random.default_rng(5)
    C, P = rng.normal(size=(12, 3)), rng.normal(size=(40, 3))
    D = np.linalg.norm(P[:, None] - C[None], axis=2)
    some = np.array([1, 4, 9])
    part = basis_rbf(D, 0.3, fine_width=0.5, fine_centres=some)
    assert part.shape == (40, 15)
    assert np.allclose(part[:, 12:], basis_rbf(D, 0.3, fine_width=0.5)[:, 12 + some])
    assert basis_rbf(D, 0.3, fine_width=0.5, fine_centres=some[:0]).shape == (40, 12)


def test_fine_functions_go_to_centres_beside_the_slot_and_nowhere_without_one():
    # The U's prongs face each other across the slot: through the interior, a point across is
    # down one prong and up the other. Centres there get a fine function, on both prongs; the
    # straight distances of Euclidean see no gap, and neither does a capsule's interior.
    import trimesh

    from irbf_core import Deformer, IRBFParams
    from irbf_core.basis import gap_centres
    from irbf_core.shapes import u_shape

    V, F = u_shape()
    d = Deformer(V, F, IRBFParams(distance="fmm", n_centers=40, grid_resolution=48, fine_width=0.5))
    pre, h = d.pre, d.params.h
    chosen = gap_centres(pre.Vn, pre.D_vertices, pre.centers, h, d.params.fine_gap)
    assert np.array_equal(chosen, d.basis.fine_centres) and 0 < chosen.size < pre.m
    x, _, z = d.frame.from_unit(pre.centers)[chosen].T
    walls = (z > 0.35) & (np.abs(np.abs(x) - 0.2) < 0.01)  # the prongs' faces across the slot
    assert np.any(walls & (x < 0)) and np.any(walls & (x > 0))
    # each chosen centre sees a point within h that is more than fine_gap h farther inside
    E = np.linalg.norm(pre.Vn[:, None] - pre.centers[None, chosen], axis=2)
    detour = np.where(E < h, pre.D_vertices[:, chosen] - E, 0.0).max(axis=0)
    assert np.all(detour > d.params.fine_gap * h)
    assert d.rbf_directions.shape[0] == pre.m + chosen.size
    straight = Deformer(V, F, IRBFParams(n_centers=40, fine_width=0.5))
    assert straight.basis.fine_count == 0
    m = trimesh.creation.capsule(height=1.5, radius=0.4, count=(16, 16))
    round_ = Deformer(np.asarray(m.vertices), np.asarray(m.faces),
                      IRBFParams(distance="fmm", n_centers=40, grid_resolution=48, fine_width=0.5))
    assert round_.basis.fine_count == 0


def test_a_negative_fine_gap_is_refused():
    from irbf_core import IRBFParams
    from irbf_core.errors import IRBFError

    with pytest.raises(IRBFError, match="fine_gap"):
        IRBFParams(fine_gap=-0.1).check()
