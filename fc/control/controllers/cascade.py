"""``cascade``: PX4's multicopter cascade, the baseline every autopilot user knows, on this vehicle.

Attitude (PX4's ``AttitudeControl::update``), with ``q_e = q^* q_d`` the error in the body frame::

    rate_sp = 2 P sign(q_e0) q_ev + R(q_e) Omega_d

Rate (PX4's ``RateControl``: P and I on the rate error, D on the measured angular acceleration,
the gyro's derivative low-passed at 30 Hz as PX4's ``IMU_DGYRO_CUTOFF``)::

    e = rate_sp - Omega,   I += e dt  (frozen while the torque would exceed the rotors' authority)
    M_B = J (P_rate e + I_rate I - D_rate dOmega_f + R(q_e) dOmega_d) + Omega x J Omega + k_r Omega

Vertical (PX4's ``PositionControl``, z up)::

    v_sp = P_z (h_d - h) + dh_d,   a_sp = P_vz (v_sp - dh) + I_vz Iz + ddh_d
    T = m (g + a_sp) / max(r33, 0.1)   (Iz frozen while T is outside [0, 4 k_f w_max^2])

PX4 learns the hover thrust twice: the velocity loop's integrator, and its hover thrust estimator
(``MPC_USE_HTE``, on by default), which here is the observer of ``fc.control.altitude``
(``vertical_disturbance``, shared with ``proposed-robust``, with its pole: 2.5 1/s). With the
integrator alone PX4's gains put a slow pole at 0.46 1/s (``s^3 + 4 s^2 + 6 s + 2``): 10 % of
thrust-coefficient error was still 3.6 mm off after 10 s.

``k_r Omega`` cancels the rotational drag of the paper's plant (Eq. 3), ``k_r,z = 0.15 N m s``,
2.5 times the yaw rate loop's own ``Jz P_rate``; PX4 leaves such drag to its integrator on
vehicles where it is small.

Gains. Attitude and vertical ones are PX4's defaults, whose units need no scaling (MC_ROLL_P =
MC_PITCH_P = 6.5, MC_YAW_P = 2.8 1/s; MPC_Z_P = 1 1/s, MPC_Z_VEL_P_ACC = 4, MPC_Z_VEL_I_ACC = 2).
PX4's rate gains act on a torque normalised to the mixer's range (1 = full authority), so here each
is scaled by the axis's authority over its inertia (``px4_scaled``): roll authority ``l k_f
w_max^2 = 1.46 N m`` over ``Jx`` is 194 1/s^2, so MC_ROLLRATE_P 0.15, I 0.2, D 0.003 become 29.2
1/s, 38.9 1/s^2 and 0.58; yaw authority ``2 k_M w_max^2`` over ``Jz`` is 234 1/s^2, so
MC_YAWRATE_P 0.2 and I 0.1 become 46.7 and 23.4.

The same law, written as a user would write a file (no edit inside the package), is
``examples/controllers/cascade.py``: the tutorial of docs/controllers.md, without the D term.
"""

from __future__ import annotations

import math

import numpy as np

from fc.control.altitude import OBSERVER_SIZE, vertical_disturbance
from fc.control.contract import TICK_SIGNATURE, ControlLaw, Gain
from fc.kernels.jit import njit
from fc.model.frames import quat_product, rotation_entries
from fc.model.vehicle import (
    P_G,
    P_JX,
    P_JY,
    P_JZ,
    P_KF,
    P_KM,
    P_KRX,
    P_KRY,
    P_KRZ,
    P_L,
    P_M,
    P_ROTOR_MAX,
    VehicleParams,
)

PX4_RATE_DEFAULTS = {"rate_p": 0.15, "rate_i": 0.2, "rate_d": 0.003, "yaw_rate_p": 0.2, "yaw_rate_i": 0.1}
"""PX4's MC_ROLLRATE_P/I/D and MC_YAWRATE_P/I, on its normalised torque."""
DGYRO_CUTOFF_HZ = 30.0

GAINS = {
    "att_p": Gain(6.5, "1/s", 0.0, 50.0, "roll and pitch attitude P (PX4 MC_ROLL_P)", "CAS_ATT_P"),
    "yaw_p": Gain(2.8, "1/s", 0.0, 50.0, "yaw attitude P (PX4 MC_YAW_P)", "CAS_YAW_P"),
    "rate_p": Gain(29.2, "1/s", 0.0, 400.0, "roll and pitch rate P (MC_ROLLRATE_P 0.15, scaled)", "CAS_RATE_P"),
    "rate_i": Gain(38.9, "1/s^2", 0.0, 1000.0, "roll and pitch rate I (MC_ROLLRATE_I 0.2, scaled)", "CAS_RATE_I"),
    "rate_d": Gain(0.58, "", 0.0, 10.0, "roll and pitch rate D (MC_ROLLRATE_D 0.003, scaled)", "CAS_RATE_D"),
    "yaw_rate_p": Gain(46.7, "1/s", 0.0, 400.0, "yaw rate P (MC_YAWRATE_P 0.2, scaled)", "CAS_YRATE_P"),
    "yaw_rate_i": Gain(23.4, "1/s^2", 0.0, 1000.0, "yaw rate I (MC_YAWRATE_I 0.1, scaled)", "CAS_YRATE_I"),
    "z_p": Gain(1.0, "1/s", 0.0, 10.0, "vertical position P (PX4 MPC_Z_P)", "CAS_Z_P"),
    "vz_p": Gain(4.0, "1/s", 0.0, 50.0, "vertical velocity P (PX4 MPC_Z_VEL_P_ACC)", "CAS_VZ_P"),
    "vz_i": Gain(2.0, "1/s^2", 0.0, 50.0, "vertical velocity I (PX4 MPC_Z_VEL_I_ACC)", "CAS_VZ_I"),
    "hte": Gain(2.5, "1/s", 0.0, 100.0, "hover-thrust estimator's pole (PX4 MPC_USE_HTE; 0: off)", "CAS_HTE"),
}
(G_ATT_P, G_YAW_P, G_RATE_P, G_RATE_I, G_RATE_D, G_YRATE_P, G_YRATE_I, G_Z_P, G_VZ_P, G_VZ_I, G_HTE) = range(11)
# memory: the three rate integrators, the vertical one, the last rates, their filtered derivative,
# started, then the hover-thrust estimator's (fc.control.altitude.vertical_disturbance)
M_I, M_IZ, M_LAST, M_DRATE, M_STARTED, M_HTE = 0, 3, 4, 7, 10, 11
MEMORY = M_HTE + OBSERVER_SIZE


def px4_scaled(vehicle: VehicleParams) -> dict[str, float]:
    """PX4's normalised rate gains as this vehicle's: times authority over inertia per axis."""
    w2 = vehicle.rotor_max**2
    roll = vehicle.l * vehicle.kf * w2 / vehicle.Jx
    yaw = 2.0 * vehicle.kM * w2 / vehicle.Jz
    d = PX4_RATE_DEFAULTS
    return {
        "rate_p": d["rate_p"] * roll,
        "rate_i": d["rate_i"] * roll,
        "rate_d": d["rate_d"] * roll,
        "yaw_rate_p": d["yaw_rate_p"] * yaw,
        "yaw_rate_i": d["yaw_rate_i"] * yaw,
    }


@njit(export=TICK_SIGNATURE)
def cascade_tick(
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
    ew, ex, ey, ez = quat_product(x[6], -x[7], -x[8], -x[9], sp[0], sp[1], sp[2], sp[3])
    s = 1.0 if ew >= 0.0 else -1.0
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries(ew, ex, ey, ez)
    o0, o1, o2 = sp[4], sp[5], sp[6]
    a0, a1, a2 = sp[7], sp[8], sp[9]
    sp0 = 2.0 * g[G_ATT_P] * s * ex + (r00 * o0 + r01 * o1 + r02 * o2)
    sp1 = 2.0 * g[G_ATT_P] * s * ey + (r10 * o0 + r11 * o1 + r12 * o2)
    sp2 = 2.0 * g[G_YAW_P] * s * ez + (r20 * o0 + r21 * o1 + r22 * o2)
    p, q, r = x[10], x[11], x[12]
    # the measured angular acceleration, low-passed (PX4's D term acts on it, not on the error)
    if memory[M_STARTED] == 0.0:
        memory[M_STARTED] = 1.0
        memory[M_LAST], memory[M_LAST + 1], memory[M_LAST + 2] = p, q, r
    beta = 1.0 - math.exp(-2.0 * math.pi * DGYRO_CUTOFF_HZ * dt)
    for i, rate in ((0, p), (1, q), (2, r)):
        memory[M_DRATE + i] += beta * ((rate - memory[M_LAST + i]) / dt - memory[M_DRATE + i])
        memory[M_LAST + i] = rate
    e0, e1, e2 = sp0 - p, sp1 - q, sp2 - r
    kp, ki, kd = g[G_RATE_P], g[G_RATE_I], g[G_RATE_D]
    acc0 = kp * e0 + ki * memory[M_I] - kd * memory[M_DRATE] + (r00 * a0 + r01 * a1 + r02 * a2)
    acc1 = kp * e1 + ki * memory[M_I + 1] - kd * memory[M_DRATE + 1] + (r10 * a0 + r11 * a1 + r12 * a2)
    acc2 = g[G_YRATE_P] * e2 + g[G_YRATE_I] * memory[M_I + 2] + (r20 * a0 + r21 * a1 + r22 * a2)
    jx, jy, jz = vp[P_JX], vp[P_JY], vp[P_JZ]
    tau_x = jx * acc0 + (q * jz * r - r * jy * q) + vp[P_KRX] * p
    tau_y = jy * acc1 + (r * jx * p - p * jz * r) + vp[P_KRY] * q
    tau_z = jz * acc2 + (p * jy * q - q * jx * p) + vp[P_KRZ] * r
    # saturation-aware anti-windup: integrate only while the rotors can give the torque asked
    w_max2 = vp[P_ROTOR_MAX] * vp[P_ROTOR_MAX]
    roll_authority = vp[P_L] * vp[P_KF] * w_max2
    if abs(tau_x) < roll_authority:
        memory[M_I] += e0 * dt
    if abs(tau_y) < roll_authority:
        memory[M_I + 1] += e1 * dt
    if abs(tau_z) < 2.0 * vp[P_KM] * w_max2:
        memory[M_I + 2] += e2 * dt
    h, dh = -x[2], -x[5]
    v_sp = g[G_Z_P] * (sp[10] - h) + sp[11]
    ev = v_sp - dh
    a_sp = g[G_VZ_P] * ev + g[G_VZ_I] * memory[M_IZ] + sp[12]
    r33_true = 1.0 - 2.0 * (x[7] * x[7] + x[8] * x[8])
    hover = 0.0
    if g[G_HTE] > 0.0:
        hover = vertical_disturbance(x, rotor_speeds, r33_true, g[G_HTE], memory, M_HTE, dt, vp)
    r33 = max(r33_true, 0.1)
    thrust = vp[P_M] * (vp[P_G] + a_sp - hover) / r33
    if 0.0 < thrust < 4.0 * vp[P_KF] * w_max2:
        memory[M_IZ] += ev * dt
    out[0] = thrust
    out[1] = tau_x
    out[2] = tau_y
    out[3] = tau_z


def check_rate(values: dict[str, float], vehicle: VehicleParams, rate_hz: float) -> None:
    """The rate loops' first-order modes ``P_rate dt`` must stay below 1 (no ringing when sampled)."""
    for name in ("rate_p", "yaw_rate_p", "vz_p"):
        if values[name] / rate_hz >= 1.0:
            raise ValueError(f"{name} = {values[name]:g} 1/s needs a control rate above {values[name]:g} Hz")


LAW = ControlLaw(
    name="cascade",
    tick=cascade_tick,
    gains=GAINS,
    memory_size=MEMORY,
    source=__name__,
    check_rate=check_rate,
    climb_time_constant=lambda values: 1.0 / max(values["z_p"], 1e-9),
    builtin=True,
    doc=__doc__ or "",
)
