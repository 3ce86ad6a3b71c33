"""Nonlinear3 [52]: A. Tayebi, "Unit quaternion-based output feedback for the attitude tracking
problem", IEEE TAC 53(6), 2008 (Section IV-A-3). It needs no angular-velocity feedback: an
auxiliary unit quaternion ``Qbar`` filters the attitude error and supplies the damping.

    Q_e = Q_d^-1 * Q,   Q~ = Qbar^-1 * Q_e
    dQbar = 0.5 Qbar * (0, beta),   beta = Gamma q~,   Qbar(0) = Q_e(0)
    M_B = -a1 q_e - a2 q~ + J R_e^T dOmega_d + S(Omegabar_d) J Omegabar_d,   Omegabar_d = R_e^T Omega_d

with a1 = a2 = 30 (the paper) and ``Gamma = gamma I``; [52]'s Gamma is not in the paper, so gamma
is fitted to Table 2 case 1 (``gcs calibrate``). No gyroscopic or drag compensation and no
altitude law: it flies with the proposed altitude law (``fc.control.altitude``), and its altitude
numbers are marked as borrowed. ``Qbar`` is integrated exactly (quaternion exponential) each
tick. ``Q_e`` is kept on the hemisphere of the previous tick, so a sign flip of the reference's
representation (the same attitude) does not make the vehicle unwind a full turn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fc.control.altitude import altitude_thrust
from fc.control.gains import FirstOrderMode, check_positive, check_sampled_data
from fc.kernels.jit import njit
from fc.model.frames import cross, mat_vec, quat_conjugate, quat_multiply, quat_to_rotation
from fc.model.vehicle import P_JX, P_JY, P_JZ, VehicleParams


@dataclass(frozen=True)
class Nonlinear3Gains:
    a1: float = 30.0
    a2: float = 30.0
    gamma: float = 0.0  # 0: the calibrated value
    k3: float = 4.0  # borrowed: the proposed altitude law
    k4: float = 4.0

    def __post_init__(self) -> None:
        if self.gamma == 0.0:
            from fc.control.calibration import calibrated

            object.__setattr__(self, "gamma", calibrated("nonlinear3", "gamma"))
        check_positive(N3_A1=self.a1, N3_A2=self.a2, N3_GAMMA=self.gamma, ALT_K3=self.k3, ALT_K4=self.k4)


@njit(export="f8[::1](f8[:], f8[:], f8[:], f8, f8, f8, f8, f8, f8, f8[:])")
def nonlinear3_wrench(
    x: np.ndarray,
    sp: np.ndarray,
    memory: np.ndarray,
    a1: float,
    a2: float,
    gamma: float,
    k3: float,
    k4: float,
    dt: float,
    vp: np.ndarray,
) -> np.ndarray:
    """``[T, M_B]`` of Nonlinear3. ``memory`` = [Qbar (4), previous Q_e (4), started flag], updated in place."""
    q_e = quat_multiply(quat_conjugate(sp[0:4]), x[6:10])
    if memory[8] == 0.0:
        if q_e[0] < 0.0:
            q_e = -q_e
        memory[0:4] = q_e
        memory[8] = 1.0
    elif q_e[0] * memory[4] + q_e[1] * memory[5] + q_e[2] * memory[6] + q_e[3] * memory[7] < 0.0:
        q_e = -q_e
    memory[4:8] = q_e
    q_bar = memory[0:4].copy()
    q_tilde = quat_multiply(quat_conjugate(q_bar), q_e)
    R_e_T = quat_to_rotation(q_e).T
    J = np.array([vp[P_JX], vp[P_JY], vp[P_JZ]])
    omega_bar_d = mat_vec(R_e_T, sp[4:7])
    torque = -a1 * q_e[1:4] - a2 * q_tilde[1:4] + J * mat_vec(R_e_T, sp[7:10]) + cross(omega_bar_d, J * omega_bar_d)
    # dQbar = 0.5 Qbar * (0, beta), beta held over the tick: Qbar <- Qbar * exp(beta dt / 2)
    beta = gamma * q_tilde[1:4]
    angle = math.sqrt(beta[0] ** 2 + beta[1] ** 2 + beta[2] ** 2) * dt
    if angle > 0.0:
        s = math.sin(0.5 * angle) / (angle / dt)
        step = np.array([math.cos(0.5 * angle), s * beta[0], s * beta[1], s * beta[2]])
        q_bar = quat_multiply(q_bar, step)
        n = math.sqrt(q_bar[0] ** 2 + q_bar[1] ** 2 + q_bar[2] ** 2 + q_bar[3] ** 2)
        memory[0:4] = q_bar / n
    out = np.empty(4)
    out[0] = altitude_thrust(x, sp, quat_to_rotation(x[6:10])[2, 2], k3, k4, False, vp)
    out[1:4] = torque
    return out


class Nonlinear3Controller:
    name = "nonlinear3"

    def __init__(self, vehicle: VehicleParams, gains: Nonlinear3Gains | None = None, rate_hz: float = 4000.0) -> None:
        self.vehicle = vehicle
        self.gains = gains or Nonlinear3Gains()
        self.dt = 1.0 / rate_hz
        self._vp = vehicle.as_array()
        self._memory = np.zeros(9)

    def update(self, state: np.ndarray, setpoint: np.ndarray, rotor_speeds: np.ndarray) -> np.ndarray:
        g = self.gains
        return nonlinear3_wrench(state, setpoint, self._memory, g.a1, g.a2, g.gamma, g.k3, g.k4, self.dt, self._vp)

    def sampled_modes(self) -> list[FirstOrderMode]:
        """The auxiliary filter ``dq~ ~ -(gamma/2) q~`` and the borrowed altitude loop. The stiff
        attitude loop has no first-order mode; the rate study (`gcs paper`) shows where it fails."""
        g = self.gains
        return [
            FirstOrderMode("N3_GAMMA", g.gamma, "auxiliary filter", "2", 2.0),
            FirstOrderMode("ALT_K4", g.k4, "altitude", "m", self.vehicle.m),
        ]

    def check_rate(self, rate_hz: float) -> None:
        check_sampled_data(self.sampled_modes(), rate_hz)

    @property
    def climb_time_constant(self) -> float:
        """``k4 / k3`` (s), of the borrowed altitude law (Eq. 34)."""
        return self.gains.k4 / self.gains.k3

    def reset(self) -> None:
        self._memory[:] = 0.0
