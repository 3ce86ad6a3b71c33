"""An estimator flown along a known motion with sitl's own sensor models: no controller, no
plant, the truth exactly known. tests/test_ekf.py and bench/estimator_accuracy.py fly it, as PX4's
EKF2 tests drive the filter with a sensor simulator.

The motion holds 2 m and banks to ``roll_deg`` from t = 1 s (reached in ``ramp_s``), accelerating
sideways at ``g tan(roll)`` as a multicopter does when it holds its altitude in a bank. A flight
may begin with ``rest_s`` at rest, as fc's do (disarmed, the estimator told so: it fuses a zero
velocity and averages the baro into its height origin); the motion's clock starts after it.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from fc.estimation.estimator import EST_EKF, Estimator, SensorFigures
from fc.model.atmosphere import pressure_altitude_m
from fc.model.frames import attitude_angle, euler_to_quat, quat_to_euler
from fc.model.signals import hover_state
from fc.process.profiles import Profile
from sitl.sensors import ABS_PRESSURE_BIT, SensorModel

G = 9.81
START_ALTITUDE_M = 2.0


def perfect(profile: Profile) -> Profile:
    """``profile`` with every noise, bias and wander zero (its rates and its GPS delay kept)."""
    return replace(
        profile,
        gyro_noise=0.0,
        gyro_bias=(0.0, 0.0, 0.0),
        accel_noise=0.0,
        accel_bias=(0.0, 0.0, 0.0),
        mag_noise=0.0,
        baro_noise_m=0.0,
        gps_velocity_noise=0.0,
        gps_position_noise=0.0,
    )


@dataclass
class EstimatorFlight:
    """Per IMU frame: time (s), the attitude error (deg, geodesic), the altitude error (m, about
    the point the estimator started from), the estimated and true roll, pitch, yaw (deg), the
    horizontal position error (m, NE; NaN while the estimator has no position); and the estimator
    as the flight left it."""

    t: np.ndarray
    attitude_error: np.ndarray
    altitude_error: np.ndarray
    estimated: np.ndarray
    truth: np.ndarray
    estimator: Estimator
    position_error: np.ndarray
    rest_s: float = 0.0

    def rms(self, series: np.ndarray, after_s: float = 5.0) -> float:
        """The RMS of ``series`` from ``after_s`` after the rest on (the start's alignment left out)."""
        values = series[self.t >= self.rest_s + after_s]
        return float(np.sqrt(np.mean(values**2)))


def fly_estimator(
    profile: Profile,
    roll_deg: float,
    seconds: float,
    seed: int = 3,
    kind: int = EST_EKF,
    ramp_s: float = 0.5,
    after: Callable[[Estimator, float], None] | None = None,
    rest_s: float = 0.0,
) -> EstimatorFlight:
    """The estimator of ``kind`` along the bank, after ``rest_s`` at rest; ``after(estimator, t)``
    runs after each frame (a test injects its faults there)."""
    sensors = SensorModel(profile, G, seed=seed)
    est = Estimator(G, SensorFigures.of(profile), kind)
    dt = 1.0 / profile.imu_rate_hz
    x = hover_state(START_ALTITUDE_M)
    top = math.radians(roll_deg)
    n = round((rest_s + seconds) / dt)
    est.set_at_rest(rest_s > 0.0)
    t_all, att, alt = np.empty(n), np.empty(n), np.empty(n)
    estimated, truth, horizontal = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 2))
    for k in range(n):
        t = k * dt
        if rest_s > 0.0 and abs(t - rest_s) < 0.5 * dt:
            est.set_at_rest(False)
        t_motion = t - rest_s
        if t_motion < 1.0:
            angle, rate = 0.0, 0.0
        elif t_motion < 1.0 + ramp_s:
            angle, rate = top * (t_motion - 1.0) / ramp_s, top / ramp_s
        else:
            angle, rate = top, 0.0
        accel_world = np.array([0.0, G * math.tan(angle), 0.0])
        x[6:10] = euler_to_quat(angle, 0.0, 0.0)
        x[10] = rate
        frame = sensors.measure(x, accel_world)
        baro = pressure_altitude_m(frame.abs_pressure) if frame.fields_updated & ABS_PRESSURE_BIT else None
        est.update(frame.gyro, frame.accel, frame.mag, baro, dt, frame.gps_velocity, frame.gps_position)
        if after is not None:
            after(est, t)
        x[3:6] += accel_world * dt
        x[0:3] += x[3:6] * dt
        t_all[k] = t
        att[k] = math.degrees(attitude_angle(est.q, x[6:10]))
        alt[k] = est.h - (-x[2] - START_ALTITUDE_M)
        estimated[k] = np.degrees(quat_to_euler(np.ascontiguousarray(est.q)))
        truth[k] = np.degrees(quat_to_euler(x[6:10]))
        horizontal[k] = np.subtract(est.north_east, x[0:2]) if est.position_valid else np.nan
    return EstimatorFlight(t_all, att, alt, estimated, truth, est, horizontal, rest_s)
