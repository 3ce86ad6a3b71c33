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
from fc.model.vehicle import P_G, P_KTZ, P_M

R33_MIN = 0.1
INVERTED_THRUST_FRACTION = 0.75
"""Collective past 90 deg of tilt, as a fraction of the hover thrust (see above)."""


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
