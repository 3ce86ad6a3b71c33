"""``proposed-robust``: the paper's quaternion law with its two faults mended (docs/findings.md,
"Robust laws"; the faults: docs/robustness-discussion.md).

1. **Gains from a delay budget.** The paper's inner loop ``J dx_e = -k2 x_e`` (Eq. 22) has one k2
   for every axis: a rate ``k2 / J`` of 533 1/s in roll and 3,077 1/s in yaw, with no phase margin
   for 0.5 ms of actuator delay. Here each axis gets ``k2_i = J_i inner``, one rate for all three,
   and the rate is derived (``fc.control.margins``): per axis the loop broken at the actuator is

       L(s) = ((inner + k1/2) s + inner k1/2) / s^2 * e^{-s D} / (1 + tau s)

   (the torque of Eq. 21 is ``-(k2 + k1 J/2) Omega - (k1 k2/2) int Omega`` on ``J s Omega``, with
   ``dq_ve = Omega_e / 2``). ``k1 = 10`` puts the outer pole at ``k1/2 = 5 1/s``: a 45 deg step
   settles into its 2 % band in about ``ln(50) / 5 = 0.78 s``. ``inner`` is the largest rate whose
   loop keeps 45 deg of phase margin and twice the study's largest delay (2 x 3 ms) of delay margin
   with 20 ms of motor lag and fc's 250 Hz sampling (6 ms): 23.3 1/s (``largest_inner_bandwidth``),
   taken as 23.
2. **Integral action on altitude, as a hover-thrust estimate.** Eq. (34) holds ``m ddh = v`` only
   if the model's weight-to-thrust ratio is the truth's: 1 % of error is 1.6 cm of offset. A
   disturbance observer in the manner of PX4's hover thrust estimator learns the vertical
   acceleration the model misses, from the thrust the rotors were commanded and the climb rate:

       v^ <- v^ + dt ((r33 T_{k-1} - m g - k_t,z dh) / m + d^)        (predict)
       v^ <- v^ + dt l1 (dh - v^),   d^ <- d^ + dt l2 (dh - v^)       (correct)
       T  = (m g + v + k_t,z dh - m d^) / r33                          Eq. (33-34) less m d^

   with ``l1 = 2 p``, ``l2 = p^2`` (a double pole at ``p``), ``p = sqrt(k3 / m) = 2.5 1/s``: as
   fast as the altitude loop it serves (its margins: ``fc.control.margins``). The observer sees
   the thrust that was flown (``rotor_speeds``, after the mixer), and ``d^`` is frozen while a
   rotor sits at a limit (anti-windup). It starts at ``v^ = dh``, ``d^ = 0``: the nominal law's
   first tick, so the start is bumpless and on the nominal model ``d^`` stays at rounding level
   (the law flies the paper's altitude response, 3.35 s for the 1 m step).
"""

from __future__ import annotations

import math

import numpy as np

from fc.control.altitude import OBSERVER_SIZE, R33_MIN, altitude_thrust, vertical_disturbance
from fc.control.contract import TICK_SIGNATURE, ControlLaw, Gain
from fc.control.controllers.proposed import proposed_torque_xyz
from fc.control.gains import FirstOrderMode, check_lyapunov, rate_check
from fc.kernels.jit import njit
from fc.model.vehicle import P_JX, P_JY, P_JZ, P_M, VehicleParams

GAINS = {
    "k1": Gain(10.0, "1/s", 1e-3, 1e3, "outer attitude rate (Eq. 16): the outer pole is k1/2", "PR_K1"),
    "inner": Gain(23.0, "1/s", 1e-3, 1e4, "inner attitude rate k2_i / J_i, every axis (Eq. 22)", "PR_INNER"),
    "k3": Gain(4.0, "N/m", 1e-6, 1e6, "altitude gain k3 (Eq. 34)", "PR_K3"),
    "k4": Gain(4.0, "N s/m", 1e-6, 1e6, "altitude gain k4 (Eq. 34)", "PR_K4"),
    "observer": Gain(2.5, "1/s", 0.0, 100.0, "hover-thrust observer's double pole (0: off)", "PR_OBS"),
}
MEMORY = OBSERVER_SIZE
"""The hover-thrust observer's: whether it has started, its climb rate v^ and d^ (m/s^2)."""
M_D = 2


@njit(export=TICK_SIGNATURE)
def proposed_robust_tick(
    state: np.ndarray,
    setpoint: np.ndarray,
    rotor_speeds: np.ndarray,
    gains: np.ndarray,
    memory: np.ndarray,
    dt: float,
    vehicle: np.ndarray,
    out: np.ndarray,
) -> None:
    """The contract's tick (``fc.control.contract``); ``gains = [k1, inner, k3, k4, observer]``."""
    x, vp = state, vehicle
    w_r = rotor_speeds[0] - rotor_speeds[1] + rotor_speeds[2] - rotor_speeds[3]
    inner = gains[1]
    out[1], out[2], out[3] = proposed_torque_xyz(
        x, setpoint, w_r, gains[0], inner * vp[P_JX], inner * vp[P_JY], inner * vp[P_JZ], vp
    )
    r33 = 1.0 - 2.0 * (x[7] * x[7] + x[8] * x[8])
    thrust = altitude_thrust(x, setpoint, r33, gains[2], gains[3], False, vp)
    if gains[4] > 0.0:
        d = vertical_disturbance(x, rotor_speeds, r33, gains[4], memory, 0, dt, vp)
        if r33 >= R33_MIN:
            thrust -= vp[P_M] * d / r33
    out[0] = thrust


def _prepare(values: dict[str, float], vehicle: VehicleParams) -> np.ndarray:
    k2_min = values["inner"] * min(vehicle.Jx, vehicle.Jy, vehicle.Jz)
    check_lyapunov(values["k1"], k2_min, ("PR_K1", "PR_INNER * J"))
    return np.array([values["k1"], values["inner"], values["k3"], values["k4"], values["observer"]])


def sampled_modes(values: dict[str, float], vehicle: VehicleParams) -> list[FirstOrderMode]:
    """The inner loop ``dx_e = -inner x_e``, the altitude loop and the observer, each sampled."""
    return [
        FirstOrderMode("PR_INNER", values["inner"], "every attitude axis", "1", 1.0),
        FirstOrderMode("PR_K4", values["k4"], "altitude", "m", vehicle.m),
        FirstOrderMode("PR_OBS", 2.0 * values["observer"], "altitude observer", "1", 1.0),
    ]


def default_observer_pole(vehicle: VehicleParams, k3: float = 4.0) -> float:
    """``sqrt(k3 / m)``: the altitude loop's natural rate, which the observer's pole matches."""
    return math.sqrt(k3 / vehicle.m)


LAW = ControlLaw(
    name="proposed-robust",
    tick=proposed_robust_tick,
    gains=GAINS,
    memory_size=MEMORY,
    source=__name__,
    prepare=_prepare,
    check_rate=rate_check(sampled_modes),
    climb_time_constant=lambda values: values["k4"] / values["k3"],
    builtin=True,
    doc=__doc__ or "",
)
