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
from fc.control.contract import TICK_SIGNATURE, ControlLaw, Gain
from fc.control.gains import FirstOrderMode, check_positive, rate_check
from fc.kernels.jit import njit
from fc.model.frames import quat_product, rotation_entries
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


@njit(inline=True)
def nonlinear3_wrench_into(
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
    out: np.ndarray,
) -> None:
    """``[T, M_B]`` of Nonlinear3 into ``out`` (4), allocating nothing. ``memory`` = [Qbar (4),
    previous Q_e (4), started flag], updated in place. The quaternion products, R_e^T and the cross
    are written out in scalars, in the order ``fc.model.frames`` computes them."""
    # Q_e = Q_d^* Q
    qw, qx, qy, qz = x[6], x[7], x[8], x[9]
    ew, ex, ey, ez = quat_product(sp[0], -sp[1], -sp[2], -sp[3], qw, qx, qy, qz)
    if memory[8] == 0.0:
        if ew < 0.0:
            ew, ex, ey, ez = -ew, -ex, -ey, -ez
        memory[0], memory[1], memory[2], memory[3] = ew, ex, ey, ez
        memory[8] = 1.0
    elif ew * memory[4] + ex * memory[5] + ey * memory[6] + ez * memory[7] < 0.0:
        ew, ex, ey, ez = -ew, -ex, -ey, -ez
    memory[4], memory[5], memory[6], memory[7] = ew, ex, ey, ez
    bw, bx, by, bz = memory[0], memory[1], memory[2], memory[3]
    # Q~ = Qbar^* Q_e
    _, tx, ty, tz = quat_product(bw, -bx, -by, -bz, ew, ex, ey, ez)
    # R_e^T v has components R[0, i] v0 + R[1, i] v1 + R[2, i] v2
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries(ew, ex, ey, ez)
    v0, v1, v2 = sp[4], sp[5], sp[6]
    d0 = r00 * v0 + r10 * v1 + r20 * v2  # omega_bar_d
    d1 = r01 * v0 + r11 * v1 + r21 * v2
    d2 = r02 * v0 + r12 * v1 + r22 * v2
    a0_, a1_, a2_ = sp[7], sp[8], sp[9]
    f0 = r00 * a0_ + r10 * a1_ + r20 * a2_
    f1 = r01 * a0_ + r11 * a1_ + r21 * a2_
    f2 = r02 * a0_ + r12 * a1_ + r22 * a2_
    jx, jy, jz = vp[P_JX], vp[P_JY], vp[P_JZ]
    jd0, jd1, jd2 = jx * d0, jy * d1, jz * d2
    out[1] = -a1 * ex - a2 * tx + jx * f0 + (d1 * jd2 - d2 * jd1)
    out[2] = -a1 * ey - a2 * ty + jy * f1 + (d2 * jd0 - d0 * jd2)
    out[3] = -a1 * ez - a2 * tz + jz * f2 + (d0 * jd1 - d1 * jd0)
    # dQbar = 0.5 Qbar * (0, beta), beta held over the tick: Qbar <- Qbar * exp(beta dt / 2)
    b0, b1, b2 = gamma * tx, gamma * ty, gamma * tz
    angle = math.sqrt(b0**2 + b1**2 + b2**2) * dt
    if angle > 0.0:
        s = math.sin(0.5 * angle) / (angle / dt)
        nw, nx, ny, nz = quat_product(bw, bx, by, bz, math.cos(0.5 * angle), s * b0, s * b1, s * b2)
        n = math.sqrt(nw**2 + nx**2 + ny**2 + nz**2)
        memory[0], memory[1], memory[2], memory[3] = nw / n, nx / n, ny / n, nz / n
    out[0] = altitude_thrust(x, sp, rotation_entries(qw, qx, qy, qz)[8], k3, k4, False, vp)


def _calibrated_gamma() -> float:
    from fc.control.calibration import calibrated

    return calibrated("nonlinear3", "gamma")


GAINS = {
    "a1": Gain(30.0, "N m", 1e-6, 1e6, "Nonlinear3 attitude gain a1", "N3_A1"),
    "a2": Gain(30.0, "N m", 1e-6, 1e6, "Nonlinear3 auxiliary-error gain a2", "N3_A2"),
    "gamma": Gain(_calibrated_gamma(), "1/s", 1e-6, 1e6, "Nonlinear3 auxiliary gain gamma", "N3_GAMMA"),
    "k3": Gain(4.0, "N/m", 1e-6, 1e6, "altitude gain k3 (Eq. 34), borrowed from the proposed law", "ALT_K3"),
    "k4": Gain(4.0, "N s/m", 1e-6, 1e6, "altitude gain k4 (Eq. 34), borrowed from the proposed law", "ALT_K4"),
}
MEMORY = 9
"""Qbar (4), the previous Q_e (4), and whether the law has started (Qbar(0) = Q_e(0))."""


@njit(export=TICK_SIGNATURE)
def nonlinear3_tick(
    state: np.ndarray,
    setpoint: np.ndarray,
    rotor_speeds: np.ndarray,
    gains: np.ndarray,
    memory: np.ndarray,
    dt: float,
    vehicle: np.ndarray,
    out: np.ndarray,
) -> None:
    """The contract's tick (``fc.control.contract``); ``gains`` = [a1, a2, gamma, k3, k4]."""
    g = gains
    nonlinear3_wrench_into(state, setpoint, memory, g[0], g[1], g[2], g[3], g[4], dt, vehicle, out)


def _prepare(values: dict[str, float], vehicle: VehicleParams) -> np.ndarray:
    g = Nonlinear3Gains(values["a1"], values["a2"], values["gamma"], values["k3"], values["k4"])
    return np.array([g.a1, g.a2, g.gamma, g.k3, g.k4])


def sampled_modes(values: dict[str, float], vehicle: VehicleParams) -> list[FirstOrderMode]:
    """The auxiliary filter ``dq~ ~ -(gamma/2) q~`` and the borrowed altitude loop. The stiff
    attitude loop has no first-order mode; the rate study (`gcs paper`) shows where it fails."""
    return [
        FirstOrderMode("N3_GAMMA", values["gamma"], "auxiliary filter", "2", 2.0),
        FirstOrderMode("ALT_K4", values["k4"], "altitude", "m", vehicle.m),
    ]


LAW = ControlLaw(
    name="nonlinear3",
    tick=nonlinear3_tick,
    gains=GAINS,
    memory_size=MEMORY,
    source=__name__,
    prepare=_prepare,
    check_rate=rate_check(sampled_modes),
    # k4 / k3 (s), of the borrowed altitude law (Eq. 34)
    climb_time_constant=lambda values: values["k4"] / values["k3"],
    builtin=True,
    doc=__doc__ or "",
)
