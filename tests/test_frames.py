import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from fc.model.frames import (
    euler_rate_matrix,
    euler_rate_matrix_derivative,
    euler_rate_matrix_inverse,
    euler_rate_matrix_inverse_derivative,
    euler_to_quat,
    quat_conjugate,
    quat_multiply,
    quat_to_euler,
    quat_to_rotation,
    rotate,
    wrap_angle,
)

finite = st.floats(-1.0, 1.0, allow_nan=False)
quaternions = (
    st.tuples(finite, finite, finite, finite)
    .filter(lambda v: np.linalg.norm(v) > 0.1)
    .map(lambda v: np.array(v) / np.linalg.norm(v))
)
angle = st.floats(-math.pi, math.pi, allow_nan=False)
pitch_away_from_lock = st.floats(-1.5, 1.5, allow_nan=False)  # |pitch| < 86 deg


@given(quaternions)
def test_rotation_matrix_is_orthonormal_with_unit_determinant(q):
    R = quat_to_rotation(q)
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert math.isclose(np.linalg.det(R), 1.0, abs_tol=1e-12)


@given(quaternions)
def test_q_and_minus_q_are_the_same_rotation(q):
    np.testing.assert_allclose(quat_to_rotation(q), quat_to_rotation(-q), atol=1e-15)


@given(quaternions, quaternions)
def test_product_composes_rotations(p, q):
    np.testing.assert_allclose(
        quat_to_rotation(quat_multiply(p, q)), quat_to_rotation(p) @ quat_to_rotation(q), atol=1e-12
    )


@given(quaternions)
def test_conjugate_is_the_inverse(q):
    np.testing.assert_allclose(quat_multiply(q, quat_conjugate(q)), [1, 0, 0, 0], atol=1e-12)


@given(angle, pitch_away_from_lock, angle)
def test_euler_quaternion_euler_round_trip(roll, pitch, yaw):
    r, p, y = quat_to_euler(euler_to_quat(roll, pitch, yaw))
    assert abs(wrap_angle(r - roll)) < 1e-9
    assert abs(p - pitch) < 1e-9
    assert abs(wrap_angle(y - yaw)) < 1e-9


@given(quaternions)
def test_quaternion_euler_quaternion_round_trip_up_to_sign(q):
    back = euler_to_quat(*quat_to_euler(q))
    assert min(np.linalg.norm(back - q), np.linalg.norm(back + q)) < 1e-6


@given(angle, st.sampled_from([-math.pi / 2, math.pi / 2]), angle)
def test_euler_at_gimbal_lock_still_describes_the_same_rotation(roll, pitch, yaw):
    q = euler_to_quat(roll, pitch, yaw)
    r, p, y = quat_to_euler(q)
    assert abs(p - pitch) < 1e-6
    np.testing.assert_allclose(quat_to_rotation(euler_to_quat(r, p, y)), quat_to_rotation(q), atol=1e-6)


def test_euler_order_is_yaw_then_pitch_then_roll():
    roll, pitch, yaw = 0.3, -0.2, 1.1
    qx = np.array([math.cos(roll / 2), math.sin(roll / 2), 0, 0])
    qy = np.array([math.cos(pitch / 2), 0, math.sin(pitch / 2), 0])
    qz = np.array([math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
    np.testing.assert_allclose(euler_to_quat(roll, pitch, yaw), quat_multiply(qz, quat_multiply(qy, qx)), atol=1e-15)


def test_body_x_axis_points_north_then_east_as_yaw_grows():
    # NED world: yaw +90 deg turns the nose from north (+x) to east (+y).
    np.testing.assert_allclose(rotate(euler_to_quat(0, 0, math.pi / 2), np.array([1.0, 0, 0])), [0, 1, 0], atol=1e-15)
    # Positive roll puts the right wing (+y body) down (+z world).
    np.testing.assert_allclose(rotate(euler_to_quat(math.pi / 2, 0, 0), np.array([0, 1.0, 0])), [0, 0, 1], atol=1e-15)


def _body_rate_from_quaternion_path(eta, deta, h=1e-6):
    q_minus = euler_to_quat(*(eta - h * deta))
    q_plus = euler_to_quat(*(eta + h * deta))
    q = euler_to_quat(*eta)
    dq = (q_plus - q_minus) / (2 * h)
    return 2 * quat_multiply(quat_conjugate(q), dq)[1:]  # dq = 0.5 q (0, Omega)


@given(angle, pitch_away_from_lock, angle, finite, finite, finite)
def test_W_maps_euler_rates_to_body_rates(roll, pitch, yaw, dr, dp, dy):
    eta, deta = np.array([roll, pitch, yaw]), np.array([dr, dp, dy])
    np.testing.assert_allclose(
        euler_rate_matrix(roll, pitch) @ deta, _body_rate_from_quaternion_path(eta, deta), atol=1e-7
    )


@given(angle, pitch_away_from_lock)
def test_W_inverse_inverts_W(roll, pitch):
    np.testing.assert_allclose(
        euler_rate_matrix_inverse(roll, pitch) @ euler_rate_matrix(roll, pitch), np.eye(3), atol=1e-9
    )


@given(angle, pitch_away_from_lock, finite, finite)
def test_W_derivative_matches_finite_difference(roll, pitch, dr, dp):
    h = 1e-6
    plus = euler_rate_matrix(roll + h * dr, pitch + h * dp)
    minus = euler_rate_matrix(roll - h * dr, pitch - h * dp)
    numeric = (plus - minus) / (2 * h)
    np.testing.assert_allclose(euler_rate_matrix_derivative(roll, pitch, dr, dp), numeric, atol=1e-7)


@given(angle, pitch_away_from_lock, finite, finite)
def test_W_inverse_derivative_matches_finite_difference(roll, pitch, dr, dp):
    h = 1e-6
    plus = euler_rate_matrix_inverse(roll + h * dr, pitch + h * dp)
    minus = euler_rate_matrix_inverse(roll - h * dr, pitch - h * dp)
    np.testing.assert_allclose(
        euler_rate_matrix_inverse_derivative(roll, pitch, dr, dp), (plus - minus) / (2 * h), atol=1e-5
    )


def test_attitude_angle_is_the_rotation_between_two_attitudes_for_one_or_many():
    from fc.model.frames import attitude_angle

    p = euler_to_quat(0.1, -0.2, 0.3)
    q = quat_multiply(p, euler_to_quat(0.25, 0.0, 0.0))  # p, then 0.25 rad more about body x
    assert math.isclose(attitude_angle(p, q), 0.25, abs_tol=1e-9)
    assert math.isclose(attitude_angle(p, -q), 0.25, abs_tol=1e-9)  # q and -q: one attitude
    rows = attitude_angle(np.stack([p, p]), np.stack([q, p]))
    np.testing.assert_allclose(rows, [0.25, 0.0], atol=1e-7)
