import numpy as np
import pytest

from irbf_core.basis import affine_coefficients, evaluate, irbf_basis, normalized_rbf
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
