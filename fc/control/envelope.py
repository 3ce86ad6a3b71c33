"""The safety envelope: the altitude fence and the climb-rate limit. No I/O.

The fence (ArduPilot's FENCE_ALT_MAX / FENCE_ALT_MIN) bounds the altitude setpoints a ground
station may give; one outside it is refused by the autopilot, never clamped, and the last valid
target holds. The climb-rate limit (PX4's MPC_Z_VEL_MAX_UP) bounds how fast a finite jump inside
the fence is flown, without touching what a small step does:

The flight controller hands the law an altitude target at most ``reach`` metres from the current
altitude (a "carrot", as PX4's position controller clamps its velocity setpoint). Every altitude
law here is, once linearised, ``dd e = -kp e - kd de``; held ``reach`` metres off its target it
climbs at ``reach * kp / kd`` and never faster. So ``reach = climb_rate_max * kd / kp``: 3 m with
the proposed law's k3 = k4 = 4 at 3 m/s. The paper's 1 m steps never come near it and fly exactly
as before; a 50 m jump climbs at 3 m/s. While the carrot holds, the velocity and acceleration
feed-forwards are dropped (they would add to the limited climb).
"""

from __future__ import annotations

import numpy as np

from fc.kernels.jit import njit

FENCE_ALT_MAX_M = 100.0
"""Highest altitude setpoint accepted (m above the ground), as ArduPilot's FENCE_ALT_MAX."""
FENCE_ALT_MIN_M = 0.0
"""Lowest altitude setpoint accepted (m): the ground is at 0 here."""
CLIMB_RATE_MAX_MPS = 3.0
"""Fastest climb or descent toward a far target (m/s), as PX4's MPC_Z_VEL_MAX_UP."""
BODY_RATE_MAX_RADPS = 20.0
"""Largest desired body rate a ground station may send (rad/s, about 1150 deg/s): a 360 deg flip in
1.2 s needs 5.2 rad/s; beyond this a setpoint is an error, not a manoeuvre."""
VERTICAL_ACCEL_MAX_MPS2 = 9.81
"""Largest vertical acceleration feed-forward accepted (m/s^2, 1 g)."""


def carrot_reach(climb_rate_max: float, climb_time_constant: float) -> float:
    """Metres of altitude error the law may see so that it climbs no faster than ``climb_rate_max``."""
    return climb_rate_max * climb_time_constant


@njit(export="f8(f8, f8, f8)")
def carrot(target: float, altitude: float, reach: float) -> float:
    """The altitude target the law is given: ``target``, or the point ``reach`` metres from
    ``altitude`` toward it when it is farther. When it differs from ``target``, the velocity and
    acceleration feed-forwards are dropped too (``limit_climb``)."""
    error = target - altitude
    if -reach <= error <= reach:
        return target
    return altitude + (reach if error > 0 else -reach)


def limit_climb(setpoint: np.ndarray, altitude: float, reach: float) -> np.ndarray:
    """``setpoint`` (fc.model.signals layout) with its altitude target at most ``reach`` from
    ``altitude``; the same array when it already is (the usual case, no copy)."""
    target = carrot(setpoint[10], altitude, reach)
    if target == setpoint[10]:
        return setpoint
    limited = setpoint.copy()
    limited[10] = target
    limited[11] = 0.0
    limited[12] = 0.0
    return limited


def fence_violation(altitude: float, alt_min: float, alt_max: float) -> str | None:
    """Why an altitude setpoint is outside the fence, or None."""
    if altitude != altitude:  # NaN
        return "altitude is not a number"
    if altitude > alt_max:
        return f"altitude {altitude:g} m is above the fence (FENCE_ALT_MAX {alt_max:g} m)"
    if altitude < alt_min:
        return f"altitude {altitude:g} m is below the fence (FENCE_ALT_MIN {alt_min:g} m)"
    return None
