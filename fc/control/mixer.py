"""The mixer: (thrust, body torque) -> rotor speeds within [0, rotor_max].

The inverse of ``fc.model.allocation`` is exact while no rotor saturates. When the demand is outside
what the rotors can give, something has to give way, and the choice changes the flight
(PAPER_NOTES section 2):

- ``PRIORITISED`` (default): thrust first, roll/pitch next, yaw last, as PX4's mixer desaturates.
  Thrust is clamped to what four rotors give. If the full roll/pitch demand fits with some share
  of the yaw demand, the largest such share is taken; otherwise the roll/pitch part is scaled
  down (direction kept) until every rotor is within limits, and yaw is scaled into what is left. A saturated
  yaw demand therefore never steals collective thrust, and altitude stays flat.
- ``PER_ROTOR``: each rotor clipped on its own. Simple, but a saturated yaw step then loses
  altitude (about 0.7 m for the paper's 60 deg yaw step).
"""

import math

import numpy as np

from fc.kernels.jit import njit
from fc.model.allocation import split_wrench
from fc.model.vehicle import P_KF, P_ROTOR_MAX

PRIORITISED = 0
PER_ROTOR = 1
SATURATION_POLICIES = {"prioritised": PRIORITISED, "per-rotor": PER_ROTOR}


@njit(inline=True)
def _largest_scale(base: tuple, part: tuple, s_max: float) -> float:
    """Largest ``a`` in [0, 1] with ``0 <= base_i + a part_i <= s_max`` for every rotor."""
    a = 1.0
    for i in range(4):
        p = part[i]
        if p > 0.0:
            room = s_max - base[i]
            if room < a * p:
                a = max(0.0, room / p)
        elif p < 0.0:
            room = base[i]
            if room < -a * p:
                a = max(0.0, room / -p)
    return a


@njit(inline=True)
def _feasible_interval(base: tuple, part: tuple, s_max: float) -> tuple:
    """The interval ``[lo, hi]`` of ``a`` in [0, 1] with every ``0 <= base_i + a part_i <= s_max``;
    empty when ``lo > hi``. A tolerance of 1e-9 s_max absorbs rounding."""
    eps = 1e-9 * s_max
    lo, hi = 0.0, 1.0
    for i in range(4):
        c, d = base[i], part[i]
        if d > 0.0:
            lo = max(lo, -(c + eps) / d)
            hi = min(hi, (s_max + eps - c) / d)
        elif d < 0.0:
            lo = max(lo, (c - s_max - eps) / -d)
            hi = min(hi, (c + eps) / -d)
        elif c < -eps or c > s_max + eps:
            return 1.0, 0.0
    return lo, hi


@njit(inline=True)
def _min_max4(v: tuple) -> tuple[float, float]:
    """The smallest and the largest of four; NaN both if any is (as ``np.min`` and ``np.max``)."""
    lo = hi = v[0]
    if lo != lo:
        return lo, lo
    for i in range(1, 4):
        x = v[i]
        if x != x:
            return x, x
        if x < lo:
            lo = x
        if x > hi:
            hi = x
    return lo, hi


@njit(export="f8[::1](f8[:], f8[:], i8)")
def mix(wrench: np.ndarray, vp: np.ndarray, policy: int) -> np.ndarray:
    """``[T, tau_x, tau_y, tau_z]`` -> rotor speed commands (rad/s, 4), within [0, rotor_max]."""
    out = np.empty(4)
    mix_into(wrench, vp, policy, out)
    return out


@njit(inline=True)
def mix_into(wrench: np.ndarray, vp: np.ndarray, policy: int, out: np.ndarray) -> None:
    """``mix`` into ``out``: the batched engine allocates nothing."""
    w = mix_of(wrench[0], wrench[1], wrench[2], wrench[3], vp, policy)
    for i in range(4):
        out[i] = w[i]


@njit(inline=True)
def mix_of(thrust: float, tau_x: float, tau_y: float, tau_z: float, vp: np.ndarray, policy: int) -> tuple:
    """``mix`` of the wrench's four scalars, returning the four rotor speeds: the work stays in
    registers."""
    s_max = vp[P_ROTOR_MAX] * vp[P_ROTOR_MAX]
    thrust = min(max(thrust, 0.0), 4.0 * vp[P_KF] * s_max)
    b, rx, ry, yz = split_wrench(thrust, tau_x, tau_y, tau_z, vp)
    roll_pitch = (ry, -rx, -ry, rx)
    yaw = (yz, -yz, yz, -yz)
    if policy == PER_ROTOR:
        s = (b + ry + yz, b + -rx + -yz, b + -ry + yz, b + rx + -yz)
    else:
        full_rp = (b + ry, b + -rx, b + -ry, b + rx)
        lo, hi = _feasible_interval(full_rp, yaw, s_max)
        if lo <= hi:
            # Full roll/pitch fits with some share of yaw (yaw may even be what makes it fit).
            s = (full_rp[0] + hi * yz, full_rp[1] + hi * -yz, full_rp[2] + hi * yz, full_rp[3] + hi * -yz)
        else:
            # Lower the collective (never raise it) until roll/pitch fits under the upper limit,
            # as PX4 desaturates; then scale roll/pitch into what is left, then yaw.
            rp_min, rp_max = _min_max4(roll_pitch)
            ceiling = s_max - rp_max
            floor = -rp_min
            if b > ceiling:
                b = max(ceiling, floor) if floor <= ceiling else min(b, 0.5 * (s_max - rp_max - rp_min))
                b = max(b, 0.0)
            lowered = (b, b, b, b)
            a = _largest_scale(lowered, roll_pitch, s_max)
            with_rp = (b + a * ry, b + a * -rx, b + a * -ry, b + a * rx)
            a = _largest_scale(with_rp, yaw, s_max)
            s = (with_rp[0] + a * yz, with_rp[1] + a * -yz, with_rp[2] + a * yz, with_rp[3] + a * -yz)
    return (
        math.sqrt(min(max(s[0], 0.0), s_max)),
        math.sqrt(min(max(s[1], 0.0), s_max)),
        math.sqrt(min(max(s[2], 0.0), s_max)),
        math.sqrt(min(max(s[3], 0.0), s_max)),
    )
