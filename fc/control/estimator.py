"""State estimation for the ``realistic`` profile: attitude and altitude from raw sensors.

- Attitude: a Mahony complementary filter. Gyro rates are integrated; the accelerometer's
  gravity direction and the magnetometer (heading only) pull the estimate back, and an integral
  term learns the gyro bias. With GPS velocity (the ``realistic`` profile), the vehicle's own
  acceleration, differentiated from it, is taken out of the accelerometer's specific force
  before gravity is read from it (both low-passed alike, in the world frame). Without GPS
  (``realistic-nogps``) the accelerometer is trusted only while it reads close to 1 g, and a
  sustained tilt, in which the vehicle accelerates sideways, corrupts the estimate: there is
  then nothing that can tell its thrust from gravity.
- Altitude: a second-order complementary filter. The vertical acceleration from the
  accelerometer (rotated to the world frame, gravity removed) predicts; each barometer sample
  corrects, with gains that put the filter's poles at ``ALT_FILTER_HZ``.

A multicopter's accelerometer sees thrust, not gravity, whenever it accelerates; that is why the
tilt correction is gated and weak (``KP_ACCEL``), and why autopilots compensate it with GPS.
"""

from __future__ import annotations

import math

import numpy as np

from fc.kernels.jit import njit
from fc.model.frames import cross, euler_to_quat, quat_multiply, quat_normalize, quat_to_rotation
from fc.model.signals import STATE_SIZE

KP_ACCEL = 0.3  # rad/s per unit of direction error
KP_MAG = 0.3
KI_BIAS = 0.02
ACCEL_GATE = 0.05  # unaided, trust the accelerometer only within 5 % of 1 g (a sustained 18 deg tilt reads 1/cos)
ACCEL_GATE_AIDED = 0.15  # GPS-compensated: the compensation's own noise is a few % of g
ACCEL_COMP_TAU_S = 0.5  # low-pass of the world specific force and of the GPS acceleration, alike
GPS_TIMEOUT_S = 0.5  # a GPS velocity older than this no longer compensates the accelerometer
ALT_FILTER_HZ = 0.5
SETTLE_S = 1.0  # estimate valid after this much data


# Layout of the estimator's memory (one float array, so the update is one compiled call).
E_Q, E_BIAS, E_H, E_DH, E_H0, E_HAS_H0, E_STARTED, E_ELAPSED, E_RATE = 0, 4, 7, 8, 9, 10, 11, 12, 13
E_GPS_V, E_A_GPS, E_F_W, E_GPS_SAMPLES, E_GPS_AGE = 16, 19, 22, 25, 26
ESTIMATOR_SIZE = 27


@njit
def _initial_attitude(accel: np.ndarray, mag: np.ndarray) -> np.ndarray:
    down = -accel / np.sqrt(accel @ accel)  # at rest: R^T e3 = [-sin p, sin r cos p, cos r cos p]
    roll = math.atan2(down[1], down[2])
    pitch = math.asin(max(-1.0, min(1.0, -down[0])))
    m = quat_to_rotation(euler_to_quat(roll, pitch, 0.0)) @ mag
    return euler_to_quat(roll, pitch, -math.atan2(m[1], m[0]))


@njit(export="void(f8[:], f8[:], f8[:], f8[:], f8, b1, f8[:], b1, f8, f8, f8)")
def estimator_update(
    e: np.ndarray,
    gyro: np.ndarray,
    accel: np.ndarray,
    mag: np.ndarray,
    baro_alt: float,
    has_baro: bool,
    gps_velocity: np.ndarray,
    has_gps: bool,
    dt: float,
    baro_dt: float,
    g: float,
) -> None:
    """One IMU frame into the estimator memory ``e`` (in place); ``gps_velocity`` (NED) when
    ``has_gps``, a new GPS sample with this frame."""
    if e[E_STARTED] == 0.0:
        e[E_Q : E_Q + 4] = _initial_attitude(accel, mag)
        e[E_F_W : E_F_W + 3] = quat_to_rotation(e[E_Q : E_Q + 4]) @ accel
        e[E_STARTED] = 1.0
    e[E_ELAPSED] += dt
    q = e[E_Q : E_Q + 4].copy()
    R = quat_to_rotation(q)
    # the vehicle's acceleration from GPS velocity, and the specific force, both in the world frame
    alpha = dt / (ACCEL_COMP_TAU_S + dt)
    e[E_F_W : E_F_W + 3] += alpha * (R @ accel - e[E_F_W : E_F_W + 3])
    e[E_GPS_AGE] += dt
    if has_gps:
        if e[E_GPS_SAMPLES] > 0.0:
            interval = e[E_GPS_AGE]
            raw = (gps_velocity - e[E_GPS_V : E_GPS_V + 3]) / interval
            e[E_A_GPS : E_A_GPS + 3] += interval / (ACCEL_COMP_TAU_S + interval) * (raw - e[E_A_GPS : E_A_GPS + 3])
        e[E_GPS_V : E_GPS_V + 3] = gps_velocity
        e[E_GPS_SAMPLES] = min(e[E_GPS_SAMPLES] + 1.0, 1e6)
        e[E_GPS_AGE] = 0.0
    if e[E_GPS_SAMPLES] >= 2.0 and e[E_GPS_AGE] < GPS_TIMEOUT_S:
        down = R.T @ (e[E_A_GPS : E_A_GPS + 3] - e[E_F_W : E_F_W + 3])  # a - f = g e3, read in the body
        gate = ACCEL_GATE_AIDED
    else:
        down = -accel
        gate = ACCEL_GATE
    error = np.zeros(3)
    norm = math.sqrt(down @ down)
    if abs(norm - g) < gate * g:
        predicted_down = R.T @ np.array([0.0, 0.0, 1.0])
        error += KP_ACCEL * cross(down / norm, predicted_down)
    m_norm = math.sqrt(mag @ mag)
    if m_norm > 0.0:
        m_body = mag / m_norm
        h_world = R @ m_body
        expected = R.T @ np.array([math.hypot(h_world[0], h_world[1]), 0.0, h_world[2]])
        # heading only: keep the part of the error about the world vertical (in body axes)
        vertical = R.T @ np.array([0.0, 0.0, 1.0])
        error += KP_MAG * (cross(m_body, expected) @ vertical) * vertical
    bias = e[E_BIAS : E_BIAS + 3] - KI_BIAS * error * dt
    e[E_BIAS : E_BIAS + 3] = bias
    omega = gyro - bias + error
    angle = math.sqrt(omega @ omega) * dt
    if angle > 0.0:
        axis = omega * (dt / angle)
        s = math.sin(0.5 * angle)
        q = quat_normalize(quat_multiply(q, np.array([math.cos(0.5 * angle), s * axis[0], s * axis[1], s * axis[2]])))
        e[E_Q : E_Q + 4] = q
    e[E_RATE : E_RATE + 3] = gyro - bias
    # altitude: predict with the accelerometer, correct with the baro
    up_accel = -(quat_to_rotation(q) @ accel)[2] - g
    e[E_H] += e[E_DH] * dt + 0.5 * up_accel * dt * dt
    e[E_DH] += up_accel * dt
    if has_baro:
        if e[E_HAS_H0] == 0.0:
            e[E_H0] = baro_alt
            e[E_HAS_H0] = 1.0
            e[E_H] = 0.0
            e[E_DH] = 0.0
        w = 2.0 * math.pi * ALT_FILTER_HZ
        err = (baro_alt - e[E_H0]) - e[E_H]
        e[E_H] += 2.0 * 0.7 * w * err * baro_dt
        e[E_DH] += w * w * err * baro_dt


_NO_GPS = np.zeros(3)


class Estimator:
    """The estimator's memory and its update; ``state()`` is what the controller flies on."""

    def __init__(self, g: float, baro_period_s: float = 0.02) -> None:
        self.g = g
        self.baro_dt = baro_period_s
        self.memory = np.zeros(ESTIMATOR_SIZE)
        # compile (or load) the kernel now, not in the first tick of a flight
        estimator_update(
            self.memory.copy(),
            np.zeros(3),
            np.array([0.0, 0.0, -g]),
            np.ones(3),
            0.0,
            True,
            np.zeros(3),
            True,
            0.004,
            baro_period_s,
            g,
        )
        self.memory[E_Q] = 1.0

    def reset(self) -> None:
        self.memory[:] = 0.0
        self.memory[E_Q] = 1.0

    def set_baro_period(self, period_s: float) -> None:
        self.baro_dt = period_s

    @property
    def started(self) -> bool:
        return self.memory[E_STARTED] != 0.0

    @property
    def q(self) -> np.ndarray:
        return self.memory[E_Q : E_Q + 4]

    @property
    def bias(self) -> np.ndarray:
        return self.memory[E_BIAS : E_BIAS + 3]

    @property
    def h(self) -> float:
        return float(self.memory[E_H])

    @property
    def dh(self) -> float:
        return float(self.memory[E_DH])

    @property
    def valid(self) -> bool:
        """Enough data has come in, and nothing is NaN."""
        return self.started and self.memory[E_ELAPSED] >= SETTLE_S and bool(np.all(np.isfinite(self.memory)))

    def update(
        self,
        gyro: np.ndarray,
        accel: np.ndarray,
        mag: np.ndarray,
        baro_alt: float | None,
        dt: float,
        gps_velocity: np.ndarray | None = None,
    ) -> None:
        """One IMU frame; ``baro_alt`` (m above sea level) and ``gps_velocity`` (NED, m/s) when a new
        sample of them came with it."""
        estimator_update(
            self.memory,
            gyro,
            accel,
            mag,
            0.0 if baro_alt is None else baro_alt,
            baro_alt is not None,
            _NO_GPS if gps_velocity is None else gps_velocity,
            gps_velocity is not None,
            dt,
            self.baro_dt,
            self.g,
        )

    def state(self) -> np.ndarray:
        """The estimate as a 13-element ``fc.model.signals`` state (no horizontal position or velocity)."""
        x = np.zeros(STATE_SIZE)
        x[2] = -self.memory[E_H]
        x[5] = -self.memory[E_DH]
        x[6:10] = self.memory[E_Q : E_Q + 4]
        x[10:13] = self.memory[E_RATE : E_RATE + 3]
        return x
