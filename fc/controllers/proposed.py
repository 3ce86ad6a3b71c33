"""The paper's proposed controller: quaternion feedback linearisation of attitude (Eq. 6-23,
with two corrections) and the linearising altitude law (Eq. 32-34, see ``fc.altitude``).

Attitude (PAPER_NOTES section 3):

    q_e = q_d^* q  (sign flipped when q_e0 < 0: the shortest way)        Eq. (6)
    R_e = R(q_e),  Omega_e = Omega - R_e^T Omega_d                       Eq. (15)
    x_e = Omega_e + k1 q_ve                                              Eq. (16)
    dq_ve = 0.5 (q_e0 Omega_e + q_ve x Omega_e)                          Eq. (11)
    M_B = -k1 J dq_ve - k2 x_e + J (-Omega x R_e^T Omega_d + R_e^T dOmega_d)
          + Omega x J Omega + J_r Omega x [0, 0, w_r] + k_r Omega        Eq. (21), corrected

Corrections to the print: (a) Eq. (18)/(21) write ``Omega x R_e^T Omega``; differentiating
``R_e^T Omega_d`` gives ``-Omega x R_e^T Omega_d`` in the feed-forward (``d/dt R_e^T = -S(Omega)
R_e^T + R_e^T S(Omega_d)``; checked by finite differences in the tests). (b) The printed law drops
the ``k_r Omega`` drag that Eq. (3) has; the derivation cancels it. With both, the closed loop is
exactly ``J dx_e = -k2 x_e`` (Eq. 22), which a test checks against the plant.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fc.altitude import altitude_thrust
from fc.frames import cross, mat_vec, quat_conjugate, quat_multiply, quat_to_rotation
from fc.gains import FirstOrderMode, attitude_modes, check_lyapunov, check_positive, check_sampled_data
from fc.jit import njit
from fc.vehicle import P_JR, P_JX, P_JY, P_JZ, P_KRX, P_KRY, P_KRZ, VehicleParams


@dataclass(frozen=True)
class ProposedGains:
    """The paper's gains (Section IV): k1 = k2 = k3 = k4 = 4."""

    k1: float = 4.0
    k2: float = 4.0
    k3: float = 4.0
    k4: float = 4.0
    altitude_feedforward: bool = False

    def __post_init__(self) -> None:
        check_positive(ATT_K1=self.k1, ATT_K2=self.k2, ALT_K3=self.k3, ALT_K4=self.k4)
        check_lyapunov(self.k1, self.k2)

    def as_array(self) -> np.ndarray:
        return np.array([self.k1, self.k2, self.k3, self.k4, 1.0 if self.altitude_feedforward else 0.0])


@njit
def proposed_torque(x: np.ndarray, sp: np.ndarray, w_r: float, k1: float, k2: float, vp: np.ndarray) -> np.ndarray:
    """Body torque ``M_B`` of Eq. (21), corrected, for state ``x`` and setpoint ``sp``."""
    q = x[6:10]
    omega = x[10:13]
    q_e = quat_multiply(quat_conjugate(sp[0:4]), q)
    if q_e[0] < 0.0:
        q_e = -q_e
    R_e_T = quat_to_rotation(q_e).T
    omega_d_body = mat_vec(R_e_T, sp[4:7])
    omega_e = omega - omega_d_body
    q_ve = q_e[1:4]
    x_e = omega_e + k1 * q_ve
    dq_ve = 0.5 * (q_e[0] * omega_e + cross(q_ve, omega_e))
    J = np.array([vp[P_JX], vp[P_JY], vp[P_JZ]])
    k_r = np.array([vp[P_KRX], vp[P_KRY], vp[P_KRZ]])
    feedforward = -cross(omega, omega_d_body) + mat_vec(R_e_T, sp[7:10])
    gyro = vp[P_JR] * np.array([omega[1] * w_r, -omega[0] * w_r, 0.0])  # J_r Omega x [0, 0, w_r]
    return -k1 * J * dq_ve - k2 * x_e + J * feedforward + cross(omega, J * omega) + gyro + k_r * omega


@njit(export="f8[::1](f8[:], f8[:], f8[:], f8[:], f8[:])")
def proposed_wrench(
    x: np.ndarray, sp: np.ndarray, rotor_speeds: np.ndarray, gains: np.ndarray, vp: np.ndarray
) -> np.ndarray:
    """``[T, M_B]`` of the proposed controller; ``gains = [k1, k2, k3, k4, feedforward]``."""
    w_r = rotor_speeds[0] - rotor_speeds[1] + rotor_speeds[2] - rotor_speeds[3]
    torque = proposed_torque(x, sp, w_r, gains[0], gains[1], vp)
    r33 = quat_to_rotation(x[6:10])[2, 2]
    thrust = altitude_thrust(x, sp, r33, gains[2], gains[3], gains[4] != 0.0, vp)
    out = np.empty(4)
    out[0] = thrust
    out[1:4] = torque
    return out


class ProposedController:
    """The paper's controller with its gains; ``update`` is one control tick (no I/O, no timing)."""

    name = "proposed"

    def __init__(self, vehicle: VehicleParams, gains: ProposedGains | None = None) -> None:
        self.vehicle = vehicle
        self.gains = gains or ProposedGains()
        self._vp = vehicle.as_array()
        self._gains = self.gains.as_array()

    def update(self, state: np.ndarray, setpoint: np.ndarray, rotor_speeds: np.ndarray) -> np.ndarray:
        return proposed_wrench(state, setpoint, rotor_speeds, self._gains, self._vp)

    def sampled_modes(self) -> list[FirstOrderMode]:
        """Closed-loop first-order modes: ``J dx_e = -k2 x_e`` per axis and ``m ddh = -k4 dh``."""
        modes = attitude_modes("ATT_K2", self.gains.k2, self.vehicle.inertia)
        return [*modes, FirstOrderMode("ALT_K4", self.gains.k4, "altitude", "m", self.vehicle.m)]

    def check_rate(self, rate_hz: float) -> None:
        check_sampled_data(self.sampled_modes(), rate_hz)

    @property
    def climb_time_constant(self) -> float:
        """``k4 / k3`` (s): held ``D`` metres off its target, Eq. (34) climbs at ``D / (k4 / k3)``."""
        return self.gains.k4 / self.gains.k3

    def reset(self) -> None:
        """The proposed law is memoryless."""
