"""The horizontal position loop over the attitude/altitude law.

The shape PX4's mc_pos_control (PositionControl.cpp) and ArduPilot's AC_PosControl share, in the
horizontal plane (the law below holds the altitude, so the vertical stays its own):

    v_sp  = v_ff + sqrt_controller(p_sp - p; MPC_XY_P, a_max),  |v_sp| <= min(speed, MPC_XY_VEL_MAX)
    v_cmd = v_sp, slewed at a_max                                  (no step in the velocity asked)
    s     = dv_cmd/dt, slewed at POS_FF_JERK                       (no step in the acceleration)
    a_sp  = a_ff + s + K_p (v_cmd - v) + K_i integral(v_cmd - v) - K_d dv/dt
    |a_sp| <= g tan(MPC_TILTMAX_AIR)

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
overshot a 10 m step by 16 % (at 8 m/s^3; 4 % at 60, 2.6 % with no limit). No I/O and no arrays on the way: a few
floats per tick at fc's 250 Hz.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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


def tilt_of(a_north: float, a_east: float, yaw: float, g: float) -> tuple[float, float]:
    """Roll and pitch (rad) that give the horizontal acceleration (m/s^2, NED) at heading ``yaw``
    while the thrust holds the weight (the module's docstring)."""
    c, s = math.cos(yaw), math.sin(yaw)
    forward = c * a_north + s * a_east
    right = -s * a_north + c * a_east
    pitch = math.atan2(-forward, g)
    roll = math.atan2(right * math.cos(pitch), g)
    return roll, pitch


def _limit(x: float, y: float, limit: float) -> tuple[float, float, bool]:
    n = math.hypot(x, y)
    if n <= limit or n == 0.0:
        return x, y, False
    return x * limit / n, y * limit / n, True


class PositionController:
    """One vehicle's loop state: the velocity command, the integral, the filtered derivative."""

    def __init__(self, gains: PositionGains, g: float) -> None:
        self.gains = gains
        self.g = g
        self.reset()

    def reset(self, velocity: tuple[float, float] = (0.0, 0.0)) -> None:
        """Start again from a vehicle moving at ``velocity`` (NE, m/s): the velocity command starts
        there, so taking over a moving vehicle asks for no jump."""
        self.v_cmd = [float(velocity[0]), float(velocity[1])]
        self.integral = [0.0, 0.0]
        self.v_last: list[float] | None = None
        self.v_dot = [0.0, 0.0]
        self.slope = (0.0, 0.0)  # the velocity command's, fed forward
        self.acceleration = (0.0, 0.0)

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
        return self.g * math.tan(math.radians(min(self.gains.tilt_max_deg, 89.0)))

    def velocity_command(
        self,
        position: tuple[float, float],
        target_position: tuple[float, float] | None,
        target_velocity: tuple[float, float],
        speed: float,
        accel: float,
        dt: float,
    ) -> tuple[float, float]:
        """The velocity the loop asks for this tick (NE, m/s): ``target_velocity`` plus the sqrt
        controller toward ``target_position`` (None: velocity only), at most ``speed`` (and
        MPC_XY_VEL_MAX), slewed at ``accel`` m/s^2."""
        k = self.gains
        vn, ve = target_velocity
        if target_position is not None:
            en, ee = target_position[0] - position[0], target_position[1] - position[1]
            distance = math.hypot(en, ee)
            if distance > 0.0:
                toward = sqrt_controller(distance, k.xy_p, accel)
                vn += toward * en / distance
                ve += toward * ee / distance
        vn, ve, _ = _limit(vn, ve, min(speed, k.vel_max))
        # toward the demand at SHAPE_RATE per second of the gap, and at most at accel
        k = min(1.0, SHAPE_RATE * dt)
        dn, de, _ = _limit(k * (vn - self.v_cmd[0]), k * (ve - self.v_cmd[1]), accel * dt)
        self.v_cmd = [self.v_cmd[0] + dn, self.v_cmd[1] + de]
        return self.v_cmd[0], self.v_cmd[1]

    def acceleration_command(
        self, velocity: tuple[float, float], v_cmd: tuple[float, float], a_ff: tuple[float, float], dt: float
    ) -> tuple[float, float]:
        """The velocity PID's acceleration (NE, m/s^2), tilt-limited, with the anti-windup."""
        k = self.gains
        if self.v_last is None:
            self.v_last = list(velocity)
        alpha = dt / (dt + 1.0 / (2.0 * math.pi * D_FILTER_HZ))
        for i in range(2):
            raw = (velocity[i] - self.v_last[i]) / dt if dt > 0 else 0.0
            self.v_dot[i] += alpha * (raw - self.v_dot[i])
        self.v_last = list(velocity)
        error = (v_cmd[0] - velocity[0], v_cmd[1] - velocity[1])
        a = [a_ff[i] + k.vel_p * error[i] + self.integral[i] - k.vel_d * self.v_dot[i] for i in range(2)]
        an, ae, saturated = _limit(a[0], a[1], self.a_tilt_max)
        for i in range(2):  # integrate unless at the limit and pushing further into it
            if not saturated or error[i] * a[i] < 0.0:
                self.integral[i] += k.vel_i * error[i] * dt
        self.integral[0], self.integral[1], _ = _limit(self.integral[0], self.integral[1], self.a_tilt_max)
        self.acceleration = (an, ae)
        return an, ae

    def update(
        self,
        position: tuple[float, float],
        velocity: tuple[float, float],
        yaw: float,
        target_position: tuple[float, float] | None,
        target_velocity: tuple[float, float] = (0.0, 0.0),
        target_accel: tuple[float, float] = (0.0, 0.0),
        speed: float = math.inf,
        accel: float | None = None,
        dt: float = 0.004,
    ) -> tuple[float, float]:
        """One tick: roll and pitch (rad) at heading ``yaw`` that fly the vehicle at ``position``
        and ``velocity`` (NE) to the target. ``accel`` defaults to MPC_ACC_HOR."""
        a_max = self.gains.acc_max if accel is None else accel
        before = self.v_cmd
        v_cmd = self.velocity_command(position, target_position, target_velocity, speed, a_max, dt)
        # the velocity command's own slope is fed forward, as PX4's trajectory feeds its acceleration,
        # at a limited jerk (a target's own acceleration is the sender's, fed as it comes)
        want = [(v_cmd[i] - before[i]) / dt for i in range(2)]
        dn, de, _ = _limit(want[0] - self.slope[0], want[1] - self.slope[1], self.gains.jerk_max * dt)
        self.slope = (self.slope[0] + dn, self.slope[1] + de)
        ff = (target_accel[0] + self.slope[0], target_accel[1] + self.slope[1])
        an, ae = self.acceleration_command(velocity, v_cmd, ff, dt)
        return tilt_of(an, ae, yaw, self.g)
