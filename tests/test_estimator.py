"""The complementary filter (EST_TYPE 0), fed by the plant's own sensor models along known motions
(the EKF, the default, has tests/test_ekf.py)."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from fc.estimation.estimator import EST_MAHONY, Estimator, SensorFigures
from fc.estimation.mahony import E_GPS_AGE, GPS_TIMEOUT_S
from fc.model.atmosphere import pressure_altitude_m
from fc.model.frames import attitude_angle, euler_to_quat
from fc.model.signals import hover_state
from fc.process.profiles import load_profile
from sitl.sensors import ABS_PRESSURE_BIT, SensorModel

G = 9.81
RAMP_S = 0.5


def tilt_then_level(roll_deg: float, level_at: float = math.inf) -> Callable[[float], tuple[float, float]]:
    """Roll (rad) and roll rate at time t: level for a second, to ``roll_deg`` in RAMP_S, held,
    and back to level in RAMP_S from ``level_at``."""
    top = math.radians(roll_deg)

    def roll(t: float) -> tuple[float, float]:
        if 1.0 <= t < 1.0 + RAMP_S:
            return top * (t - 1.0) / RAMP_S, top / RAMP_S
        if level_at <= t < level_at + RAMP_S:
            return top * (1.0 - (t - level_at) / RAMP_S), -top / RAMP_S
        return (top if 1.0 + RAMP_S <= t < level_at else 0.0), 0.0

    return roll


def fly(profile_name: str, roll: Callable, seconds: float, gps_until: float = math.inf):
    """The estimator along a motion that holds altitude at the given roll, and so accelerates
    sideways at g tan(roll) (no drag: the worst case). Returns (time, attitude error) once a
    second, and the estimator."""
    profile = load_profile(profile_name)
    sensors = SensorModel(profile, G, seed=3)
    est = Estimator(G, SensorFigures.of(profile), EST_MAHONY)
    dt = 1.0 / profile.imu_rate_hz
    x = hover_state(2.0)
    out = []
    for k in range(round(seconds / dt) + 1):
        t = k * dt
        angle, rate = roll(t)
        accel_world = np.array([0.0, G * math.tan(angle), 0.0])
        x[6:10] = euler_to_quat(angle, 0.0, 0.0)
        x[10] = rate
        frame = sensors.measure(x, accel_world)
        baro = pressure_altitude_m(frame.abs_pressure) if frame.fields_updated & ABS_PRESSURE_BIT else None
        est.update(frame.gyro, frame.accel, frame.mag, baro, dt, frame.gps_velocity if t < gps_until else None)
        x[3:6] += accel_world * dt
        if k % round(1.0 / dt) == 0:
            out.append((t, math.degrees(attitude_angle(est.q, x[6:10]))))
    return out, est


@pytest.mark.parametrize("roll_deg", [10.0, 20.0, 30.0])
def test_gps_velocity_keeps_the_attitude_estimate_right_in_a_sustained_tilt(roll_deg):
    errors, _ = fly("realistic", tilt_then_level(roll_deg), 16.0)
    assert max(e for t, e in errors if t >= 3.0) < 2.0


def test_without_gps_a_sustained_tilt_pulls_the_estimate_toward_the_thrust_axis():
    """The finding behind the realistic profile's GPS (docs/findings.md): with nothing to measure
    the vehicle's acceleration, the thrust of a 10 deg tilt reads as gravity after a few seconds."""
    without = fly("realistic-nogps", tilt_then_level(10.0), 16.0)[0][-1][1]
    aided = fly("realistic", tilt_then_level(10.0), 16.0)[0][-1][1]
    assert without > 5.0 and without > 3 * aided


def test_a_lost_gps_stops_compensating():
    """GPS lost while the vehicle accelerates sideways, then it levels and hovers: the last GPS
    acceleration (g tan 10 deg) must not go on tilting the gravity the estimator reads."""
    errors, est = fly("realistic", tilt_then_level(10.0, level_at=6.0), 16.0, gps_until=5.0)
    assert est.memory[E_GPS_AGE] > GPS_TIMEOUT_S
    assert errors[-1][1] < 1.5


def _reference_update(e, gyro, accel, mag, baro_alt, has_baro, gps_velocity, has_gps, dt, baro_dt, g) -> None:
    """The estimator as it was written before it was written in scalars (vectors, numpy), kept
    here as the oracle: ``estimator_update`` must fly the same estimate, frame for frame."""
    from fc.estimation import mahony as est
    from fc.model.frames import quat_multiply, quat_normalize, quat_to_rotation

    def cross(a, b):
        return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])

    if e[est.E_STARTED] == 0.0:
        down = -accel / np.sqrt(accel @ accel)
        roll, pitch = math.atan2(down[1], down[2]), math.asin(max(-1.0, min(1.0, -down[0])))
        m = quat_to_rotation(euler_to_quat(roll, pitch, 0.0)) @ mag
        e[est.E_Q : est.E_Q + 4] = euler_to_quat(roll, pitch, -math.atan2(m[1], m[0]))
        e[est.E_F_W : est.E_F_W + 3] = quat_to_rotation(e[est.E_Q : est.E_Q + 4]) @ accel
        e[est.E_STARTED] = 1.0
    e[est.E_ELAPSED] += dt
    q = e[est.E_Q : est.E_Q + 4].copy()
    R = quat_to_rotation(q)
    alpha = dt / (est.ACCEL_COMP_TAU_S + dt)
    e[est.E_F_W : est.E_F_W + 3] += alpha * (R @ accel - e[est.E_F_W : est.E_F_W + 3])
    e[est.E_GPS_AGE] += dt
    a_gps, v_gps = slice(est.E_A_GPS, est.E_A_GPS + 3), slice(est.E_GPS_V, est.E_GPS_V + 3)
    if has_gps:
        if e[est.E_GPS_SAMPLES] > 0.0:
            interval = e[est.E_GPS_AGE]
            raw = (gps_velocity - e[v_gps]) / interval
            e[a_gps] += interval / (est.ACCEL_COMP_TAU_S + interval) * (raw - e[a_gps])
        e[v_gps] = gps_velocity
        e[est.E_GPS_SAMPLES] = min(e[est.E_GPS_SAMPLES] + 1.0, 1e6)
        e[est.E_GPS_AGE] = 0.0
    if e[est.E_GPS_SAMPLES] >= 2.0 and e[est.E_GPS_AGE] < est.GPS_TIMEOUT_S:
        down, gate = R.T @ (e[a_gps] - e[est.E_F_W : est.E_F_W + 3]), est.ACCEL_GATE_AIDED
    else:
        down, gate = -accel, est.ACCEL_GATE
    error = np.zeros(3)
    norm = math.sqrt(down @ down)
    vertical = R.T @ np.array([0.0, 0.0, 1.0])
    if abs(norm - g) < gate * g:
        error += est.KP_ACCEL * cross(down / norm, vertical)
    m_body = mag / math.sqrt(mag @ mag)
    h = R @ m_body
    expected = R.T @ np.array([math.hypot(h[0], h[1]), 0.0, h[2]])
    error += est.KP_MAG * (cross(m_body, expected) @ vertical) * vertical
    bias = e[est.E_BIAS : est.E_BIAS + 3] - est.KI_BIAS * error * dt
    e[est.E_BIAS : est.E_BIAS + 3] = bias
    omega = gyro - bias + error
    angle = math.sqrt(omega @ omega) * dt
    axis, s = omega * (dt / angle), math.sin(0.5 * angle)
    q = quat_normalize(quat_multiply(q, np.array([math.cos(0.5 * angle), s * axis[0], s * axis[1], s * axis[2]])))
    e[est.E_Q : est.E_Q + 4] = q
    e[est.E_RATE : est.E_RATE + 3] = gyro - bias
    up = -(quat_to_rotation(q) @ accel)[2] - g
    e[est.E_H] += e[est.E_DH] * dt + 0.5 * up * dt * dt
    e[est.E_DH] += up * dt
    if has_baro:
        if e[est.E_HAS_H0] == 0.0:
            e[est.E_H0], e[est.E_HAS_H0], e[est.E_H], e[est.E_DH] = baro_alt, 1.0, 0.0, 0.0
        w = 2.0 * math.pi * est.ALT_FILTER_HZ
        err = (baro_alt - e[est.E_H0]) - e[est.E_H]
        e[est.E_H] += 2.0 * 0.7 * w * err * baro_dt
        e[est.E_DH] += w * w * err * baro_dt


def test_the_scalar_estimator_is_the_vector_one_frame_for_frame():
    """``estimator_update`` allocates nothing (the batched engine's sensing loop compiles without
    reference counting); it must still be the estimator it was: over 5,000 frames of tumbling,
    noisy, GPS-aided and unaided data, the two memories agree to rounding (1e-12 relative)."""
    from fc.estimation.mahony import ESTIMATOR_SIZE, estimator_update

    rng = np.random.default_rng(7)
    ours, theirs = np.zeros(ESTIMATOR_SIZE), np.zeros(ESTIMATOR_SIZE)
    ours[0] = theirs[0] = 1.0
    worst = 0.0
    for k in range(5000):
        gyro = rng.normal(0.0, 0.5, 3)
        accel = np.array([0.0, 0.0, -G]) + rng.normal(0.0, 0.2 if k < 2500 else 3.0, 3)  # then the gate shuts
        mag = np.array([0.21, 0.02, 0.43]) + rng.normal(0.0, 0.003, 3)
        frame = (k % 5 == 0, 100.0 + rng.normal(0.0, 0.05), rng.normal(0.0, 0.3, 3), k % 25 == 0 and k < 4000)
        has_baro, baro, gps, has_gps = frame
        estimator_update(ours, gyro, accel, mag, baro, has_baro, gps, has_gps, 0.004, 0.02, G)
        _reference_update(theirs, gyro, accel, mag, baro, has_baro, gps, has_gps, 0.004, 0.02, G)
        worst = max(worst, float(np.max(np.abs(ours - theirs) / np.maximum(1.0, np.abs(theirs)))))
    assert worst < 1e-12
    assert np.abs(theirs[4:7]).max() > 1e-4  # the data moved the bias: the comparison exercised it
