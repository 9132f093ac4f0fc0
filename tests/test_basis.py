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
    d = Deformer(V, F, IRBFParams(n_centers=30, grid_resolution=32, fine_width=0.5))
    assert d.rbf_directions.shape[0] == 60 and d.rank > 29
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
