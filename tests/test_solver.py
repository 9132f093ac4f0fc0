"""The local/global solver: exactness on affine poses, energy decrease, constraints."""
import numpy as np
import pytest
from conftest import end_handles

from irbf_core import Handle
from irbf_core.errors import IRBFError
from irbf_core.metrics import max_constraint_error


def rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def transform(R=np.eye(3), t=(0, 0, 0), s=1.0):
    T = np.eye(4)
    T[:3, :3] = s * R
    T[:3, 3] = t
    return T


def fresh(deformer):
    deformer.set_params(constraint_mode="auto")
    deformer.reset_pose()
    deformer.set_sphere_transforms(np.tile(np.eye(3), (len(deformer.spheres), 1, 1)))
    return deformer


def test_rest_pose_returns_input(capsule_deformer, capsule_mesh):
    V, F = capsule_mesh
    d = fresh(capsule_deformer)
    bottom, top = end_handles(V)
    d.set_handles([Handle(bottom), Handle(top)])
    d.solve(20)
    U = d.vertices()
    assert np.abs(U - V).max() <= 1e-9 * np.linalg.norm(V.max(0) - V.min(0))


@pytest.mark.parametrize("mode", ["soft", "hard"])
def test_rigid_motion_of_all_handles_is_reproduced(capsule_deformer, capsule_mesh, mode):
    V, F = capsule_mesh
    d = fresh(capsule_deformer)
    d.set_params(constraint_mode=mode)
    T = transform(rotation([1, 2, 3], 0.9), t=(0.5, -1.0, 2.0))
    if mode == "hard":  # few points: hard constraints need fewer points than centres
        handles = [Handle(np.arange(0, V.shape[0], V.shape[0] // 8), T)]
    else:
        bottom, top = end_handles(V)
        handles = [Handle(bottom, T), Handle(top, T)]
    d.set_handles(handles)
    d.solve(30)
    expected = V @ T[:3, :3].T + T[:3, 3]
    assert d.constraint_mode == mode
    assert np.abs(d.vertices() - expected).max() < 1e-5


def test_uniform_sphere_scale_with_scaled_handles_gives_scaled_shape(capsule_deformer, capsule_mesh):
    V, F = capsule_mesh
    d = fresh(capsule_deformer)
    s = 1.7
    d.set_sphere_transforms(np.tile(s * np.eye(3), (len(d.spheres), 1, 1)))
    bottom, top = end_handles(V)
    T = transform(s=s)
    d.set_handles([Handle(bottom, T), Handle(top, T)])
    d.solve(30)
    assert np.abs(d.vertices() - s * V).max() < 1e-5


def test_energy_never_rises_and_constraints_are_met(capsule_deformer, capsule_mesh):
    V, F = capsule_mesh
    d = fresh(capsule_deformer)
    bottom, top = end_handles(V)
    T = transform(rotation([1, 0, 0], np.pi / 2), t=(0, -0.8, -0.4))
    handles = [Handle(bottom), Handle(top, T)]
    d.set_handles(handles)
    energies = []
    d.solve(60, energies=energies)
    e = np.array(energies)
    # Rises beyond rounding would show a broken step; the global matrix has a condition number
    # near 1e11 (smooth basis, stiff soft constraints), so rounding alone reaches ~1e-7 of E.
    assert np.all(np.diff(e) <= 1e-6 * e[0]), "energy rose between iterations"
    assert e[-1] < 0.5 * e[0]
    assert max_constraint_error(V, d.vertices(), handles) < 0.005


def test_hard_constraints_are_exact(capsule_deformer, capsule_mesh):
    V, F = capsule_mesh
    d = fresh(capsule_deformer)
    d.set_params(constraint_mode="hard")
    bottom, top = end_handles(V, 0.02)
    handles = [Handle(bottom[:3]), Handle(top[:3], transform(t=(0.3, 0.2, 0.1)))]
    d.set_handles(handles)
    d.solve(20)
    assert d.constraint_mode == "hard"
    assert max_constraint_error(V, d.vertices(), handles) < 1e-9


def test_too_many_hard_constraints_is_a_clear_error(capsule_deformer, capsule_mesh):
    V, F = capsule_mesh
    d = fresh(capsule_deformer)
    d.set_params(constraint_mode="hard")
    d.set_handles([Handle(np.arange(V.shape[0]))])
    with pytest.raises(IRBFError, match="too many"):
        d.solve(1)


def test_auto_mode_meets_dependent_points_softly(capsule_deformer, capsule_mesh):
    # A constrained point given twice (a seam's duplicate vertex, two handles on one vertex):
    # no KKT system exists. Hard mode says so; auto mode (the editor's) meets the points
    # softly instead of failing the frame.
    from irbf_core.solver import solver_precompute

    V, F = capsule_mesh
    d = fresh(capsule_deformer)
    bottom, top = end_handles(V, 0.02)
    d.set_handles([Handle(bottom[:3]), Handle(top[:3], transform(t=(0.2, 0, 0)))])
    data = d._solver_data()
    assert data.mode == "hard"
    B = np.vstack([data.B, data.B[:1]])
    with pytest.raises(IRBFError, match="dependent"):
        solver_precompute(data.G, data.weights, B, data.lam, mode="hard")
    soft = solver_precompute(data.G, data.weights, B, data.lam, mode="auto")
    assert soft.mode == "soft"
    assert np.all(np.isfinite(soft.H_inv))


def test_moving_handles_does_not_refactor(capsule_deformer, capsule_mesh):
    V, F = capsule_mesh
    d = fresh(capsule_deformer)
    bottom, top = end_handles(V)
    d.set_handles([Handle(bottom), Handle(top)])
    first = d._solver_data()
    d.set_handles([Handle(bottom), Handle(top, transform(t=(0.1, 0, 0)))])
    assert d._solver_data() is first
    d.set_handles([Handle(bottom), Handle(top[:-1])])
    assert d._solver_data() is not first


def test_evaluate_other_points_matches_vertices(capsule_deformer, capsule_mesh):
    V, F = capsule_mesh
    d = fresh(capsule_deformer)
    bottom, top = end_handles(V)
    d.set_handles([Handle(bottom), Handle(top, transform(rotation([0, 1, 0], 0.7)))])
    d.solve(20)
    # The same coefficients applied to the vertices as a point cloud give the mesh's answer
    # (up to the float32 storage of the per-vertex basis).
    assert np.abs(d.evaluate(V[::7]) - d.vertices()[::7]).max() < 1e-5


def test_group_moments_give_the_direct_constraint_terms(capsule_deformer, capsule_mesh):
    from irbf_core.solver import _other_terms, _SoftTerm, group_constraint_terms, group_targets

    V, F = capsule_mesh
    d = fresh(capsule_deformer)
    bottom, top = end_handles(V)
    d.set_handles([Handle(bottom, transform(rotation([0, 0, 1], 0.3), t=(0.1, 0, 0))),
                   Handle(top, transform(rotation([1, 0, 0], 1.1), t=(0, 0.2, -0.3)))])
    data = d._solver_data()
    Q = group_targets(data, d._moments, d._transforms_unit)
    direct = _SoftTerm(data, Q)
    fast = _SoftTerm(data, group_constraint_terms(d._moments, d._transforms_unit))
    assert np.allclose(direct.BtD, fast.BtD) and np.isclose(direct.DtD, fast.DtD)
    # the energy's terms but the spheres', as the compiled pass sums them
    Y = np.random.default_rng(2).normal(size=d.X.shape) * 0.01
    quadratic = float(np.sum(Y * (data.Q_energy @ Y)))
    expected = quadratic + fast.scale * (fast.DtD - 2.0 * float(np.sum(Y * fast.BtD)))
    assert np.isclose(_other_terms(data, fast, Y), expected, rtol=1e-12, atol=0)
    fast.active = False
    assert np.isclose(_other_terms(data, fast, Y), quadratic, rtol=1e-12, atol=0)
    # and the explicit targets are the handles' transforms of the rest vertices
    assert np.allclose(d.frame.from_unit(Q), np.vstack([h.targets(V) for h in d.handles])[
        np.argsort(np.concatenate([h.vertices for h in d.handles]))])


def test_set_handle_transforms_matches_set_handles(capsule_deformer, capsule_mesh):
    V, F = capsule_mesh
    bottom, top = end_handles(V)
    T = transform(rotation([0, 1, 0], 0.5), t=(0.2, 0, 0))
    d = fresh(capsule_deformer)
    d.set_handles([Handle(bottom), Handle(top, T)])
    d.solve(15)
    expected = d.vertices()
    d = fresh(capsule_deformer)
    d.set_handles([Handle(bottom), Handle(top)])
    factor = d._solver_data()
    d.set_handle_transforms([np.eye(4), T])
    assert d._solver_data() is factor
    d.solve(15)
    assert np.allclose(d.vertices(), expected, atol=1e-9)


@pytest.mark.parametrize("mode", ["soft", "hard"])
@pytest.mark.parametrize("jump", ["drag", "undo"])
def test_energy_never_rises_after_a_warm_started_jump(capsule_deformer, capsule_mesh, mode, jump):
    # A warm start far from the new minimum (a fast drag, an undo that keeps the coefficients)
    # is where an accelerated step that raises the energy would be taken.
    V, F = capsule_mesh
    d = fresh(capsule_deformer)
    d.set_params(constraint_mode=mode)
    bottom, top = end_handles(V, 0.02 if mode == "hard" else 0.1)
    if mode == "hard":
        bottom, top = bottom[:3], top[:3]
    bent = transform(rotation([1, 0, 0], 1.2), t=(0, -0.9, -0.2))
    d.set_handles([Handle(bottom), Handle(top, bent)])
    d.solve(40)
    other = (transform(rotation([0, 1, 1], -0.9), t=(0.6, 0.3, -0.3)) if jump == "drag"
             else np.eye(4))
    d.set_handle_transforms([np.eye(4), other])
    assert d.constraint_mode == mode
    energies = []
    d.solve(40, energies=energies)
    e = np.array(energies)
    assert np.all(np.diff(e) <= 1e-7 * e[0]), f"energy rose by {np.diff(e).max() / e[0]:.2e} of E"


def test_float32_steps_converge_as_float64(capsule_deformer, capsule_mesh):
    # The iterations' products are float32 in their steps only: whole products in float32
    # stall Anderson's extrapolation, which fits residuals below float32's rounding (here
    # 1.6e-5 of the diagonal apart after 40 iterations, against 7e-7 with float32 steps).
    from dataclasses import replace

    from irbf_core.solver import solver_solve

    V, F = capsule_mesh
    d = fresh(capsule_deformer)
    bottom, top = end_handles(V)
    d.set_handles([Handle(bottom), Handle(top, transform(rotation([1, 0, 0], 1.0), t=(0, -0.7, -0.3)))])
    data = d._solver_data()
    exact = replace(data, G32=data.G, GtW32=data.GtW)  # the same solver, every product float64
    args = (d._edge_targets, d._constraint_targets(), d.X)
    ours = solver_solve(data, *args, iterations=40, seed_rotations=True,
                        quaternions=d._seed_quaternions())
    reference = solver_solve(exact, *args, iterations=40, seed_rotations=True,
                             quaternions=d._seed_quaternions())
    basis = d.basis.display_T.T.astype(np.float64)
    gap = np.abs(basis @ (ours - reference)).max() / np.linalg.norm(np.ptp(V, axis=0))
    assert gap < 3e-6, f"float32 steps {gap:.1e} of the diagonal from float64 after 40 iterations"


def test_a_new_handle_set_reuses_rows_and_gives_the_fresh_system(capsule_deformer, capsule_mesh):
    # Each new handle set builds its rows, B^T B and moments from the last set's: adding a
    # vertex, removing some, moving vertices between handles and adding a handle must each
    # give what is built for that set from nothing.
    from irbf_core.solver import solver_precompute

    V, F = capsule_mesh
    d = fresh(capsule_deformer)
    bottom, top = end_handles(V, 0.15)
    axis = int(np.argmax(np.ptp(V, axis=0)))
    middle = np.sort(np.argsort(np.abs(V[:, axis] - V[:, axis].mean()))[:6])
    assert bottom.size > 10 and top.size > 10
    sets = [[Handle(bottom), Handle(top)],
            [Handle(bottom), Handle(np.append(top, middle[:1]))],
            [Handle(bottom[::2]), Handle(np.append(top, middle[:1]))],
            [Handle(bottom[::2]), Handle(np.append(top[5:], bottom[1::2])), Handle(top[:5])],
            [Handle(bottom[::2]), Handle(top), Handle(middle)]]
    for handles in sets:
        d.set_handles(handles)
        data = d._solver_data()
        ids = np.unique(np.concatenate([h.vertices for h in handles]))
        fresh_B = np.hstack([d.Vn[ids], np.ones((ids.size, 1)), d.vertex_rbf_rows(ids)])
        assert np.array_equal(data.B, fresh_B)
        BtB = fresh_B.T @ fresh_B
        assert np.allclose(data.BtB, BtB, rtol=0, atol=1e-10 * np.abs(BtB).max())
        reference = solver_precompute(None, None, fresh_B, d.params.lam, d.params.constraint_weight,
                                      d.params.constraint_mode, system=d._system)
        assert reference.mode == data.mode == "soft"
        H = d._system.H + (data.constraint_weight / ids.size) * BtB
        assert np.abs(data.H_inv @ H - np.eye(data.K)).max() < 1e-6
        assert np.allclose(data.H_inv, reference.H_inv, rtol=0, atol=1e-9 * np.abs(reference.H_inv).max())
        owner = np.full(V.shape[0], -1)
        for k, h in enumerate(handles):
            owner[h.vertices] = k
        P1 = np.hstack([d.Vn[ids], np.ones((ids.size, 1))])
        groups = [owner[ids] == k for k in range(len(handles))]
        direct_M = np.stack([fresh_B[g].T @ P1[g] for g in groups])
        direct_S = np.stack([P1[g].T @ P1[g] for g in groups])
        assert np.allclose(d._moments.M, direct_M, rtol=0, atol=1e-12 * np.abs(direct_M).max())
        assert np.allclose(d._moments.S, direct_S, rtol=0, atol=1e-12 * np.abs(direct_S).max())


def test_a_drag_from_the_last_solve_carries_its_products(capsule_deformer, capsule_mesh):
    # Each frame of a drag starts from the last solve's running products instead of computing
    # them again in float64. The poses and energies must stay those of fresh products, and the
    # carry must be dropped by anything that changes the system, the targets or the pose.
    from irbf_core.solver import CARRY_SOLVES

    V, F = capsule_mesh
    diag = np.linalg.norm(np.ptp(V, axis=0))
    d = fresh(capsule_deformer)
    bottom, top = end_handles(V)

    def drag(carry):
        d.reset_pose()
        d.set_handles([Handle(bottom), Handle(top)])
        d.solve(10)
        poses, energies, carried = [], [], []
        for f in range(CARRY_SOLVES + 5):
            d.set_handle_transforms([np.eye(4), transform(rotation([1, 0, 0], 0.04 * f),
                                                          t=(0, -0.02 * f, 0.01 * f))])
            if not carry:
                d._carry.key = None
            e = []
            d.solve(10, energies=e)
            poses.append(d.vertices().copy())
            energies.append(e)
            carried.append(d._carry.solves)
        return poses, energies, carried

    fresh_poses, fresh_energies, _ = drag(carry=False)
    poses, energies, carried = drag(carry=True)
    assert carried[:3] == [1, 2, 3] and 0 in carried  # carried, and made exact again
    for a, b, ea, eb in zip(poses, fresh_poses, energies, fresh_energies):
        assert np.abs(a - b).max() < 1e-5 * diag
        assert np.allclose(ea, eb, rtol=1e-5)
        assert np.all(np.diff(ea) <= 1e-7 * ea[0])

    d.set_sphere_transforms(np.tile(1.1 * np.eye(3), (len(d.spheres), 1, 1)))
    d.solve(1)
    assert d._carry.solves == 0  # new targets
    d.solve(1)
    assert d._carry.solves == 1
    d.set_handles([Handle(bottom), Handle(top[:-1], transform(rotation([1, 0, 0], 0.5)))])
    e = []
    d.solve(10, energies=e)
    assert d._carry.solves == 2  # a new handle set: nothing carried depends on the handles
    assert np.all(np.diff(e) <= 1e-7 * e[0]) and np.isclose(e[-1], d.energy(), rtol=1e-6)
    d.X = d.X.copy()
    d.solve(1)
    assert d._carry.solves == 0  # coefficients set from outside (an undo)
    d.solve(1)
    d.set_params(lam=2 * d.params.lam)
    d.solve(1)
    assert d._carry.solves == 0  # a new rigidity system


@pytest.mark.parametrize("anderson", [5, 0])
def test_the_compiled_iterations_are_the_python_loop_to_the_bit(capsule_deformer, capsule_mesh,
                                                                 monkeypatch, anderson):
    # Soft constraints run their iterations in one compiled function (_soft_iterations); the
    # Python loop stays as the reference and for hard constraints. Over a drag, with the
    # carry, a new handle set, sphere scales and energies asked for, both must give the same
    # coefficients, energies, rotations and carried products, bit for bit.
    import copy

    from irbf_core import solver

    V, F = capsule_mesh
    first = fresh(capsule_deformer)
    first.set_params(constraint_mode="soft")
    second = copy.deepcopy(first)  # the same state: a new handle set reuses the last set's rows
    bottom, top = end_handles(V)

    def drag(d):
        d.reset_pose()
        d.set_sphere_transforms(np.tile(np.eye(3), (len(d.spheres), 1, 1)))
        d.set_handles([Handle(bottom), Handle(top)])
        out = []
        for f in range(12):
            T = transform(rotation([1, 0, 0], 0.1 * f), t=(0, -0.03 * f, 0.02 * f))
            if f == 6:
                d.set_handles([Handle(bottom), Handle(top[:-2], T)])
            elif f == 9:
                d.set_sphere_transforms(np.tile(1.05 * np.eye(3), (len(d.spheres), 1, 1)))
            else:
                d.set_handle_transforms([np.eye(4), T])
            e = []
            X = solver.solver_solve(d._solver_data(), d._edge_targets, d._constraint_targets(), d.X,
                                    10, quaternions=d._quaternions, energies=e, anderson=anderson,
                                    seed_rotations=f == 0, carry=d._carry)
            d.X = X
            out.append((X.copy(), e, d._quaternions.copy(), d._carry.solves,
                        d._carry.edges.value.copy(), d._carry.rhs.value.copy()))
        return out

    calls = []
    compiled_loop = solver._soft_iterations
    monkeypatch.setattr(solver, "_soft_iterations", lambda *a: calls.append(1) or compiled_loop(*a))
    compiled = drag(first)
    assert len(calls) == 12
    monkeypatch.setattr(solver, "_compiled_iterations_apply", lambda *a: False)
    reference = drag(second)
    assert first.constraint_mode == "soft"
    assert len(calls) == 12
    assert max(c[3] for c in compiled) >= 3  # the carry was used
    for a, b in zip(compiled, reference):
        assert np.array_equal(a[0], b[0]) and a[1] == b[1] and np.array_equal(a[2], b[2])
        assert a[3] == b[3] and np.array_equal(a[4], b[4]) and np.array_equal(a[5], b[5])
        assert len(a[1]) == 10 and np.all(np.diff(a[1]) <= 1e-7 * a[1][0])


def test_the_step_product_is_the_float32_product_added_to_the_value():
    from irbf_core.solver import _add_step_product

    rng = np.random.default_rng(3)
    M = rng.normal(size=(57, 139)).astype(np.float32)
    step = rng.normal(size=(139, 3)).astype(np.float32)
    value = rng.normal(size=(57, 3))
    out = np.empty_like(value)
    _add_step_product(M, np.ascontiguousarray(step.T), value, out)
    exact = value + M.astype(np.float64) @ step.astype(np.float64)
    # float32 sums of 139 terms: within a few units of float32 rounding of the terms' size
    bound = 1e-6 * (np.abs(M).astype(np.float64) @ np.abs(step).astype(np.float64))
    assert np.all(np.abs(out - exact) <= bound)


def test_the_global_steps_product_is_numpys():
    from irbf_core.solver import _times_three_columns

    rng = np.random.default_rng(4)
    M, x = rng.normal(size=(139, 139)), rng.normal(size=(139, 3))
    out = np.empty((139, 3))
    _times_three_columns(M, np.ascontiguousarray(x.T), out)
    assert np.allclose(out, M @ x, rtol=1e-12, atol=1e-12)
