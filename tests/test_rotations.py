"""The compiled local step against the exact SVD answer."""
import numpy as np

from irbf_core.rotations import fit_rotations_svd, fit_rotations_warm, identity_quaternions, local_step, quaternions_to_matrices


def objective(R, C):
    return np.einsum("bij,bij->b", R, C)


def test_matches_svd_on_random_matrices():
    rng = np.random.default_rng(1)
    C = rng.normal(size=(500, 3, 3))
    R = fit_rotations_warm(C, identity_quaternions(500))
    R_ref = fit_rotations_svd(C)
    assert np.abs(np.einsum("bji,bjk->bik", R, R) - np.eye(3)).max() < 1e-12
    assert np.all(np.linalg.det(R) > 0)
    # Same optimum value (the maximiser itself is not unique for low-rank C).
    assert np.all(objective(R_ref, C) - objective(R, C) <= 1e-10 * np.abs(C).sum((1, 2)))


def test_reflections_and_degenerate_inputs():
    C = np.stack([np.diag([1.0, 1.0, -1.0]), np.zeros((3, 3)), np.outer([1, 0, 0], [0, 1, 0]),
                  -np.eye(3)])
    R = fit_rotations_warm(C, identity_quaternions(4))
    assert np.all(np.isfinite(R))
    assert np.allclose(np.linalg.det(R), 1.0)
    assert np.allclose(R[1], np.eye(3))  # C = 0 keeps the previous rotation
    assert objective(R, C)[0] >= objective(fit_rotations_svd(C[:1]), C[:1])[0] - 1e-12


def test_local_step_rotates_targets():
    rng = np.random.default_rng(2)
    targets = rng.normal(size=(50, 3, 3))
    Q, _ = np.linalg.qr(rng.normal(size=(50, 3, 3)))
    Q *= np.sign(np.linalg.det(Q))[:, None, None]
    deformed = np.einsum("bjk,bik->bij", Q, targets)
    rest = rng.normal(size=(50, 3, 3))
    q = identity_quaternions(50)
    rotated, energy = local_step(deformed - rest, rest, targets, np.ones((50, 3)), q)
    assert np.allclose(quaternions_to_matrices(q), Q, atol=1e-8)
    assert np.allclose(rotated + rest, deformed, atol=1e-8)
    assert abs(energy) < 1e-12
    # With a perturbed target the energy is the weighted squared residual.
    weights = rng.random((50, 3))
    GY = deformed - rest + 0.1
    rotated, energy = local_step(GY, rest, targets, weights, q)
    assert np.isclose(energy, np.sum(weights[..., None] * (rotated - GY) ** 2))


def test_degenerate_inputs_give_rotations():
    rng = np.random.default_rng(5)
    C = np.eye(3)[None] + 0.3 * rng.normal(size=(4, 3, 3))
    expected = fit_rotations_svd(C)
    for scale in (1e-200, 1e200):  # the adjugate is cubic in C: no overflow, no underflow
        assert np.allclose(fit_rotations_warm(C * scale, identity_quaternions(4)), expected, atol=1e-8)
    bad = np.array([[0.0, 0.0, 0.0, 0.0], [np.nan] * 4, [np.inf, 0, 0, 0], [1.0, 0, 0, 0]])
    R = fit_rotations_warm(np.concatenate([np.zeros((3, 3, 3)), C[:1]]), bad)
    assert np.isfinite(R).all() and np.isfinite(bad).all()
    assert np.allclose(R[:3], np.eye(3)) and np.allclose(R[3], expected[0], atol=1e-8)


def test_spheres_the_vector_pass_leaves_unsettled_are_finished_alone():
    # Near-rotation inputs settle within the vector pass's fixed Newton steps; stretched and
    # random ones do not and are finished one by one. Mixed in one call, every sphere must
    # get the exact rotation and its quaternion, whichever path it took.
    from irbf_core.rotations import _horn_vector_pass

    rng = np.random.default_rng(11)
    n = 300
    Q = fit_rotations_svd(rng.normal(size=(n, 3, 3)))
    near = Q @ (np.diag([1.0, 0.95, 0.9]) + 0.02 * rng.normal(size=(n, 3, 3)))
    far = rng.normal(size=(n, 3, 3)) * np.array([1.0, 1e-3, 1e-3])[:, None]
    C = np.concatenate([near, far])[rng.permutation(2 * n)]
    Cs = np.ascontiguousarray(C.reshape(-1, 9).T)
    q_prev = np.ascontiguousarray(identity_quaternions(2 * n).T)
    unsettled = np.empty(2 * n)
    _horn_vector_pass(Cs, q_prev, np.empty((4, 2 * n)), unsettled)
    assert 0 < (unsettled > 0).sum() < 2 * n  # both paths are taken

    q = identity_quaternions(2 * n)
    R = fit_rotations_warm(C, q)
    R_ref = fit_rotations_svd(C)
    assert np.all(objective(R_ref, C) - objective(R, C) <= 1e-10 * np.abs(C).sum((1, 2)))
    assert np.abs(quaternions_to_matrices(q) - R).max() < 1e-12
    assert np.abs(R[unsettled <= 0] - R_ref[unsettled <= 0]).max() < 1e-6
