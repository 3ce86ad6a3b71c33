"""The paper's proposed controller: quaternion feedback linearisation of attitude (Eq. 6-23,
with two corrections) and the linearising altitude law (Eq. 32-34, see ``fc.control.altitude``).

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

from fc.control.altitude import altitude_thrust
from fc.control.contract import TICK_SIGNATURE, ControlLaw, Gain
from fc.control.gains import (
    FirstOrderMode,
    attitude_modes,
    check_lyapunov,
    check_positive,
    rate_check,
)
from fc.kernels.jit import njit
from fc.model.frames import quat_product, rotation_entries
from fc.model.vehicle import P_JR, P_JX, P_JY, P_JZ, P_KRX, P_KRY, P_KRZ, VehicleParams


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
    t0, t1, t2 = proposed_torque_xyz(x, sp, w_r, k1, k2, k2, k2, vp)
    out = np.empty(3)
    out[0] = t0
    out[1] = t1
    out[2] = t2
    return out


@njit(inline=True)
def proposed_torque_xyz(
    x: np.ndarray, sp: np.ndarray, w_r: float, k1: float, k2x: float, k2y: float, k2z: float, vp: np.ndarray
) -> tuple[float, float, float]:
    """``proposed_torque``'s three components, allocating nothing; ``k2`` per axis (the paper's
    one k2 on every axis; ``proposed-robust`` gives each axis ``J_i`` times one rate).

    Written out in scalars: the vector form (quaternion products, R_e^T products, crosses)
    allocated some 35 small arrays a tick, 1 us of the ~1.4 us the tick took."""
    # q_e = q_d^* q (Eq. 6), the shortest way
    ew, ex, ey, ez = quat_product(sp[0], -sp[1], -sp[2], -sp[3], x[6], x[7], x[8], x[9])
    if ew < 0.0:
        ew, ex, ey, ez = -ew, -ex, -ey, -ez
    # R_e = R(q_e); R_e^T v has components R[0, i] v0 + R[1, i] v1 + R[2, i] v2
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries(ew, ex, ey, ez)
    v0, v1, v2 = sp[4], sp[5], sp[6]
    d0 = r00 * v0 + r10 * v1 + r20 * v2  # R_e^T Omega_d (Eq. 15)
    d1 = r01 * v0 + r11 * v1 + r21 * v2
    d2 = r02 * v0 + r12 * v1 + r22 * v2
    a0, a1, a2 = sp[7], sp[8], sp[9]
    f0 = r00 * a0 + r10 * a1 + r20 * a2  # R_e^T dOmega_d
    f1 = r01 * a0 + r11 * a1 + r21 * a2
    f2 = r02 * a0 + r12 * a1 + r22 * a2
    w0, w1, w2 = x[10], x[11], x[12]
    o0, o1, o2 = w0 - d0, w1 - d1, w2 - d2  # Omega_e (Eq. 15)
    xe0, xe1, xe2 = o0 + k1 * ex, o1 + k1 * ey, o2 + k1 * ez  # x_e (Eq. 16)
    dq0 = 0.5 * (ew * o0 + (ey * o2 - ez * o1))  # dq_ve (Eq. 11)
    dq1 = 0.5 * (ew * o1 + (ez * o0 - ex * o2))
    dq2 = 0.5 * (ew * o2 + (ex * o1 - ey * o0))
    jx, jy, jz = vp[P_JX], vp[P_JY], vp[P_JZ]
    ff0 = -(w1 * d2 - w2 * d1) + f0  # -Omega x R_e^T Omega_d + R_e^T dOmega_d
    ff1 = -(w2 * d0 - w0 * d2) + f1
    ff2 = -(w0 * d1 - w1 * d0) + f2
    jr = vp[P_JR]
    # Eq. (21): -k1 J dq_ve - k2 x_e + J ff + Omega x J Omega + J_r Omega x [0, 0, w_r] + k_r Omega
    t0 = -k1 * jx * dq0 - k2x * xe0 + jx * ff0 + (w1 * jz * w2 - w2 * jy * w1) + jr * w1 * w_r + vp[P_KRX] * w0
    t1 = -k1 * jy * dq1 - k2y * xe1 + jy * ff1 + (w2 * jx * w0 - w0 * jz * w2) - jr * w0 * w_r + vp[P_KRY] * w1
    t2 = -k1 * jz * dq2 - k2z * xe2 + jz * ff2 + (w0 * jy * w1 - w1 * jx * w0) + vp[P_KRZ] * w2
    return t0, t1, t2


@njit(inline=True)
def proposed_wrench_into(
    x: np.ndarray, sp: np.ndarray, rotor_speeds: np.ndarray, gains: np.ndarray, vp: np.ndarray, out: np.ndarray
) -> None:
    """``[T, M_B]`` of the proposed controller into ``out`` (4), allocating nothing;
    ``gains = [k1, k2, k3, k4, feedforward]``."""
    w_r = rotor_speeds[0] - rotor_speeds[1] + rotor_speeds[2] - rotor_speeds[3]
    out[1], out[2], out[3] = proposed_torque_xyz(x, sp, w_r, gains[0], gains[1], gains[1], gains[1], vp)
    r33 = 1.0 - 2.0 * (x[7] * x[7] + x[8] * x[8])  # R(q)[2, 2]
    out[0] = altitude_thrust(x, sp, r33, gains[2], gains[3], gains[4] != 0.0, vp)


GAINS = {
    "k1": Gain(4.0, "1/s", 1e-6, 1e6, "proposed attitude gain k1 (Eq. 16)", "ATT_K1"),
    "k2": Gain(4.0, "N m s", 1e-6, 1e6, "proposed attitude gain k2 (Eq. 21)", "ATT_K2"),
    "k3": Gain(4.0, "N/m", 1e-6, 1e6, "altitude gain k3 (Eq. 34), also Nonlinear3's", "ALT_K3"),
    "k4": Gain(4.0, "N s/m", 1e-6, 1e6, "altitude gain k4 (Eq. 34), also Nonlinear3's", "ALT_K4"),
    "altitude_feedforward": Gain(0.0, "", 0.0, 1.0, "1: add m ddh_d to Eq. (34) (0 in the paper)", "ALT_FF"),
}


@njit(export=TICK_SIGNATURE)
def proposed_tick(
    state: np.ndarray,
    setpoint: np.ndarray,
    rotor_speeds: np.ndarray,
    gains: np.ndarray,
    memory: np.ndarray,
    dt: float,
    vehicle: np.ndarray,
    out: np.ndarray,
) -> None:
    """The contract's tick (``fc.control.contract``): the law is memoryless."""
    proposed_wrench_into(state, setpoint, rotor_speeds, gains, vehicle, out)


def _gains(values: dict[str, float]) -> ProposedGains:
    return ProposedGains(values["k1"], values["k2"], values["k3"], values["k4"], bool(values["altitude_feedforward"]))


def sampled_modes(values: dict[str, float], vehicle: VehicleParams) -> list[FirstOrderMode]:
    """Closed-loop first-order modes: ``J dx_e = -k2 x_e`` per axis and ``m ddh = -k4 dh``."""
    modes = attitude_modes("ATT_K2", values["k2"], vehicle.inertia)
    return [*modes, FirstOrderMode("ALT_K4", values["k4"], "altitude", "m", vehicle.m)]


LAW = ControlLaw(
    name="proposed",
    tick=proposed_tick,
    gains=GAINS,
    source=__name__,
    prepare=lambda values, vehicle: _gains(values).as_array(),
    check_rate=rate_check(sampled_modes),
    # k4 / k3 (s): held D metres off its target, Eq. (34) climbs at D / (k4 / k3)
    climb_time_constant=lambda values: values["k4"] / values["k3"],
    builtin=True,
    doc=__doc__ or "",
)
