"""Handle transforms as translation, rotation and scale about a pivot."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from irbf_core import IRBFError
from irbf_core.transforms import (compose, decompose, euler_from_matrix, interpolate,
                                  matrix_from_euler, matrix_from_quaternion, nudge,
                                  quaternion_from_matrix, slerp, transform_fields,
                                  transform_from_fields)

angles = st.floats(-179.0, 179.0)
vec = st.lists(st.floats(-2.0, 2.0), min_size=3, max_size=3)
scales = st.lists(st.floats(0.3, 3.0), min_size=3, max_size=3)


@settings(max_examples=60, deadline=None)
@given(t=vec, e=st.tuples(angles, st.floats(-85.0, 85.0), angles), s=scales, c=vec)
def test_fields_round_trip(t, e, s, c):
    T = transform_from_fields(t, e, s, c)
    t2, e2, s2 = transform_fields(T, c)
    assert np.allclose(t2, t, atol=1e-9) and np.allclose(s2, s, atol=1e-9)
    assert np.allclose(matrix_from_euler(e2), matrix_from_euler(e), atol=1e-9)
    assert np.allclose(compose(*decompose(T, c), c), T, atol=1e-9)
    # the pivot goes where the translation says
    assert np.allclose(T[:3, :3] @ c + T[:3, 3], np.asarray(c) + t, atol=1e-9)


def test_quaternions_and_euler_angles_agree_with_the_matrices():
    R = matrix_from_euler([30.0, -20.0, 75.0])
    assert np.allclose(matrix_from_quaternion(quaternion_from_matrix(R)), R)
    assert np.allclose(euler_from_matrix(R), [30.0, -20.0, 75.0])
    Rz = matrix_from_euler([0, 0, 90])
    assert np.allclose(Rz @ [1, 0, 0], [0, 1, 0])  # right-handed, degrees
    for R in (np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])):
        assert np.allclose(matrix_from_quaternion(quaternion_from_matrix(R)), R)


def test_interpolation_turns_about_the_pivot_and_slerps():
    c = np.array([1.0, 2.0, 3.0])
    T1 = compose([0.0, 0.0, 0.0], quaternion_from_matrix(matrix_from_euler([0, 0, 90])), np.eye(3), c)
    mid = interpolate(np.eye(4), T1, 0.5, c)
    assert np.allclose(mid[:3, :3] @ c + mid[:3, 3], c)  # the pivot does not wander
    assert np.allclose(mid[:3, :3], matrix_from_euler([0, 0, 45]))
    q0, q1 = quaternion_from_matrix(np.eye(3)), quaternion_from_matrix(matrix_from_euler([0, 0, 170]))
    angles = [np.degrees(2 * np.arccos(np.clip(slerp(q0, q1, u)[0], -1, 1))) for u in np.linspace(0, 1, 5)]
    assert np.allclose(angles, np.linspace(0, 170, 5))  # constant angular speed
    T2 = compose([1.0, 0.0, 0.0], q0, np.diag([2.0, 1.0, 1.0]), c)
    quarter = interpolate(np.eye(4), T2, 0.25, c)
    assert np.allclose(transform_fields(quarter, c)[0], [0.25, 0, 0])
    assert np.allclose(transform_fields(quarter, c)[2], [1.25, 1, 1])


def test_nudges_in_world_and_local_axes():
    c = np.zeros(3)
    T = transform_from_fields([0, 0, 0], [0, 0, 90], [1, 1, 1], c)  # x turned onto y
    world = nudge(T, c, "translate", [1.0, 0, 0], "world")
    local = nudge(T, c, "translate", [1.0, 0, 0], "local")
    assert np.allclose(transform_fields(world, c)[0], [1, 0, 0])
    assert np.allclose(transform_fields(local, c)[0], [0, 1, 0])
    R_world = nudge(T, c, "rotate", [90.0, 0, 0], "world")[:3, :3]
    R_local = nudge(T, c, "rotate", [90.0, 0, 0], "local")[:3, :3]
    assert np.allclose(R_world, matrix_from_euler([90, 0, 0]) @ T[:3, :3])
    assert np.allclose(R_local, T[:3, :3] @ matrix_from_euler([90, 0, 0]))
    S = nudge(T, c, "scale", [0.5, 0, 0])
    assert np.allclose(transform_fields(S, c)[2], [1.5, 1, 1])
    with pytest.raises(IRBFError):
        nudge(T, c, "scale", [-1.0, 0, 0])
    with pytest.raises(IRBFError):
        transform_from_fields([0, 0, 0], [0, 0, 0], [1, 0, 1], c)
