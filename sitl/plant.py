"""The paper's quadcopter (Eq. 3-5, Table 1) integrated with fixed-step RK4.

    m dv = m g e3 + R(q) [0, 0, -T] - k_t (v - v_wind)               Eq. (4)-(5), NED
    J dOmega = M_B - Omega x J Omega - J_r Omega x [0, 0, w_r] - k_r Omega    Eq. (3)
    dq = 0.5 q * (0, Omega)                                          Eq. (2)

Thrust and torque come from the rotor speeds through ``fc.model.allocation``. Rotor speeds are limited
to [0, rotor_max]; with ``motor_tau > 0`` they follow the command through a first-order lag,
advanced exactly (``w += (w_cmd - w)(1 - exp(-dt/tau))``) once per step and held through the RK4
stages. The quaternion is renormalised after every step. An optional flat ground at z = 0 stops
the vehicle (no bounce; a slide slows by friction); the paper's runs switch it off. On the ground the vehicle
settles level at its heading in ``SETTLING_TIME_S``, turning as its gyro sees.

The plant state is the 13-element ``fc.model.signals`` state followed by the 4 rotor speeds.
"""

from __future__ import annotations

import math

import numpy as np

from fc.kernels.jit import njit
from fc.model.allocation import rotor_wrench, rotor_wrench_of
from fc.model.frames import rotation_entries
from fc.model.signals import STATE_SIZE, hover_state
from fc.model.vehicle import (
    P_G,
    P_JR,
    P_JX,
    P_JY,
    P_JZ,
    P_KRX,
    P_KRY,
    P_KRZ,
    P_KTX,
    P_KTY,
    P_KTZ,
    P_M,
    P_MOTOR_TAU,
    P_ROTOR_MAX,
    P_WIND_D,
    P_WIND_E,
    P_WIND_N,
    VehicleParams,
)

PLANT_STATE_SIZE = STATE_SIZE + 4
ROTORS = slice(STATE_SIZE, STATE_SIZE + 4)

# Events that ``advance`` reports as bit flags (it never raises inside the hot path).
EVENT_NONE = 0
EVENT_NOT_FINITE = 1
EVENT_GROUND_CONTACT = 2
EVENT_ROTOR_JUMP = 4  # some rotor was commanded more than ROTOR_JUMP_FRACTION of its range away from its speed
ROTOR_JUMP_FRACTION = 0.25


@njit(export="f8[::1](f8[:], f8[:], f8[:])")
def body_derivative(x: np.ndarray, w: np.ndarray, vp: np.ndarray) -> np.ndarray:
    """``dx/dt`` of the 13-element rigid-body state at rotor speeds ``w`` (Eq. 2-5)."""
    d = np.empty(STATE_SIZE)
    derivative_into(x, w, vp, d)
    return d


@njit
def derivative_into(x: np.ndarray, w: np.ndarray, vp: np.ndarray, d: np.ndarray) -> None:
    """``body_derivative`` written into ``d`` (no allocation)."""
    thrust, tau_x, tau_y, tau_z, w_r = rotor_wrench(w, vp)
    k = _derivative_of(_state_tuple(x), (thrust, tau_x, tau_y, tau_z, w_r), vp)
    for i in range(STATE_SIZE):
        d[i] = k[i]


@njit
def _state_tuple(x: np.ndarray) -> tuple:
    return (x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], x[8], x[9], x[10], x[11], x[12])


@njit
def _derivative_of(x: tuple, wrench: tuple, vp: np.ndarray) -> tuple:
    """``dx/dt`` (Eq. 2-5) of the state ``x`` (13 scalars) under the rotors' ``(T, tau_x, tau_y,
    tau_z, w_r)``. RK4 holds the rotor speeds over a step, so it computes the rotor wrench once
    for its four evaluations; the state lives in scalars (registers), not in arrays, which halves
    the cost of a step (the same arithmetic, in the same order)."""
    thrust, tau_x, tau_y, tau_z, w_r = wrench
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    p, q, r = x[10], x[11], x[12]
    m = vp[P_M]
    jx, jy, jz, jr = vp[P_JX], vp[P_JY], vp[P_JZ], vp[P_JR]
    # R(q) [0, 0, -T] is minus T times the third column of R(q).
    # the drag acts on the velocity through the air (the wind is zero unless a campaign blows it)
    # J dOmega = M_B - Omega x J Omega - J_r Omega x [0, 0, w_r] - k_r Omega
    return (
        x[3],
        x[4],
        x[5],
        (-thrust * 2.0 * (qx * qz + qw * qy) - vp[P_KTX] * (x[3] - vp[P_WIND_N])) / m,
        (-thrust * 2.0 * (qy * qz - qw * qx) - vp[P_KTY] * (x[4] - vp[P_WIND_E])) / m,
        vp[P_G] + (-thrust * (1.0 - 2.0 * (qx * qx + qy * qy)) - vp[P_KTZ] * (x[5] - vp[P_WIND_D])) / m,
        0.5 * (-qx * p - qy * q - qz * r),
        0.5 * (qw * p + qy * r - qz * q),
        0.5 * (qw * q - qx * r + qz * p),
        0.5 * (qw * r + qx * q - qy * p),
        (tau_x - (q * jz * r - r * jy * q) - jr * q * w_r - vp[P_KRX] * p) / jx,
        (tau_y - (r * jx * p - p * jz * r) + jr * p * w_r - vp[P_KRY] * q) / jy,
        (tau_z - (p * jy * q - q * jx * p) - vp[P_KRZ] * r) / jz,
    )


@njit
def _plus(x: tuple, h: float, k: tuple) -> tuple:
    """``x + h k`` for 13-scalar states."""
    return (
        x[0] + h * k[0],
        x[1] + h * k[1],
        x[2] + h * k[2],
        x[3] + h * k[3],
        x[4] + h * k[4],
        x[5] + h * k[5],
        x[6] + h * k[6],
        x[7] + h * k[7],
        x[8] + h * k[8],
        x[9] + h * k[9],
        x[10] + h * k[10],
        x[11] + h * k[11],
        x[12] + h * k[12],
    )


@njit
def _rk4_of(x: tuple, wrench: tuple, vp: np.ndarray, dt: float) -> tuple:
    """One classical RK4 step of the 13 scalars ``x`` under the rotors' ``rotor_wrench``, held
    over the step (the rotor speeds are); the quaternion renormalised."""
    h = 0.5 * dt
    k1 = _derivative_of(x, wrench, vp)
    k2 = _derivative_of(_plus(x, h, k1), wrench, vp)
    k3 = _derivative_of(_plus(x, h, k2), wrench, vp)
    k4 = _derivative_of(_plus(x, dt, k3), wrench, vp)
    s = dt / 6.0
    o6 = x[6] + s * (k1[6] + 2.0 * k2[6] + 2.0 * k3[6] + k4[6])
    o7 = x[7] + s * (k1[7] + 2.0 * k2[7] + 2.0 * k3[7] + k4[7])
    o8 = x[8] + s * (k1[8] + 2.0 * k2[8] + 2.0 * k3[8] + k4[8])
    o9 = x[9] + s * (k1[9] + 2.0 * k2[9] + 2.0 * k3[9] + k4[9])
    n = math.sqrt(o6**2 + o7**2 + o8**2 + o9**2)
    return (
        x[0] + s * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        x[1] + s * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        x[2] + s * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        x[3] + s * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
        x[4] + s * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
        x[5] + s * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
        o6 / n,
        o7 / n,
        o8 / n,
        o9 / n,
        x[10] + s * (k1[10] + 2.0 * k2[10] + 2.0 * k3[10] + k4[10]),
        x[11] + s * (k1[11] + 2.0 * k2[11] + 2.0 * k3[11] + k4[11]),
        x[12] + s * (k1[12] + 2.0 * k2[12] + 2.0 * k3[12] + k4[12]),
    )


@njit
def rk4_step(x: np.ndarray, w: np.ndarray, vp: np.ndarray, dt: float) -> np.ndarray:
    """One classical RK4 step of ``body_derivative`` with rotor speeds held; quaternion renormalised."""
    out = np.empty(STATE_SIZE)
    y = _rk4_of(_state_tuple(x), rotor_wrench(w, vp), vp, dt)
    for i in range(STATE_SIZE):
        out[i] = y[i]
    return out


@njit
def motor_blend(vp: np.ndarray, dt: float) -> float:
    """The share of the way from speed to command a rotor goes in one step of ``dt`` (first-order
    lag, advanced exactly; 1 without lag)."""
    tau = vp[P_MOTOR_TAU]
    return 1.0 if tau <= 0.0 else 1.0 - math.exp(-dt / tau)


GROUND_FRICTION = 0.5
"""The ground's friction coefficient: a sliding vehicle slows at this many g (rubber feet on grass,
about; a 1 m/s touchdown drift stops within 0.2 s and 10 cm)."""
SETTLING_TIME_S = 0.05
"""How fast a vehicle on the ground settles level on its legs (the time constant of its tilt)."""


@njit
def _slide(state: np.ndarray, slowing: float) -> None:
    """Take ``slowing`` (m/s) off the horizontal velocity ``state[3:5]``, to rest at most."""
    speed = math.hypot(state[3], state[4])
    kept = max(0.0, 1.0 - slowing / speed) if speed > 0.0 else 0.0
    state[3] *= kept
    state[4] *= kept


@njit
def _settle_on_legs(state: np.ndarray, dt: float) -> None:
    """Body rates that turn a vehicle on flat ground level at its heading, as a rotation its gyro
    sees: ``Omega = k (e3 x g_B)`` with ``g_B = R(q)^T e3`` the down direction in the body, which
    drives ``g_B`` to ``e3`` at ``k = 1 / SETTLING_TIME_S`` (capped for stability at ``0.5 / dt``)."""
    _, _, _, _, _, _, r20, r21, _ = rotation_entries(state[6], state[7], state[8], state[9])
    k = min(1.0 / SETTLING_TIME_S, 0.5 / dt)
    state[10] = -k * r21
    state[11] = k * r20
    state[12] = 0.0


@njit(export="i8(f8[:], f8[:], f8[:], f8, i8, b1)")
def advance(state: np.ndarray, command: np.ndarray, vp: np.ndarray, dt: float, steps: int, ground: bool) -> int:
    """Advance the plant state (17, in place) by ``steps`` steps of ``dt`` under a rotor command;
    returns EVENT_* bit flags (see ``advance_blended``)."""
    return advance_blended(state, command, vp, dt, steps, ground, motor_blend(vp, dt))


@njit
def advance_blended(
    state: np.ndarray, command: np.ndarray, vp: np.ndarray, dt: float, steps: int, ground: bool, blend: float
) -> int:
    """Advance the plant state (17, in place) by ``steps`` steps of ``dt`` under a rotor command,
    the rotors' lag given as ``motor_blend(vp, dt)`` (the batched engine computes it once a flight).

    Returns EVENT_* bit flags: EVENT_NOT_FINITE (state stopped at the last finite value),
    EVENT_GROUND_CONTACT (touched the ground during these steps), EVENT_ROTOR_JUMP (a rotor
    commanded far from the speed it has: on most ticks in a row, a limit cycle), or EVENT_NONE.
    """
    w_max = vp[P_ROTOR_MAX]
    event = np.int64(EVENT_NONE)  # not the literal 0: inlined, numba would type it Literal[int](0)
    c0, c1, c2, c3 = command[0], command[1], command[2], command[3]
    # NaN passes through to be reported
    c0 = min(max(c0, 0.0), w_max) if c0 == c0 else c0
    c1 = min(max(c1, 0.0), w_max) if c1 == c1 else c1
    c2 = min(max(c2, 0.0), w_max) if c2 == c2 else c2
    c3 = min(max(c3, 0.0), w_max) if c3 == c3 else c3
    jump = ROTOR_JUMP_FRACTION * w_max
    # the rotor speeds follow the body state; indexed, not viewed (a view costs two
    # reference-count calls a step)
    r = STATE_SIZE
    w0, w1, w2, w3 = state[r], state[r + 1], state[r + 2], state[r + 3]
    if abs(c0 - w0) > jump or abs(c1 - w1) > jump or abs(c2 - w2) > jump or abs(c3 - w3) > jump:
        event |= EVENT_ROTOR_JUMP
    for _ in range(steps):
        state[r] += (c0 - state[r]) * blend
        state[r + 1] += (c1 - state[r + 1]) * blend
        state[r + 2] += (c2 - state[r + 2]) * blend
        state[r + 3] += (c3 - state[r + 3]) * blend
        wrench = rotor_wrench_of(state[r], state[r + 1], state[r + 2], state[r + 3], vp)
        x = _rk4_of(_state_tuple(state), wrench, vp, dt)
        finite = True
        for i in range(STATE_SIZE):
            finite &= math.isfinite(x[i])
        if not finite:
            return event | EVENT_NOT_FINITE
        standing = ground and state[2] >= 0.0 and state[3] == 0.0 and state[4] == 0.0
        n, e = state[0], state[1]
        for i in range(STATE_SIZE):
            state[i] = x[i]
        if ground and x[2] >= 0.0:
            # Flat ground at z = 0: no penetration, no bounce, no spin; a slide slows by friction
            # (stopped within a step, it read as thousands of m/s^2 to the accelerometer); the
            # vehicle settles on its legs, level at its heading (zeroing the rates alone let the
            # rotors' torque turn it a little each step: an uneven rotor tilted it 0.1 deg a second
            # on the ground, and a vehicle that touched down tilted sat tilted)
            state[2] = 0.0
            if x[5] > 0.0:
                state[5] = 0.0
            _slide(state, GROUND_FRICTION * vp[P_G] * dt)
            if standing:  # where it stood, not where one step's tilted thrust moved it
                state[0], state[1] = n, e
            _settle_on_legs(state, dt)
            event |= EVENT_GROUND_CONTACT
    return event


class Plant:
    """The simulated vehicle: state, parameters and a fixed integration step."""

    def __init__(
        self, vehicle: VehicleParams, rate_hz: float = 1000.0, ground: bool = True, state: np.ndarray | None = None
    ) -> None:
        if not rate_hz > 0.0 or not math.isfinite(rate_hz):
            raise ValueError(f"plant rate {rate_hz} Hz must be a finite positive number")
        self.vehicle = vehicle
        self.rate_hz = float(rate_hz)
        self.dt = 1.0 / self.rate_hz
        self.ground = bool(ground)
        self._vp = vehicle.as_array()
        self.state = np.zeros(PLANT_STATE_SIZE)
        self.reset(hover_state() if state is None else state)
        advance(self.state, self.state[ROTORS].copy(), self._vp, self.dt, 0, self.ground)  # compile/load now

    def reset(self, body_state: np.ndarray, rotor_speed: float | None = None) -> None:
        """Put the vehicle in ``body_state`` (13) with every rotor at ``rotor_speed`` (default hover)."""
        self.state[:STATE_SIZE] = body_state
        self.state[ROTORS] = self.vehicle.hover_rotor_speed if rotor_speed is None else rotor_speed

    @property
    def body(self) -> np.ndarray:
        """The 13-element truth state (a view)."""
        return self.state[:STATE_SIZE]

    @property
    def rotor_speeds(self) -> np.ndarray:
        return self.state[ROTORS]

    def set_wind(self, air: np.ndarray) -> None:
        """The air's velocity (NED, m/s) the drag acts on from now (``sitl.wind``)."""
        self._vp[P_WIND_N : P_WIND_D + 1] = air

    def step(self, command: np.ndarray, steps: int = 1) -> int:
        """Integrate ``steps`` plant steps under a rotor speed command; returns an EVENT_* code."""
        return advance(self.state, command, self._vp, self.dt, steps, self.ground)
