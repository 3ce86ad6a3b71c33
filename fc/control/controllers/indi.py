"""``indi``: incremental nonlinear dynamic inversion of attitude and of the vertical axis.

Smeur, Chu and de Croon, "Adaptive Incremental Nonlinear Dynamic Inversion for Attitude Control of
Micro Air Vehicles", JGCD 39(3), 2016 (the open implementations: Paparazzi's
``stabilization_indi``, TU Delft's ``indiflight``). docs/findings.md ("Robust laws") derives it.

Where the paper's law inverts a model of the whole vehicle (Eq. 21: inertia, gyroscopic and drag
terms), INDI inverts only the control effectiveness and measures the rest. For the rates,
``dOmega = J^-1 tau + f(Omega, ...)``: one tick later the torque changes by ``Delta tau`` and the
angular acceleration by ``J^-1 Delta tau``, whatever ``f`` is. So

    tau = tau_f + J (nu - dOmega_f) + [f(Omega) - f(Omega_f)]

where ``dOmega_f`` is the gyro's derivative through a second-order low-pass ``H(s) = w^2 / (s^2 +
2 zeta w s + w^2)``, and ``tau_f`` is the torque of the rotors through the *same* filter: the
synchronisation that makes the increment exact. The rotors are not measured here: their speeds
are the ones fc commanded (``rotor_speeds``), passed through the law's actuator model, a first-order
lag ``act_tau`` (Smeur et al.'s ``A(z)``). With the model right and the filters alike, the loop from
the commanded angular acceleration ``nu`` to ``dOmega`` is the actuator alone, and an error in
inertia, thrust coefficient or arm only scales the increment: at low frequency it is exact, so
it leaves no steady error. The bracket is this vehicle's addition: ``f(Omega) = k_r Omega + Omega
x J Omega``, the model's rate-dependent torque, changed since the filtered rate ``Omega_f`` that
the increment starts from. The filter's lag (about ``2 zeta / w + act_tau = 42 ms``) would leave
it uncancelled, and this plant's rotational drag is large (``k_r / J = 13 1/s`` in roll): without
it a commanded angular acceleration reached the body at 64 % while the rate grew.

``nu`` comes from a PD law on the quaternion error in the body frame (``q_e = q^* q_d``, as PX4's
``AttitudeControl``), with the target's rates and angular acceleration fed forward::

    nu = 2 K_p sign(q_e0) q_ev + K_d (R(q_e) Omega_d - Omega) + R(q_e) dOmega_d

The vertical axis is incremental too: ``ddh = (r33 T - m g - k_t,z dh) / m``, so

    T = T_f + m (nu_z - ddh_f) / r33,   nu_z = K_pz (h_d - h) + K_dz (dh_d - dh) + ddh_d

with ``ddh_f`` the climb rate's filtered derivative and ``T_f`` the rotors' filtered thrust. The
hover thrust is measured, not modelled: a thrust-coefficient or mass error leaves no steady
altitude offset (``tests/test_robust_laws.py`` holds it under 2 mm after 10 s).

Gains: the outer loops are double integrators closed by PD: ``K_p = w_n^2``, ``K_d = 2 w_n``
(critically damped). Roll and pitch ``w_n = 8 1/s`` settle a 45 deg step into its 2 % band in
about 5.8 / 8 = 0.73 s; yaw 4 1/s; altitude 2.5 1/s (2.3 s). Their margins with the delay budget
(``fc.control.margins``): 53 deg and 55 ms in roll, far above the budget's 45 deg and 6 ms. The
filter is Smeur et al.'s (50 rad/s, zeta 0.55). The actuator model is the ``realistic`` profile's
20 ms motor lag (fc's default plant); the robustness study draws 0 to 15 ms.
"""

from __future__ import annotations

import math

import numpy as np

from fc.control.altitude import R33_MIN
from fc.control.contract import TICK_SIGNATURE, ControlLaw, Gain
from fc.kernels.jit import njit
from fc.model.allocation import rotor_wrench_of
from fc.model.frames import quat_product, rotation_entries
from fc.model.vehicle import P_JX, P_JY, P_JZ, P_KRX, P_KRY, P_KRZ, P_M, VehicleParams

GAINS = {
    "att_p": Gain(64.0, "1/s^2", 0.0, 1e4, "roll and pitch attitude gain K_p (w_n^2)", "INDI_ATT_P"),
    "att_d": Gain(16.0, "1/s", 0.0, 1e3, "roll and pitch rate gain K_d (2 w_n)", "INDI_ATT_D"),
    "yaw_p": Gain(16.0, "1/s^2", 0.0, 1e4, "yaw attitude gain", "INDI_YAW_P"),
    "yaw_d": Gain(8.0, "1/s", 0.0, 1e3, "yaw rate gain", "INDI_YAW_D"),
    "z_p": Gain(6.25, "1/s^2", 0.0, 1e3, "altitude gain K_pz", "INDI_Z_P"),
    "z_d": Gain(5.0, "1/s", 0.0, 1e3, "climb-rate gain K_dz", "INDI_Z_D"),
    "filter": Gain(50.0, "rad/s", 1.0, 1e4, "synchronisation filter's natural frequency", "INDI_FILT_W"),
    "zeta": Gain(0.55, "", 0.1, 2.0, "synchronisation filter's damping", "INDI_FILT_Z"),
    "act_tau": Gain(0.02, "s", 0.0, 1.0, "actuator model: the rotors' first-order lag", "INDI_ACT_TAU"),
}
G_ATT_P, G_ATT_D, G_YAW_P, G_YAW_D, G_Z_P, G_Z_D, G_FILTER, G_ZETA, G_ACT_TAU = range(9)

# memory: started, the modelled rotor speeds, then the filter's outputs y and their rates dy for
# the signals [p, q, r, dh, tau_x, tau_y, tau_z, T]
M_STARTED, M_ROTORS, M_Y, M_DY = 0, 1, 5, 13
SIGNALS = 8
MEMORY = M_DY + SIGNALS


@njit(inline=True)
def _filter(memory: np.ndarray, i: int, u: float, w: float, zeta: float, dt: float) -> None:
    """Signal ``i`` one tick through ``H(s)`` (semi-implicit Euler: both paths see the same
    discrete filter, which is what the synchronisation needs)."""
    dy = memory[M_DY + i] + dt * (w * w * (u - memory[M_Y + i]) - 2.0 * zeta * w * memory[M_DY + i])
    memory[M_DY + i] = dy
    memory[M_Y + i] += dt * dy


@njit(export=TICK_SIGNATURE)
def indi_tick(
    state: np.ndarray,
    setpoint: np.ndarray,
    rotor_speeds: np.ndarray,
    gains: np.ndarray,
    memory: np.ndarray,
    dt: float,
    vehicle: np.ndarray,
    out: np.ndarray,
) -> None:
    """The contract's tick (``fc.control.contract``); the gains in ``GAINS``'s order."""
    x, sp, vp, g = state, setpoint, vehicle, gains
    tau = g[G_ACT_TAU]
    alpha = 1.0 - math.exp(-dt / tau) if tau > 0.0 else 1.0
    started = memory[M_STARTED] != 0.0
    for i in range(4):
        if started:
            memory[M_ROTORS + i] += alpha * (rotor_speeds[i] - memory[M_ROTORS + i])
        else:
            memory[M_ROTORS + i] = rotor_speeds[i]
    thrust, tx, ty, tz, _ = rotor_wrench_of(
        memory[M_ROTORS], memory[M_ROTORS + 1], memory[M_ROTORS + 2], memory[M_ROTORS + 3], vp
    )
    p, q, r, dh = x[10], x[11], x[12], -x[5]
    signals = (p, q, r, dh, tx, ty, tz, thrust)
    w, zeta = g[G_FILTER], g[G_ZETA]
    for i in range(SIGNALS):
        if started:
            _filter(memory, i, signals[i], w, zeta, dt)
        else:  # bumpless: the filters start where the vehicle is, at rest
            memory[M_Y + i] = signals[i]
            memory[M_DY + i] = 0.0
    memory[M_STARTED] = 1.0
    # the commanded angular acceleration: PD on the body-frame quaternion error
    ew, ex, ey, ez = quat_product(x[6], -x[7], -x[8], -x[9], sp[0], sp[1], sp[2], sp[3])
    s = 1.0 if ew >= 0.0 else -1.0
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries(ew, ex, ey, ez)
    o0, o1, o2 = sp[4], sp[5], sp[6]
    a0, a1, a2 = sp[7], sp[8], sp[9]
    kp, kd, kp_yaw, kd_yaw = g[G_ATT_P], g[G_ATT_D], g[G_YAW_P], g[G_YAW_D]
    nu0 = 2.0 * kp * s * ex + kd * (r00 * o0 + r01 * o1 + r02 * o2 - p) + (r00 * a0 + r01 * a1 + r02 * a2)
    nu1 = 2.0 * kp * s * ey + kd * (r10 * o0 + r11 * o1 + r12 * o2 - q) + (r10 * a0 + r11 * a1 + r12 * a2)
    nu2 = 2.0 * kp_yaw * s * ez + kd_yaw * (r20 * o0 + r21 * o1 + r22 * o2 - r) + (r20 * a0 + r21 * a1 + r22 * a2)
    # the model's rate-dependent torque (Eq. 3's drag and Omega x J Omega) changed since the
    # filtered sample the increment starts from: the filter's lag would leave it uncancelled
    jx, jy, jz = vp[P_JX], vp[P_JY], vp[P_JZ]
    f0, f1, f2 = memory[M_Y], memory[M_Y + 1], memory[M_Y + 2]
    c0 = vp[P_KRX] * (p - f0) + (q * jz * r - r * jy * q) - (f1 * jz * f2 - f2 * jy * f1)
    c1 = vp[P_KRY] * (q - f1) + (r * jx * p - p * jz * r) - (f2 * jx * f0 - f0 * jz * f2)
    c2 = vp[P_KRZ] * (r - f2) + (p * jy * q - q * jx * p) - (f0 * jy * f1 - f1 * jx * f0)
    out[1] = memory[M_Y + 4] + jx * (nu0 - memory[M_DY + 0]) + c0
    out[2] = memory[M_Y + 5] + jy * (nu1 - memory[M_DY + 1]) + c1
    out[3] = memory[M_Y + 6] + jz * (nu2 - memory[M_DY + 2]) + c2
    nu_z = g[G_Z_P] * (sp[10] + x[2]) + g[G_Z_D] * (sp[11] - dh) + sp[12]
    r33 = 1.0 - 2.0 * (x[7] * x[7] + x[8] * x[8])
    out[0] = memory[M_Y + 7] + vp[P_M] * (nu_z - memory[M_DY + 3]) / max(r33, R33_MIN)


def check_rate(values: dict[str, float], vehicle: VehicleParams, rate_hz: float) -> None:
    """The filter's ``w dt`` must stay small for its discrete form to be the filter it is meant
    to be (semi-implicit Euler rings past about 1); the PD loops' ``K_d dt`` likewise."""
    dt = 1.0 / rate_hz
    for name, gain in (("filter", values["filter"]), ("att_d", values["att_d"]), ("z_d", values["z_d"])):
        if gain * dt > 0.5:
            raise ValueError(f"{name} = {gain:g} needs a control rate above {2.0 * gain:g} Hz (at most 0.5 per tick)")


LAW = ControlLaw(
    name="indi",
    tick=indi_tick,
    gains=GAINS,
    memory_size=MEMORY,
    source=__name__,
    check_rate=check_rate,
    # held D metres off its target, the PD altitude loop settles to climbing at D K_pz / K_dz
    climb_time_constant=lambda values: values["z_d"] / max(values["z_p"], 1e-9),
    builtin=True,
    doc=__doc__ or "",
)
