"""The complementary filter (EST_TYPE 0): attitude and altitude from raw sensors, kept beside the
EKF (``fc.estimation.ekf``) for comparison and for the campaigns that ask for it.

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

from fc.estimation.alignment import initial_attitude
from fc.kernels.jit import njit
from fc.model.frames import quat_product, rotation_entries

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


@njit(export="void(f8[:], f8[:], f8[:], f8[:], f8, b1, f8[:], b1, f8, f8, f8)", inline=True)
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
    ``has_gps``, a new GPS sample with this frame.

    Written in scalars, allocating nothing, so that the batched engine's sensing loop compiles
    without reference counting (``fc.kernels.jit.njit``): the vector form allocated some twenty
    small arrays a call. The arithmetic is the vector form's, term for term; the dot products
    that numba sent to BLAS are summed in index order here, so the estimate moved at rounding
    level (1e-16 relative) and nothing else."""
    a0, a1, a2 = accel[0], accel[1], accel[2]
    if e[E_STARTED] == 0.0:
        qw, qx, qy, qz = initial_attitude(a0, a1, a2, mag[0], mag[1], mag[2])
        e[E_Q], e[E_Q + 1], e[E_Q + 2], e[E_Q + 3] = qw, qx, qy, qz
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries(qw, qx, qy, qz)
        e[E_F_W] = r00 * a0 + r01 * a1 + r02 * a2
        e[E_F_W + 1] = r10 * a0 + r11 * a1 + r12 * a2
        e[E_F_W + 2] = r20 * a0 + r21 * a1 + r22 * a2
        e[E_STARTED] = 1.0
    e[E_ELAPSED] += dt
    qw, qx, qy, qz = e[E_Q], e[E_Q + 1], e[E_Q + 2], e[E_Q + 3]
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries(qw, qx, qy, qz)
    # the vehicle's acceleration from GPS velocity, and the specific force, both in the world frame
    alpha = dt / (ACCEL_COMP_TAU_S + dt)
    e[E_F_W] += alpha * ((r00 * a0 + r01 * a1 + r02 * a2) - e[E_F_W])
    e[E_F_W + 1] += alpha * ((r10 * a0 + r11 * a1 + r12 * a2) - e[E_F_W + 1])
    e[E_F_W + 2] += alpha * ((r20 * a0 + r21 * a1 + r22 * a2) - e[E_F_W + 2])
    e[E_GPS_AGE] += dt
    if has_gps:
        if e[E_GPS_SAMPLES] > 0.0:
            interval = e[E_GPS_AGE]
            blend = interval / (ACCEL_COMP_TAU_S + interval)
            for i in range(3):
                raw = (gps_velocity[i] - e[E_GPS_V + i]) / interval
                e[E_A_GPS + i] += blend * (raw - e[E_A_GPS + i])
        for i in range(3):
            e[E_GPS_V + i] = gps_velocity[i]
        e[E_GPS_SAMPLES] = min(e[E_GPS_SAMPLES] + 1.0, 1e6)
        e[E_GPS_AGE] = 0.0
    if e[E_GPS_SAMPLES] >= 2.0 and e[E_GPS_AGE] < GPS_TIMEOUT_S:
        v0, v1, v2 = e[E_A_GPS] - e[E_F_W], e[E_A_GPS + 1] - e[E_F_W + 1], e[E_A_GPS + 2] - e[E_F_W + 2]
        d0 = r00 * v0 + r10 * v1 + r20 * v2  # a - f = g e3, read in the body
        d1 = r01 * v0 + r11 * v1 + r21 * v2
        d2 = r02 * v0 + r12 * v1 + r22 * v2
        gate = ACCEL_GATE_AIDED
    else:
        d0, d1, d2 = -a0, -a1, -a2
        gate = ACCEL_GATE
    err0 = err1 = err2 = 0.0
    norm = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    if abs(norm - g) < gate * g:
        u0, u1, u2 = d0 / norm, d1 / norm, d2 / norm
        # the predicted down, R^T e3, is (r20, r21, r22)
        err0 += KP_ACCEL * (u1 * r22 - u2 * r21)
        err1 += KP_ACCEL * (u2 * r20 - u0 * r22)
        err2 += KP_ACCEL * (u0 * r21 - u1 * r20)
    m_norm = math.sqrt(mag[0] * mag[0] + mag[1] * mag[1] + mag[2] * mag[2])
    if m_norm > 0.0:
        b0, b1, b2 = mag[0] / m_norm, mag[1] / m_norm, mag[2] / m_norm
        h0 = r00 * b0 + r01 * b1 + r02 * b2
        h1 = r10 * b0 + r11 * b1 + r12 * b2
        h2 = r20 * b0 + r21 * b1 + r22 * b2
        w0 = math.hypot(h0, h1)  # the field as expected: [|h_horizontal|, 0, h_z], back in the body
        x0 = r00 * w0 + r20 * h2
        x1 = r01 * w0 + r21 * h2
        x2 = r02 * w0 + r22 * h2
        # heading only: keep the part of the error about the world vertical (in body axes)
        c0, c1, c2 = b1 * x2 - b2 * x1, b2 * x0 - b0 * x2, b0 * x1 - b1 * x0
        k = KP_MAG * (c0 * r20 + c1 * r21 + c2 * r22)
        err0 += k * r20
        err1 += k * r21
        err2 += k * r22
    bias0 = e[E_BIAS] - KI_BIAS * err0 * dt
    bias1 = e[E_BIAS + 1] - KI_BIAS * err1 * dt
    bias2 = e[E_BIAS + 2] - KI_BIAS * err2 * dt
    e[E_BIAS], e[E_BIAS + 1], e[E_BIAS + 2] = bias0, bias1, bias2
    o0, o1, o2 = gyro[0] - bias0 + err0, gyro[1] - bias1 + err1, gyro[2] - bias2 + err2
    angle = math.sqrt(o0 * o0 + o1 * o1 + o2 * o2) * dt
    if angle > 0.0:
        scale = dt / angle
        s = math.sin(0.5 * angle)
        nw, nx, ny, nz = quat_product(
            qw, qx, qy, qz, math.cos(0.5 * angle), s * (o0 * scale), s * (o1 * scale), s * (o2 * scale)
        )
        n = math.sqrt(nw * nw + nx * nx + ny * ny + nz * nz)
        qw, qx, qy, qz = nw / n, nx / n, ny / n, nz / n
        e[E_Q], e[E_Q + 1], e[E_Q + 2], e[E_Q + 3] = qw, qx, qy, qz
    e[E_RATE], e[E_RATE + 1], e[E_RATE + 2] = gyro[0] - bias0, gyro[1] - bias1, gyro[2] - bias2
    # altitude: predict with the accelerometer, correct with the baro
    _, _, _, _, _, _, s20, s21, s22 = rotation_entries(qw, qx, qy, qz)
    up_accel = -(s20 * a0 + s21 * a1 + s22 * a2) - g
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
