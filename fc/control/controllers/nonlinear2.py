"""Nonlinear2 [44]: backstepping on Euler angles, with the paper's printed gains (Section IV-A-2).

Errors: ``e1 = roll - roll_d``, ``e2 = droll - droll_d + c1 e1``; likewise ``e3, e4`` (pitch),
``e5, e6`` (yaw), ``e7, e8`` (altitude, up). No drag compensation (the paper blames its altitude
errors on that). The paper's printed torque rows are not what backstepping derives, and the two
readings fly very differently (PAPER_NOTES section 4), so both are here:

- ``nonlinear2`` (as printed, what the paper most likely ran)::

      M_x = (J_x/l)(-a1 dpitch dyaw + (J_r/J_x) dpitch w_r) + (c1^2 - 1) e1 - (c1 + c2) e2
      M_y = (J_y/l)(-a2 droll dyaw - (J_r/J_y) droll w_r) + (c3^2 - 1) e3 - (c3 + c4) e4
      M_z = (J_x/l)(-((J_y - J_z)/J_x) droll dpitch) + (c5^2 - 1) e5 - (c5 + c6) e6
      T   = m (g + (c7^2 - 1) e7 - (c7 + c8) e8) / (c_roll c_pitch)

  The error terms stand outside the ``J/l`` bracket, so they are not scaled by inertia.

- ``nonlinear2-derived`` (what the derivation gives)::

      M_x = J_x (dd roll_d + (c1^2 - 1) e1 - (c1 + c2) e2 - a1 dpitch dyaw + (J_r/J_x) dpitch w_r)
      M_y = J_y (dd pitch_d + (c3^2 - 1) e3 - (c3 + c4) e4 - a2 droll dyaw - (J_r/J_y) droll w_r)
      M_z = J_z (dd yaw_d + (c5^2 - 1) e5 - (c5 + c6) e6 - a3 droll dpitch)
      T   = m (g + dd h_d + (c7^2 - 1) e7 - (c7 + c8) e8) / (c_roll c_pitch)

with ``a1 = (J_y - J_z)/J_x``, ``a2 = (J_z - J_x)/J_y``, ``a3 = (J_x - J_y)/J_z``. Either way the
error dynamics are ``de1 = -c1 e1 + e2, de2 = -e1 - c2 e2`` for the modelled plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fc.control.altitude import R33_MIN
from fc.control.contract import TICK_SIGNATURE, ControlLaw, Gain
from fc.control.controllers.euler import euler_error, euler_reference, euler_state
from fc.control.gains import FirstOrderMode, check_positive, check_sampled_data
from fc.kernels.jit import njit
from fc.model.vehicle import P_G, P_JR, P_JX, P_JY, P_JZ, P_L, P_M, VehicleParams


@dataclass(frozen=True)
class Nonlinear2Gains:
    """The paper's printed gains: c1..c4 = 2.5, c5 = c6 = 2, c7 = 2.2, c8 = 0.5."""

    c1: float = 2.5
    c2: float = 2.5
    c3: float = 2.5
    c4: float = 2.5
    c5: float = 2.0
    c6: float = 2.0
    c7: float = 2.2
    c8: float = 0.5

    def __post_init__(self) -> None:
        check_positive(**{f"N2_C{i}": getattr(self, f"c{i}") for i in range(1, 9)})

    def as_array(self) -> np.ndarray:
        return np.array([self.c1, self.c2, self.c3, self.c4, self.c5, self.c6, self.c7, self.c8])


@njit(inline=True)
def nonlinear2_wrench_given(
    x: np.ndarray,
    sp: np.ndarray,
    reference: tuple,
    rotor_speeds: np.ndarray,
    c: np.ndarray,
    derived: bool,
    vp: np.ndarray,
    out: np.ndarray,
) -> None:
    """``[T, M_B]`` of Nonlinear2 into ``out`` (4), as printed or (``derived``) as derived, for the
    setpoint's ``euler_reference``, allocating nothing."""
    eta, deta = euler_state(x)
    eta_d, deta_d, ddeta_d = reference
    e_att = euler_error(eta, eta_d)
    e1, e3, e5 = e_att[0], e_att[1], e_att[2]
    e2 = deta[0] - deta_d[0] + c[0] * e1
    e4 = deta[1] - deta_d[1] + c[2] * e3
    e6 = deta[2] - deta_d[2] + c[4] * e5
    e7 = -x[2] - sp[10]
    e8 = -x[5] - sp[11] + c[6] * e7
    dr, dp, dy = deta[0], deta[1], deta[2]
    jx, jy, jz, jr, arm = vp[P_JX], vp[P_JY], vp[P_JZ], vp[P_JR], vp[P_L]
    w_r = rotor_speeds[0] - rotor_speeds[1] + rotor_speeds[2] - rotor_speeds[3]
    a1 = (jy - jz) / jx
    a2 = (jz - jx) / jy
    err_x = (c[0] ** 2 - 1.0) * e1 - (c[0] + c[1]) * e2
    err_y = (c[2] ** 2 - 1.0) * e3 - (c[2] + c[3]) * e4
    err_z = (c[4] ** 2 - 1.0) * e5 - (c[4] + c[5]) * e6
    err_h = (c[6] ** 2 - 1.0) * e7 - (c[6] + c[7]) * e8
    if derived:
        a3 = (jx - jy) / jz
        out[1] = jx * (ddeta_d[0] + err_x - a1 * dp * dy + (jr / jx) * dp * w_r)
        out[2] = jy * (ddeta_d[1] + err_y - a2 * dr * dy - (jr / jy) * dr * w_r)
        out[3] = jz * (ddeta_d[2] + err_z - a3 * dr * dp)
        ddh_d = sp[12]
    else:
        out[1] = (jx / arm) * (-a1 * dp * dy + (jr / jx) * dp * w_r) + err_x
        out[2] = (jy / arm) * (-a2 * dr * dy - (jr / jy) * dr * w_r) + err_y
        out[3] = (jx / arm) * (-((jy - jz) / jx) * dr * dp) + err_z
        ddh_d = 0.0
    tilt = max(math.cos(eta[0]) * math.cos(eta[1]), R33_MIN)
    out[0] = vp[P_M] * (vp[P_G] + ddh_d + err_h) / tilt


GAINS = {
    f"c{i}": Gain(d, "1/s", 1e-6, 1e6, f"Nonlinear2 backstepping gain c{i}", f"N2_C{i}")
    for i, d in enumerate((2.5, 2.5, 2.5, 2.5, 2.0, 2.0, 2.2, 0.5), start=1)
}


@njit(export=TICK_SIGNATURE)
def nonlinear2_tick(
    state: np.ndarray,
    setpoint: np.ndarray,
    rotor_speeds: np.ndarray,
    gains: np.ndarray,
    memory: np.ndarray,
    dt: float,
    vehicle: np.ndarray,
    out: np.ndarray,
) -> None:
    """The contract's tick (``fc.control.contract``) of the printed law. Memoryless."""
    nonlinear2_wrench_given(state, setpoint, euler_reference(setpoint), rotor_speeds, gains, False, vehicle, out)


@njit(export=TICK_SIGNATURE)
def nonlinear2_derived_tick(
    state: np.ndarray,
    setpoint: np.ndarray,
    rotor_speeds: np.ndarray,
    gains: np.ndarray,
    memory: np.ndarray,
    dt: float,
    vehicle: np.ndarray,
    out: np.ndarray,
) -> None:
    """The contract's tick of the law as derived (J scaling the error terms). Memoryless."""
    nonlinear2_wrench_given(state, setpoint, euler_reference(setpoint), rotor_speeds, gains, True, vehicle, out)


def _prepare(values: dict[str, float], vehicle: VehicleParams) -> np.ndarray:
    return Nonlinear2Gains(*(values[f"c{i}"] for i in range(1, 9))).as_array()


def sampled_modes(values: dict[str, float], vehicle: VehicleParams, derived: bool) -> list[FirstOrderMode]:
    """The fast mode of each loop: rate ``(c_a + c_b)`` scaled by ``1/J`` when printed (the error
    terms are torques), unscaled when derived; altitude ``(c7 + c8)``."""
    c = values
    pairs = (
        ("N2_C1+N2_C2", c["c1"] + c["c2"], "roll", "Jx", vehicle.Jx),
        ("N2_C3+N2_C4", c["c3"] + c["c4"], "pitch", "Jy", vehicle.Jy),
        ("N2_C5+N2_C6", c["c5"] + c["c6"], "yaw", "Jz", vehicle.Jz),
    )
    modes = [FirstOrderMode(n, k, axis, ("1" if derived else jn), 1.0 if derived else j) for n, k, axis, jn, j in pairs]
    return [*modes, FirstOrderMode("N2_C7+N2_C8", c["c7"] + c["c8"], "altitude", "1", 1.0)]


def _climb_time_constant(values: dict[str, float]) -> float:
    """``(c7 + c8) / (1 + c7 c8)`` (s): the altitude errors obey ``dd e7 = -(1 + c7 c8) e7 - (c7 + c8) de7``."""
    c7, c8 = values["c7"], values["c8"]
    return (c7 + c8) / (1.0 + c7 * c8)


def _law(derived: bool) -> ControlLaw:
    return ControlLaw(
        name="nonlinear2-derived" if derived else "nonlinear2",
        tick=nonlinear2_derived_tick if derived else nonlinear2_tick,
        gains=GAINS,
        source=__name__,
        prepare=_prepare,
        check_rate=lambda values, vehicle, rate_hz: check_sampled_data(
            sampled_modes(values, vehicle, derived), rate_hz
        ),
        climb_time_constant=_climb_time_constant,
        builtin=True,
        doc=__doc__ or "",
    )


LAW = _law(derived=False)
LAW_DERIVED = _law(derived=True)
