"""The altitude law of the paper (Eq. 32-34, corrected), shared by every quaternion controller.

z-up altitude dynamics: ``m ddh = -m g + r33 T - k_t,z dh`` (Eq. 32). The linearising thrust

    T = (m g + v + k_t,z dh) / r33,    v = -k3 (h - h_d) - k4 (dh - dh_d)      (Eq. 33-34)

gives ``m ddh = v``. The printed final form has ``- k_t z''``; the derivation gives ``+ k_t z'``.
The paper has no ``m ddh_d`` feed-forward (that is why its parabolic altitude IAE is not zero);
``feedforward=True`` adds it, off for the reproduction.

``r33 = R(q)[2, 2]`` is the cosine of the tilt. Near 90 deg of tilt the rotors push sideways and
altitude cannot be held; past 90 deg they push down. Dividing by a floored ``r33`` there drives
the rotors to their limit toward the ground (a 360 deg flip in 1.2 s lost 12 m). So past
``R33_MIN`` (a tilt of about 84 deg) the thrust fades linearly to a fixed collective, reached at
90 deg and held while inverted: ``INVERTED_THRUST_FRACTION`` of the hover thrust, the collective
the rotors need to keep pitching the vehicle through the flip (the rotational drag alone takes
0.5 N m at 5 rad/s). A sweep of the fraction on that flip (docs/findings.md) loses 21 m at 0.25
(too little authority: the flip stalls inverted), 8 m at 0.5, 5.1 m at 0.75 and 5.7 m at 1.0
(more push toward the ground).
"""

import numpy as np

from fc.kernels.jit import njit
from fc.model.vehicle import P_G, P_KF, P_KTZ, P_M, P_ROTOR_MAX

R33_MIN = 0.1
INVERTED_THRUST_FRACTION = 0.75
"""Collective past 90 deg of tilt, as a fraction of the hover thrust (see above)."""
OBSERVER_SIZE = 3


@njit(inline=True)
def altitude_thrust(
    x: np.ndarray, sp: np.ndarray, r33: float, k3: float, k4: float, feedforward: bool, vp: np.ndarray
) -> float:
    """Collective thrust (N) of Eq. (33-34) for state ``x`` and setpoint ``sp`` (fc.model.signals layouts),
    faded to the inverted collective past ``R33_MIN``."""
    h = -x[2]
    dh = -x[5]
    v = -k3 * (h - sp[10]) - k4 * (dh - sp[11])
    if feedforward:
        v += vp[P_M] * sp[12]
    thrust = (vp[P_M] * vp[P_G] + v + vp[P_KTZ] * dh) / max(r33, R33_MIN)
    if r33 >= R33_MIN:
        return thrust
    # past ~84 deg: fade to the attitude-authority collective, reached at 90 deg and held inverted
    authority = INVERTED_THRUST_FRACTION * vp[P_M] * vp[P_G]
    return authority + (thrust - authority) * max(r33, 0.0) / R33_MIN


@njit(inline=True)
def vertical_disturbance(
    x: np.ndarray,
    rotor_speeds: np.ndarray,
    r33: float,
    pole: float,
    memory: np.ndarray,
    base: int,
    dt: float,
    vp: np.ndarray,
) -> float:
    """A hover-thrust observer (``proposed-robust``'s and ``cascade``'s): the vertical acceleration
    ``d^`` (m/s^2) the model misses, after this tick's climb rate, in ``memory[base:base + 3]``
    (started, v^, d^). From the thrust the rotors were commanded (``rotor_speeds``, after the
    mixer) and the climb rate, with a double pole at ``pole``:

        v^ <- v^ + dt ((r33 T_{k-1} - m g - k_t,z dh) / m + d^)        (predict)
        v^ <- v^ + dt 2 pole (dh - v^),   d^ <- d^ + dt pole^2 (dh - v^)   (correct)

    ``d^`` is frozen while a rotor sits at a limit (anti-windup), and starts at 0 with ``v^ = dh``."""
    dh = -x[5]
    if memory[base] == 0.0:
        memory[base] = 1.0
        memory[base + 1] = dh
        memory[base + 2] = 0.0
        return 0.0
    w0, w1, w2, w3 = rotor_speeds[0], rotor_speeds[1], rotor_speeds[2], rotor_speeds[3]
    thrust = vp[P_KF] * (w0 * w0 + w1 * w1 + w2 * w2 + w3 * w3)
    m = vp[P_M]
    memory[base + 1] += dt * ((r33 * thrust - m * vp[P_G] - vp[P_KTZ] * dh) / m + memory[base + 2])
    e = dh - memory[base + 1]
    memory[base + 1] += dt * 2.0 * pole * e
    w_max = vp[P_ROTOR_MAX]
    saturated = False
    for i in range(4):
        if rotor_speeds[i] <= 1e-9 or rotor_speeds[i] >= w_max * (1.0 - 1e-9):
            saturated = True
    if not saturated:
        memory[base + 2] += dt * pole * pole * e
    return memory[base + 2]
