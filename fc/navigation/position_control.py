"""The horizontal position loop over the attitude/altitude law.

The shape PX4's mc_pos_control (PositionControl.cpp) and ArduPilot's AC_PosControl share, in the
horizontal plane (the law below holds the altitude, so the vertical stays its own):

    v_sp  = v_ff + sqrt_controller(p_sp - p; MPC_XY_P, a_max),  |v_sp| <= min(speed, MPC_XY_VEL_MAX)
    v_cmd = v_sp, slewed at a_max                                  (no step in the velocity asked)
    s     = dv_cmd/dt, slewed at POS_FF_JERK                       (no step in the acceleration)
    a_sp  = (a_ff if the target gives one, else s) + K_p (v_cmd - v) + K_i integral(v_cmd - v) - K_d dv/dt
    |a_sp| <= g tan(MPC_TILTMAX_AIR)

The acceleration fed forward is one of two, never their sum. A target that gives its acceleration
planned its trajectory, and its acceleration is its velocity's slope: with the command's slope fed
as well, a circle streamed with its centripetal acceleration counted it twice and flew 0.25 m inside
a 5 m circle at 2 m/s. A target that gives none (a step, a velocity stream, the navigator's points)
has the command's own slope fed, as PX4 feeds its trajectory generator's. An acceleration with no
velocity or position to track (MAVSDK's set_acceleration_ned) is integrated into the velocity
command, as ArduCopter's GUIDED integrates one: tracking a velocity of zero meanwhile, the PID
opposed it, and 1 m/s^2 for 2 s reached 0.5 m/s, not 2.

``sqrt_controller`` is ArduPilot's: proportional near the target, and beyond ``a_max / K^2`` the
speed from which ``a_max`` stops the vehicle on the target, so that a far target is approached at
a constant deceleration and not overshot. The acceleration becomes a tilt at the heading ``psi``
(FRD body, ZYX Euler, the thrust along -z_b holding the weight, as the altitude law of
``fc.control.altitude`` divides it by cos(tilt)):

    a_fwd = cos(psi) a_n + sin(psi) a_e,   a_right = -sin(psi) a_n + cos(psi) a_e
    pitch = atan(-a_fwd / g),              roll = atan(a_right cos(pitch) / g)

The integral is frozen while the acceleration is at its limit and grows toward it (anti-windup),
as PX4's is. The fed-forward slope changes at most at POS_FF_JERK (60 m/s^3): unslewed, it jumped
by MPC_ACC_HOR (17 deg of tilt in one tick) where the velocity command's slew stopped binding, and
a command moved a few mm/s by GPS noise read as metres per second squared for a tick. PX4 and
ArduPilot plan a jerk-limited trajectory instead (MPC_JERK_MAX 8, PSC_JERK_XY 5 m/s^3), which
knows to start braking early; a slew as slow as theirs, with no plan, lags the braking and
overshot a 10 m step by 16 % (at 8 m/s^3; 4 % at 60, 2.6 % with no limit).

One kernel, ``position_step``, on a state of 13 floats: fc's autopilot calls it through
``PositionController`` (ahead of time compiled, as the laws' ticks), and the batched engine
(``sitl.batch``) calls it in its flight loop, so that a campaign's position scenario flies the loop
fc flies. No I/O, and nothing allocated per tick.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fc.kernels.jit import njit

SHAPE_RATE = 40.0
"""How fast (1/s) the velocity command closes a gap to the demand too small for its slew to bind:
slewed alone, a gap of a few cm/s (a new target a few cm off, GPS noise) was closed in a tick or
two at the full MPC_ACC_HOR, and the slope fed forward was a 17 deg tilt impulse. A first-order
approach below accel / SHAPE_RATE and the slew above it meet with the same slope, as ArduPilot's
sqrt-shaped velocity does (shape_vel_accel)."""
D_FILTER_HZ = 5.0
"""Cut-off of the velocity derivative of the D term (PX4 filters it as MPC_VELD_LP, 5 Hz)."""


@dataclass(frozen=True)
class PositionGains:
    """The loop's gains and limits, with PX4's defaults (their parameter names in fc)."""

    xy_p: float = 0.95  # MPC_XY_P (1/s)
    vel_p: float = 1.8  # MPC_XY_VEL_P_ACC (1/s)
    vel_i: float = 0.4  # MPC_XY_VEL_I_ACC (1/s^2)
    vel_d: float = 0.2  # MPC_XY_VEL_D_ACC (-)
    vel_max: float = 12.0  # MPC_XY_VEL_MAX (m/s)
    acc_max: float = 3.0  # MPC_ACC_HOR (m/s^2)
    tilt_max_deg: float = 45.0  # MPC_TILTMAX_AIR (deg)
    jerk_max: float = 60.0  # POS_FF_JERK (m/s^3)

    @classmethod
    def of(cls, values: dict[str, float]) -> PositionGains:
        """The gains of a parameter set (``fc.process.params``)."""
        d = cls()
        return cls(*(values.get(name, default) for name, default in zip(PARAMETERS, vars(d).values(), strict=True)))


PARAMETERS = (
    "MPC_XY_P",
    "MPC_XY_VEL_P_ACC",
    "MPC_XY_VEL_I_ACC",
    "MPC_XY_VEL_D_ACC",
    "MPC_XY_VEL_MAX",
    "MPC_ACC_HOR",
    "MPC_TILTMAX_AIR",
    "POS_FF_JERK",
)
"""PositionGains' fields by their PX4 parameter names, in field order."""


# What a target gives (position_step's ``given``, bits): the velocity fed forward and the acceleration
GIVEN_POSITION, GIVEN_VELOCITY, GIVEN_ACCEL = 1, 2, 4

# The loop's state, one vehicle's floats (PositionController.state; a row of the engine's scratch).
S_V_CMD, S_INTEGRAL, S_V_LAST, S_V_DOT, S_SLOPE, S_ACCEL = 0, 2, 4, 6, 8, 10  # each NE
S_HAS_LAST = 12  # 1 once the derivative has a last velocity
STATE_SIZE = 13
# The gains as the kernel reads them: PositionGains' fields in order, then g, then the horizontal
# acceleration MPC_TILTMAX_AIR allows (g tan(tilt), worked out once, not every tick).
K_XY_P, K_VEL_P, K_VEL_I, K_VEL_D, K_VEL_MAX, K_ACC_MAX, K_TILT_MAX_DEG, K_JERK_MAX, K_G, K_A_TILT_MAX = range(10)
GAINS_SIZE = 10


def gain_array(gains: PositionGains, g: float) -> np.ndarray:
    """``gains`` and ``g`` as ``position_step`` reads them (K_*)."""
    a_tilt_max = g * math.tan(math.radians(min(gains.tilt_max_deg, 89.0)))
    return np.array([*vars(gains).values(), g, a_tilt_max], dtype=float)


@njit(inline=True)
def sqrt_controller(error: float, p: float, accel: float) -> float:
    """ArduPilot's sqrt_controller: the speed toward a target ``error`` metres away with gain ``p``
    and deceleration ``accel``: ``p e`` within ``accel / p^2``, ``sqrt(2 a (|e| - a / 2p^2))``
    beyond (the two meet with the same value and slope)."""
    if accel <= 0.0 or p <= 0.0:
        return error * p
    linear = accel / (p * p)
    if abs(error) <= linear:
        return error * p
    return math.copysign(math.sqrt(2.0 * accel * (abs(error) - 0.5 * linear)), error)


def stopping_distance(speed: float, p: float, accel: float) -> float:
    """How far the sqrt controller's target must be for the vehicle at ``speed`` to stop on it:
    ``sqrt_controller``'s inverse, as ArduPilot's stopping point."""
    if accel <= 0.0 or p <= 0.0:
        return speed / p if p > 0.0 else 0.0
    if speed <= accel / p:
        return speed / p
    return accel / (2.0 * p * p) + speed * speed / (2.0 * accel)


@njit(inline=True)
def tilt_of(a_north: float, a_east: float, heading_c: float, heading_s: float, g: float) -> tuple:
    """The tilt that gives the horizontal acceleration (m/s^2, NED) at the heading whose cosine and
    sine are ``heading_c``, ``heading_s``, while the thrust holds the weight (the module's
    docstring: pitch = atan(-a_fwd / g), roll = atan(a_right cos(pitch) / g)), as the quaternion
    ``qy(pitch) qx(roll)`` (w, x, y, z): the heading's quaternion times it
    (``fc.model.frames.quat_product``) is ``euler_to_quat(roll, pitch, heading)``.

    Worked out from the angles' cosines by half-angle formulas, without an arctangent or a sine:
    both angles lie within +-90 deg, where cos(a/2) = sqrt((1 + cos a) / 2) is at least 0.7."""
    forward = heading_c * a_north + heading_s * a_east
    right = -heading_s * a_north + heading_c * a_east
    r = math.sqrt(forward * forward + g * g)
    cos_p, sin_p = g / r, -forward / r
    u = right * cos_p
    r = math.sqrt(u * u + g * g)
    cos_r, sin_r = g / r, u / r
    cp = math.sqrt(0.5 * (1.0 + cos_p))
    sp = 0.5 * sin_p / cp
    cr = math.sqrt(0.5 * (1.0 + cos_r))
    sr = 0.5 * sin_r / cr
    return cp * cr, cp * sr, sp * cr, -sp * sr


@njit(inline=True)
def heading_of(w: float, x: float, y: float, z: float) -> tuple[float, float]:
    """The cosine and sine of the ZYX heading of the quaternion ``(w, x, y, z)`` (as
    ``fc.model.frames.quat_to_euler``'s yaw, without its arctangent); heading north at pitch
    +-90 deg, where the heading is not defined and quat_to_euler reports 0."""
    c, s = 1.0 - 2.0 * (y * y + z * z), 2.0 * (w * z + x * y)
    n = math.sqrt(c * c + s * s)
    if n == 0.0:
        return 1.0, 0.0
    return c / n, s / n


@njit(inline=True)
def _limit(x: float, y: float, limit: float) -> tuple[float, float, bool]:
    """(x, y) scaled to at most ``limit`` long, and whether it was (a square root only then: the
    loop limits five vectors a tick, and most ticks none binds)."""
    n2 = x * x + y * y
    if n2 <= limit * limit or n2 == 0.0:
        return x, y, False
    n = math.sqrt(n2)
    return x * limit / n, y * limit / n, True


STEP_SIGNATURE = "UniTuple(f8, 4)(f8[::1], f8[::1], f8, f8, f8, f8, f8, f8, i8, f8, f8, f8, f8, f8, f8, f8, f8, f8)"
"""``position_step``'s numba signature, for fc's ahead-of-time kernels."""


@njit(export=STEP_SIGNATURE, inline=True)
def position_step(
    s: np.ndarray,
    k: np.ndarray,
    north: float,
    east: float,
    v_north: float,
    v_east: float,
    heading_c: float,
    heading_s: float,
    given: int,
    target_north: float,
    target_east: float,
    target_v_north: float,
    target_v_east: float,
    target_a_north: float,
    target_a_east: float,
    speed: float,
    accel: float,
    dt: float,
) -> tuple:
    """One tick of the loop (the module's docstring) for the vehicle at (``north``, ``east``) moving
    at (``v_north``, ``v_east``) with the heading whose cosine and sine are ``heading_c`` and
    ``heading_s`` (``heading_of``): the tilt to fly (``tilt_of``'s quaternion). The target: a position,
    a velocity and an acceleration fed forward, each flown only when ``given`` (GIVEN_* bits) says
    the target gives it, a cruise ``speed`` and the ``accel`` its velocity command is slewed at.
    ``s`` (STATE_SIZE) is the loop's state, ``k`` (GAINS_SIZE) its gains (``gain_array``). fc's
    autopilot and the batched engine fly this one kernel; it allocates nothing."""
    before_n, before_e = s[S_V_CMD], s[S_V_CMD + 1]
    # the velocity asked: the target's, plus the sqrt controller toward its position
    vn, ve = (target_v_north, target_v_east) if given & GIVEN_VELOCITY else (0.0, 0.0)
    integrating = given & (GIVEN_POSITION | GIVEN_VELOCITY | GIVEN_ACCEL) == GIVEN_ACCEL
    if integrating:  # the command is the acceleration's integral, its slope the acceleration
        vn, ve = before_n + target_a_north * dt, before_e + target_a_east * dt
    if given & GIVEN_POSITION:
        en, ee = target_north - north, target_east - east
        distance = math.sqrt(en * en + ee * ee)
        if distance > 0.0:
            toward = sqrt_controller(distance, k[K_XY_P], accel)
            vn += toward * en / distance
            ve += toward * ee / distance
    vn, ve, _ = _limit(vn, ve, min(speed, k[K_VEL_MAX]))
    # the command moves toward it at SHAPE_RATE per second of the gap, and at most at accel
    shape = 1.0 if integrating else min(1.0, SHAPE_RATE * dt)
    dn, de, _ = _limit(shape * (vn - before_n), shape * (ve - before_e), math.inf if integrating else accel * dt)
    cmd_n, cmd_e = before_n + dn, before_e + de
    s[S_V_CMD], s[S_V_CMD + 1] = cmd_n, cmd_e
    # its own slope, at a limited jerk, is fed forward unless the target gives its acceleration
    # (the sender's, fed as it comes); kept either way, so that a target that stops giving one
    # hands over without a step
    want_n, want_e = (cmd_n - before_n) / dt, (cmd_e - before_e) / dt
    jn, je, _ = _limit(want_n - s[S_SLOPE], want_e - s[S_SLOPE + 1], k[K_JERK_MAX] * dt)
    s[S_SLOPE] += jn
    s[S_SLOPE + 1] += je
    if given & GIVEN_ACCEL:
        ff_n, ff_e = target_a_north, target_a_east
    else:
        ff_n, ff_e = s[S_SLOPE], s[S_SLOPE + 1]
    # the velocity PID, its derivative filtered at D_FILTER_HZ
    if s[S_HAS_LAST] == 0.0:
        s[S_V_LAST], s[S_V_LAST + 1], s[S_HAS_LAST] = v_north, v_east, 1.0
    alpha = dt / (dt + 1.0 / (2.0 * math.pi * D_FILTER_HZ))
    raw_n = (v_north - s[S_V_LAST]) / dt if dt > 0 else 0.0
    raw_e = (v_east - s[S_V_LAST + 1]) / dt if dt > 0 else 0.0
    s[S_V_DOT] += alpha * (raw_n - s[S_V_DOT])
    s[S_V_DOT + 1] += alpha * (raw_e - s[S_V_DOT + 1])
    s[S_V_LAST], s[S_V_LAST + 1] = v_north, v_east
    err_n, err_e = cmd_n - v_north, cmd_e - v_east
    want_an = ff_n + k[K_VEL_P] * err_n + s[S_INTEGRAL] - k[K_VEL_D] * s[S_V_DOT]
    want_ae = ff_e + k[K_VEL_P] * err_e + s[S_INTEGRAL + 1] - k[K_VEL_D] * s[S_V_DOT + 1]
    limit = k[K_A_TILT_MAX]
    an, ae, saturated = _limit(want_an, want_ae, limit)
    # integrate unless at the limit and pushing further into it (anti-windup)
    if not saturated or err_n * want_an < 0.0:
        s[S_INTEGRAL] += k[K_VEL_I] * err_n * dt
    if not saturated or err_e * want_ae < 0.0:
        s[S_INTEGRAL + 1] += k[K_VEL_I] * err_e * dt
    s[S_INTEGRAL], s[S_INTEGRAL + 1], _ = _limit(s[S_INTEGRAL], s[S_INTEGRAL + 1], limit)
    s[S_ACCEL], s[S_ACCEL + 1] = an, ae
    return tilt_of(an, ae, heading_c, heading_s, k[K_G])


class PositionController:
    """One vehicle's loop: its state (``S_*``) and gains, flown by ``position_step``."""

    def __init__(self, gains: PositionGains, g: float) -> None:
        self.g = g
        self.state = np.zeros(STATE_SIZE)
        self.gains = gains
        self.reset()

    @property
    def gains(self) -> PositionGains:
        return self._gains

    @gains.setter
    def gains(self, gains: PositionGains) -> None:
        self._gains = gains
        self._k = gain_array(gains, self.g)

    def reset(self, velocity: tuple[float, float] = (0.0, 0.0)) -> None:
        """Start again from a vehicle moving at ``velocity`` (NE, m/s): the velocity command starts
        there, so taking over a moving vehicle asks for no jump."""
        self.state[:] = 0.0
        self.state[S_V_CMD : S_V_CMD + 2] = velocity

    @property
    def v_cmd(self) -> tuple[float, float]:
        """The velocity command (NE, m/s) of the last tick."""
        return float(self.state[S_V_CMD]), float(self.state[S_V_CMD + 1])

    @property
    def acceleration(self) -> tuple[float, float]:
        """The tilt-limited acceleration (NE, m/s^2) of the last tick."""
        return float(self.state[S_ACCEL]), float(self.state[S_ACCEL + 1])

    def stopping_point(self, position: tuple[float, float], velocity: tuple[float, float]) -> tuple[float, float]:
        """Where the vehicle at ``position`` moving at ``velocity`` (NE) stops at MPC_ACC_HOR: the
        point a hold holds (ArduPilot's loiter and brake take the same)."""
        speed = math.hypot(velocity[0], velocity[1])
        if speed == 0.0:
            return position[0], position[1]
        d = stopping_distance(speed, self.gains.xy_p, self.gains.acc_max)
        return position[0] + velocity[0] / speed * d, position[1] + velocity[1] / speed * d

    @property
    def a_tilt_max(self) -> float:
        return float(self._k[K_A_TILT_MAX])

    def update(
        self,
        position: tuple[float, float],
        velocity: tuple[float, float],
        heading: tuple[float, float],
        target_position: tuple[float, float] | None,
        target_velocity: tuple[float, float] | None = None,
        target_accel: tuple[float, float] | None = None,
        speed: float = math.inf,
        accel: float | None = None,
        dt: float = 0.004,
    ) -> tuple:
        """One tick (``position_step``): the tilt (``tilt_of``'s quaternion) at ``heading`` (its
        cosine and sine, ``heading_of``) that flies the vehicle at ``position`` and ``velocity`` (NE)
        to the target; of its position, velocity and acceleration, None is one not given.
        ``accel`` defaults to MPC_ACC_HOR."""
        none = (0.0, 0.0)
        given = (
            (GIVEN_POSITION if target_position is not None else 0)
            | (GIVEN_VELOCITY if target_velocity is not None else 0)
            | (GIVEN_ACCEL if target_accel is not None else 0)
        )
        (tn, te), (tvn, tve), (tan, tae) = target_position or none, target_velocity or none, target_accel or none
        return position_step(
            self.state, self._k, position[0], position[1], velocity[0], velocity[1], heading[0], heading[1], given,
            tn, te, tvn, tve, tan, tae, speed,
            self.gains.acc_max if accel is None else accel, dt,
        )  # fmt: skip
