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
from fc.model.allocation import split_wrench_into
from fc.model.vehicle import P_KF, P_ROTOR_MAX

PRIORITISED = 0
PER_ROTOR = 1
SATURATION_POLICIES = {"prioritised": PRIORITISED, "per-rotor": PER_ROTOR}


@njit
def _largest_scale(base: np.ndarray, part: np.ndarray, s_max: float) -> float:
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


@njit
def _feasible_interval(base: np.ndarray, part: np.ndarray, s_max: float) -> tuple:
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


@njit(export="f8[::1](f8[:], f8[:], i8)")
def mix(wrench: np.ndarray, vp: np.ndarray, policy: int) -> np.ndarray:
    """``[T, tau_x, tau_y, tau_z]`` -> rotor speed commands (rad/s, 4), within [0, rotor_max]."""
    out = np.empty(4)
    mix_into(wrench, vp, policy, out, np.empty((6, 4)))
    return out


@njit
def mix_into(wrench: np.ndarray, vp: np.ndarray, policy: int, out: np.ndarray, work: np.ndarray) -> None:
    """``mix`` into ``out``, with ``work`` (6, 4) as scratch: the batched engine allocates nothing."""
    s_max = vp[P_ROTOR_MAX] * vp[P_ROTOR_MAX]
    thrust = min(max(wrench[0], 0.0), 4.0 * vp[P_KF] * s_max)
    base, roll_pitch, yaw, s = work[0], work[1], work[2], work[3]
    split_wrench_into(thrust, wrench[1], wrench[2], wrench[3], vp, base, roll_pitch, yaw)
    if policy == PER_ROTOR:
        for i in range(4):
            s[i] = base[i] + roll_pitch[i] + yaw[i]
    else:
        full_rp = work[4]
        for i in range(4):
            full_rp[i] = base[i] + roll_pitch[i]
        lo, hi = _feasible_interval(full_rp, yaw, s_max)
        if lo <= hi:
            # Full roll/pitch fits with some share of yaw (yaw may even be what makes it fit).
            for i in range(4):
                s[i] = full_rp[i] + hi * yaw[i]
        else:
            # Lower the collective (never raise it) until roll/pitch fits under the upper limit,
            # as PX4 desaturates; then scale roll/pitch into what is left, then yaw.
            ceiling = s_max - roll_pitch.max()
            floor = -roll_pitch.min()
            b = base[0]
            if b > ceiling:
                b = (
                    max(ceiling, floor)
                    if floor <= ceiling
                    else min(b, 0.5 * (s_max - roll_pitch.max() - roll_pitch.min()))
                )
                b = max(b, 0.0)
            lowered, with_rp = work[4], work[5]
            lowered[:] = b
            a = _largest_scale(lowered, roll_pitch, s_max)
            for i in range(4):
                with_rp[i] = lowered[i] + a * roll_pitch[i]
            a = _largest_scale(with_rp, yaw, s_max)
            for i in range(4):
                s[i] = with_rp[i] + a * yaw[i]
    for i in range(4):
        out[i] = math.sqrt(min(max(s[i], 0.0), s_max))
