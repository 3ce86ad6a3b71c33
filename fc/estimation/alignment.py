"""The attitude of a vehicle at rest, from its accelerometer and magnetometer: where both filters
start (``fc.estimation.ekf``, ``fc.estimation.mahony``)."""

from __future__ import annotations

import math

from fc.kernels.jit import njit
from fc.model.frames import euler_to_quat_of, rotation_entries


@njit(inline=True)
def initial_attitude(
    a0: float, a1: float, a2: float, m0: float, m1: float, m2: float
) -> tuple[float, float, float, float]:
    """``[w, x, y, z]`` of a vehicle at rest: roll and pitch from the accelerometer's gravity, yaw
    from the magnetometer's field levelled by them (no declination)."""
    n = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
    d0, d1, d2 = -a0 / n, -a1 / n, -a2 / n  # at rest: R^T e3 = [-sin p, sin r cos p, cos r cos p]
    roll = math.atan2(d1, d2)
    pitch = math.asin(max(-1.0, min(1.0, -d0)))
    qw, qx, qy, qz = euler_to_quat_of(roll, pitch, 0.0)
    r00, r01, r02, r10, r11, r12, _, _, _ = rotation_entries(qw, qx, qy, qz)
    h0 = r00 * m0 + r01 * m1 + r02 * m2
    h1 = r10 * m0 + r11 * m1 + r12 * m2
    return euler_to_quat_of(roll, pitch, -math.atan2(h1, h0))
