"""The realistic profile's estimator, fed by the plant's own sensor models along known motions."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest

from fc.control.estimator import E_GPS_AGE, GPS_TIMEOUT_S, Estimator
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
    est = Estimator(G, 1.0 / profile.baro_rate_hz)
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
