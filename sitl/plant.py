"""The paper's quadcopter (Eq. 3-5, Table 1) integrated with fixed-step RK4.

    m dv = m g e3 + R(q) [0, 0, -T] - k_t (v - v_wind)               Eq. (4)-(5), NED
    J dOmega = M_B - Omega x J Omega - J_r Omega x [0, 0, w_r] - k_r Omega    Eq. (3)
    dq = 0.5 q * (0, Omega)                                          Eq. (2)

Thrust and torque come from the rotor speeds through ``fc.model.allocation``. Rotor speeds are limited
to [0, rotor_max]; with ``motor_tau > 0`` they follow the command through a first-order lag,
advanced exactly (``w += (w_cmd - w)(1 - exp(-dt/tau))``) once per step and held through the RK4
stages. The quaternion is renormalised after every step. An optional flat ground at z = 0 stops
the vehicle (no bounce, no slide); the paper's runs switch it off.

The plant state is the 13-element ``fc.model.signals`` state followed by the 4 rotor speeds.
"""

from __future__ import annotations

import math

import numpy as np

from fc.kernels.jit import njit
from fc.model.allocation import rotor_wrench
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
    """``body_derivative`` written into ``d``: the physics step calls it four times a step and
    allocates nothing."""
    thrust, tau_x, tau_y, tau_z, w_r = rotor_wrench(w, vp)
    _derivative_under(x, thrust, tau_x, tau_y, tau_z, w_r, vp, d)


@njit
def _derivative_under(
    x: np.ndarray, thrust: float, tau_x: float, tau_y: float, tau_z: float, w_r: float, vp: np.ndarray, d: np.ndarray
) -> None:
    """``dx/dt`` under the rotors' thrust and torque (Eq. 2-5): RK4 holds the rotor speeds over
    a step, so it computes the rotor wrench once for its four evaluations."""
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    p, q, r = x[10], x[11], x[12]
    m = vp[P_M]
    jx, jy, jz, jr = vp[P_JX], vp[P_JY], vp[P_JZ], vp[P_JR]
    d[0] = x[3]
    d[1] = x[4]
    d[2] = x[5]
    # R(q) [0, 0, -T] is minus T times the third column of R(q).
    # the drag acts on the velocity through the air (the wind is zero unless a campaign blows it)
    d[3] = (-thrust * 2.0 * (qx * qz + qw * qy) - vp[P_KTX] * (x[3] - vp[P_WIND_N])) / m
    d[4] = (-thrust * 2.0 * (qy * qz - qw * qx) - vp[P_KTY] * (x[4] - vp[P_WIND_E])) / m
    d[5] = vp[P_G] + (-thrust * (1.0 - 2.0 * (qx * qx + qy * qy)) - vp[P_KTZ] * (x[5] - vp[P_WIND_D])) / m
    d[6] = 0.5 * (-qx * p - qy * q - qz * r)
    d[7] = 0.5 * (qw * p + qy * r - qz * q)
    d[8] = 0.5 * (qw * q - qx * r + qz * p)
    d[9] = 0.5 * (qw * r + qx * q - qy * p)
    # J dOmega = M_B - Omega x J Omega - J_r Omega x [0, 0, w_r] - k_r Omega
    d[10] = (tau_x - (q * jz * r - r * jy * q) - jr * q * w_r - vp[P_KRX] * p) / jx
    d[11] = (tau_y - (r * jx * p - p * jz * r) + jr * p * w_r - vp[P_KRY] * q) / jy
    d[12] = (tau_z - (p * jy * q - q * jx * p) - vp[P_KRZ] * r) / jz


@njit
def rk4_step(x: np.ndarray, w: np.ndarray, vp: np.ndarray, dt: float) -> np.ndarray:
    """One classical RK4 step of ``body_derivative`` with rotor speeds held; quaternion renormalised."""
    out = np.empty(STATE_SIZE)
    rk4_into(x, w, vp, dt, out, np.empty((5, STATE_SIZE)))
    return out


@njit
def rk4_into(x: np.ndarray, w: np.ndarray, vp: np.ndarray, dt: float, out: np.ndarray, work: np.ndarray) -> None:
    """``rk4_step`` into ``out``, with ``work`` (5, 13) as scratch: no allocation."""
    k1, k2, k3, k4, y = work[0], work[1], work[2], work[3], work[4]
    thrust, tau_x, tau_y, tau_z, w_r = rotor_wrench(w, vp)
    _derivative_under(x, thrust, tau_x, tau_y, tau_z, w_r, vp, k1)
    for i in range(STATE_SIZE):
        y[i] = x[i] + 0.5 * dt * k1[i]
    _derivative_under(y, thrust, tau_x, tau_y, tau_z, w_r, vp, k2)
    for i in range(STATE_SIZE):
        y[i] = x[i] + 0.5 * dt * k2[i]
    _derivative_under(y, thrust, tau_x, tau_y, tau_z, w_r, vp, k3)
    for i in range(STATE_SIZE):
        y[i] = x[i] + dt * k3[i]
    _derivative_under(y, thrust, tau_x, tau_y, tau_z, w_r, vp, k4)
    for i in range(STATE_SIZE):
        out[i] = x[i] + (dt / 6.0) * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    n = math.sqrt(out[6] ** 2 + out[7] ** 2 + out[8] ** 2 + out[9] ** 2)
    for i in range(6, 10):
        out[i] /= n


@njit(export="i8(f8[:], f8[:], f8[:], f8, i8, b1)")
def advance(state: np.ndarray, command: np.ndarray, vp: np.ndarray, dt: float, steps: int, ground: bool) -> int:
    """Advance the plant state (17, in place) by ``steps`` steps of ``dt`` under a rotor command;
    returns EVENT_* bit flags (see ``advance_into``)."""
    return advance_into(state, command, vp, dt, steps, ground, np.empty((7, STATE_SIZE)))


@njit
def advance_into(
    state: np.ndarray, command: np.ndarray, vp: np.ndarray, dt: float, steps: int, ground: bool, scratch: np.ndarray
) -> int:
    """Advance the plant state (17, in place) by ``steps`` steps of ``dt`` under a rotor command.

    Returns EVENT_* bit flags: EVENT_NOT_FINITE (state stopped at the last finite value),
    EVENT_GROUND_CONTACT (touched the ground during these steps), EVENT_ROTOR_JUMP (a rotor
    commanded far from the speed it has: on most ticks in a row, a limit cycle), or EVENT_NONE.
    """
    w_max = vp[P_ROTOR_MAX]
    tau = vp[P_MOTOR_TAU]
    blend = 1.0 if tau <= 0.0 else 1.0 - math.exp(-dt / tau)
    event = EVENT_NONE
    work, x, cmd = scratch[0:5], scratch[5], scratch[6, 0:4]  # (7, 13): no allocation here
    for i in range(4):
        c = command[i]
        cmd[i] = min(max(c, 0.0), w_max) if c == c else c  # NaN passes through to be reported
        if abs(cmd[i] - state[STATE_SIZE + i]) > ROTOR_JUMP_FRACTION * w_max:
            event |= EVENT_ROTOR_JUMP
    for _ in range(steps):
        for i in range(4):
            state[STATE_SIZE + i] += (cmd[i] - state[STATE_SIZE + i]) * blend
        rk4_into(state[:STATE_SIZE], state[STATE_SIZE:], vp, dt, x, work)
        for i in range(STATE_SIZE):
            if not math.isfinite(x[i]):
                return event | EVENT_NOT_FINITE
        if ground and x[2] >= 0.0:
            # Flat ground at z = 0: no penetration, no bounce, no slide, no spin.
            x[2] = 0.0
            if x[5] > 0.0:
                x[5] = 0.0
            x[3] = 0.0
            x[4] = 0.0
            x[10] = 0.0
            x[11] = 0.0
            x[12] = 0.0
            event |= EVENT_GROUND_CONTACT
        state[:STATE_SIZE] = x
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

    def step(self, command: np.ndarray, steps: int = 1) -> int:
        """Integrate ``steps`` plant steps under a rotor speed command; returns an EVENT_* code."""
        return advance(self.state, command, self._vp, self.dt, steps, self.ground)
