"""Nonlinear1 [48]: feedback linearisation of ``y = [h, roll, pitch, yaw]`` plus LQR (Section IV-A-1).

The model it linearises has no drag and no rotor gyroscope (the authors of [48] left them out):

    ddh   = -g + (c_roll c_pitch / m) T
    ddeta = d(W^-1)/dt Omega + W^-1 J^-1 (M_B - Omega x J Omega)

so ``ddy = b + Lambda u`` with ``Lambda = blkdiag(c_r c_p / m, W^-1 J^-1)`` and
``b = [-g, d(W^-1)/dt Omega - W^-1 J^-1 (Omega x J Omega)]``; ``u = Lambda^-1 (V - b)`` with
``V_i = ddy_d,i - K_i [e_i, de_i]``. As the paper says, the altitude loop ignores the desired
altitude rate: ``de_h = dh``, not ``dh - dh_d``. ``K_i = lqr(A=[[0,1],[0,0]], B=[0,1], Q_i, R_i)``
with ``Q_i = diag(q_i, 0)``, ``R_i = 1``: one weight per loop (attitude, altitude). [48]'s own Q/R
are not available, so the two weights are fitted to the paper's Table 2 cases 1 and 3
(``gcs calibrate``); every other cell is a prediction. Singular at pitch = +-90 deg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_continuous_are

from fc.control.altitude import R33_MIN
from fc.control.contract import TICK_SIGNATURE, ControlLaw, Gain
from fc.control.controllers.euler import euler_error, euler_reference, euler_state
from fc.control.gains import FirstOrderMode, check_positive, rate_check
from fc.kernels.jit import njit
from fc.model.frames import rotation_entries
from fc.model.vehicle import P_G, P_JX, P_JY, P_JZ, P_M, VehicleParams


def lqr_double_integrator(q: float, r: float = 1.0) -> tuple[float, float]:
    """``(kp, kd)`` of the LQR for ``dd e = v`` with ``Q = diag(q, 0)``, ``R = r``."""
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    B = np.array([[0.0], [1.0]])
    P = solve_continuous_are(A, B, np.diag([q, 0.0]), np.array([[r]]))
    K = (B.T @ P) / r
    return float(K[0, 0]), float(K[0, 1])


@dataclass(frozen=True)
class Nonlinear1Gains:
    """LQR weights. Defaults: fitted by ``gcs calibrate`` (``groundstation/data/calibration.toml``)."""

    q_att: float = 0.0
    q_alt: float = 0.0

    def __post_init__(self) -> None:
        if self.q_att == 0.0 or self.q_alt == 0.0:
            from fc.control.calibration import calibrated

            object.__setattr__(self, "q_att", self.q_att or calibrated("nonlinear1", "q_att"))
            object.__setattr__(self, "q_alt", self.q_alt or calibrated("nonlinear1", "q_alt"))
        check_positive(N1_Q_ATT=self.q_att, N1_Q_ALT=self.q_alt)

    def as_array(self) -> np.ndarray:
        kp, kd = lqr_double_integrator(self.q_att)
        kp_h, kd_h = lqr_double_integrator(self.q_alt)
        return np.array([kp, kd, kp_h, kd_h])


@njit(inline=True)
def nonlinear1_wrench_given(
    x: np.ndarray, sp: np.ndarray, reference: tuple, gains: np.ndarray, vp: np.ndarray, out: np.ndarray
) -> None:
    """``[T, M_B]`` of Nonlinear1 into ``out`` (4), allocating nothing, for the setpoint's
    ``euler_reference``; ``gains = [kp_att, kd_att, kp_alt, kd_alt]``.

    ``W`` and ``d(W^-1)/dt`` (``fc.model.frames.euler_rate_matrix``,
    ``euler_rate_matrix_inverse_derivative``) and their products are written out in scalars, entry
    by entry as those matrices and ``mat_vec`` have them."""
    kp, kd, kp_h, kd_h = gains[0], gains[1], gains[2], gains[3]
    eta, deta = euler_state(x)
    eta_d, deta_d, ddeta_d = reference
    e = euler_error(eta, eta_d)
    v0 = ddeta_d[0] - kp * e[0] - kd * (deta[0] - deta_d[0])
    v1 = ddeta_d[1] - kp * e[1] - kd * (deta[1] - deta_d[1])
    v2 = ddeta_d[2] - kp * e[2] - kd * (deta[2] - deta_d[2])
    w0, w1, w2 = x[10], x[11], x[12]
    jx, jy, jz = vp[P_JX], vp[P_JY], vp[P_JZ]
    sr, cr = math.sin(eta[0]), math.cos(eta[0])
    sp_, cp = math.sin(eta[1]), math.cos(eta[1])
    droll, dpitch = deta[0], deta[1]
    # d(W^-1)/dt Omega
    tp = sp_ / cp
    sec2 = 1.0 / (cp * cp)
    m0 = 0.0 * w0 + (cr * tp * droll + sr * sec2 * dpitch) * w1 + (-sr * tp * droll + cr * sec2 * dpitch) * w2
    m1 = 0.0 * w0 + (-sr * droll) * w1 + (-cr * droll) * w2
    m2 = (
        0.0 * w0
        + ((cr * cp * droll + sr * sp_ * dpitch) * sec2) * w1
        + ((-sr * cp * droll + cr * sp_ * dpitch) * sec2) * w2
    )
    # ddeta = w_inv_dot Omega + W^-1 J^-1 (M - Omega x J Omega)  =>  M = J W (V - w_inv_dot Omega) + Omega x J Omega
    t0, t1, t2 = v0 - m0, v1 - m1, v2 - m2
    n0 = 1.0 * t0 + 0.0 * t1 + (-sp_) * t2
    n1 = 0.0 * t0 + cr * t1 + (sr * cp) * t2
    n2 = 0.0 * t0 + (-sr) * t1 + (cr * cp) * t2
    jw0, jw1, jw2 = jx * w0, jy * w1, jz * w2
    out[1] = jx * n0 + (w1 * jw2 - w2 * jw1)
    out[2] = jy * n1 + (w2 * jw0 - w0 * jw2)
    out[3] = jz * n2 + (w0 * jw1 - w1 * jw0)
    h, dh = -x[2], -x[5]
    v_h = sp[12] - kp_h * (h - sp[10]) - kd_h * dh
    r33 = max(rotation_entries(x[6], x[7], x[8], x[9])[8], R33_MIN)
    out[0] = vp[P_M] * (v_h + vp[P_G]) / r33


def _calibrated(name: str) -> float:
    from fc.control.calibration import calibrated

    return calibrated("nonlinear1", name)


GAINS = {
    "q_att": Gain(_calibrated("q_att"), "", 1e-6, 1e6, "Nonlinear1 attitude LQR weight", "N1_Q_ATT"),
    "q_alt": Gain(_calibrated("q_alt"), "", 1e-6, 1e6, "Nonlinear1 altitude LQR weight", "N1_Q_ALT"),
}


@njit(export=TICK_SIGNATURE)
def nonlinear1_tick(
    state: np.ndarray,
    setpoint: np.ndarray,
    rotor_speeds: np.ndarray,
    gains: np.ndarray,
    memory: np.ndarray,
    dt: float,
    vehicle: np.ndarray,
    out: np.ndarray,
) -> None:
    """The contract's tick (``fc.control.contract``); ``gains`` = [kp_att, kd_att, kp_alt, kd_alt],
    from the LQR weights (``_prepare``). Memoryless."""
    nonlinear1_wrench_given(state, setpoint, euler_reference(setpoint), gains, vehicle, out)


def _prepare(values: dict[str, float], vehicle: VehicleParams) -> np.ndarray:
    return Nonlinear1Gains(values["q_att"], values["q_alt"]).as_array()


def sampled_modes(values: dict[str, float], vehicle: VehicleParams) -> list[FirstOrderMode]:
    """After linearisation each loop is ``dd e = -kp e - kd de``; its fast mode has rate ~ kd."""
    g = _prepare(values, vehicle)
    return [
        FirstOrderMode("N1_KD_ATT (from N1_Q_ATT)", g[1], "attitude", "1", 1.0),
        FirstOrderMode("N1_KD_ALT (from N1_Q_ALT)", g[3], "altitude", "1", 1.0),
    ]


def _climb_time_constant(values: dict[str, float]) -> float:
    """``kd / kp`` (s) of the altitude loop ``dd e = -kp e - kd de`` (drag only slows it)."""
    kp_h, kd_h = lqr_double_integrator(values["q_alt"])
    return float(kd_h / kp_h)


LAW = ControlLaw(
    name="nonlinear1",
    tick=nonlinear1_tick,
    gains=GAINS,
    source=__name__,
    prepare=_prepare,
    check_rate=rate_check(sampled_modes),
    climb_time_constant=_climb_time_constant,
    builtin=True,
    doc=__doc__ or "",
)
