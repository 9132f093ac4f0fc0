"""The facade: every setting takes effect, and the same way whether given at construction or
changed later."""
import numpy as np
import pytest
from conftest import capsule, end_handles

from irbf_core import Deformer, Handle, IRBFParams
from irbf_core.basis import AFFINE_ROWS

V, F = capsule(count=(16, 16))
DIAG = float(np.linalg.norm(np.ptp(V, axis=0)))
BASE = dict(n_centers=50, grid_resolution=32)


def bend():
    """A 90-degree bend of the capsule's top about x, its bottom anchored."""
    bottom, top = end_handles(V)
    T = np.eye(4)
    T[1:3, 1:3] = [[0.0, -1.0], [1.0, 0.0]]
    pivot = V[bottom].mean(axis=0)
    T[:3, 3] = pivot - T[:3, :3] @ pivot
    return [Handle(bottom), Handle(top, T)]


def bent(d, iterations=40):
    d.reset_pose()
    d.set_handles(bend())
    d.solve(iterations)
    return d.vertices()


@pytest.fixture(scope="module")
def default():
    return Deformer(V, F, IRBFParams(**BASE))


@pytest.mark.parametrize("name, value", [("h", 0.3), ("rim_weight", 0.0), ("rim_weight", 1.0),
                                         ("lam", 1e-4), ("kernel", "imq")])
def test_a_solve_setting_changes_a_bent_pose(default, name, value):
    other = Deformer(V, F, IRBFParams(**BASE, **{name: value}))
    change = np.abs(bent(other) - bent(default)).max() / DIAG
    assert change > 1e-3, f"{name}={value} moved the bent pose by only {change:.1e} of the diagonal"


@pytest.mark.parametrize("name, value", [("h", 0.3), ("rim_weight", 0.0), ("lam", 1e-4),
                                         ("kernel", "imq"), ("weight_power", 2.0)])
def test_set_params_gives_what_construction_gives(name, value):
    built = Deformer(V, F, IRBFParams(**BASE, **{name: value}))
    changed = Deformer(V, F, IRBFParams(**BASE))
    bent(changed)  # a pose before the change must not matter
    changed.set_params(**{name: value})
    assert changed.params == built.params
    assert np.allclose(bent(changed), bent(built), atol=1e-9 * DIAG)


def test_vertex_rows_are_the_kernel_of_the_distance_at_this_h():
    # Written out here, not through irbf_core.basis: a basis built with any other h fails.
    for h in (0.12, 0.3):
        d = Deformer(V, F, IRBFParams(**BASE, h=h))
        D = d.distance(d.Vn[::5])
        phi = np.exp(-(D ** 2 - (D ** 2).min(axis=1, keepdims=True)) / h ** 2)
        phi /= phi.sum(axis=1, keepdims=True)
        rows = d.vertex_rbf_rows(np.arange(0, V.shape[0], 5))
        assert np.allclose(rows, phi @ d.rbf_directions, atol=1e-6)
        # and the full row reproduces the vertex through the affine part
        assert np.allclose(d.Vn[::5], np.hstack([d.Vn[::5], np.ones((rows.shape[0], 1)), rows])
                           @ np.vstack([np.eye(3), np.zeros((1 + d.rank, 3))]))


def test_rim_weight_reaches_the_solver():
    # The octahedron's rims add a rotation-free bending term to the factored matrix; without
    # rims (the paper's three diameters) that term is absent.
    with_rims = Deformer(V, F, IRBFParams(**BASE, rim_weight=0.5))
    without = Deformer(V, F, IRBFParams(**BASE, rim_weight=0.0))
    for d in (with_rims, without):
        d.set_handles(bend())
    assert without._solver_data().Q_free is None or np.abs(without._solver_data().Q_free).max() == 0
    Q = with_rims._solver_data().Q_free
    assert Q is not None and np.abs(Q[AFFINE_ROWS:, AFFINE_ROWS:]).max() > 0
