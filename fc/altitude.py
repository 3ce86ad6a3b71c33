"""The altitude law of the paper (Eq. 32-34, corrected), shared by every quaternion controller.

z-up altitude dynamics: ``m ddh = -m g + r33 T - k_t,z dh`` (Eq. 32). The linearising thrust

    T = (m g + v + k_t,z dh) / r33,    v = -k3 (h - h_d) - k4 (dh - dh_d)      (Eq. 33-34)

gives ``m ddh = v``. The printed final form has ``- k_t z''``; the derivation gives ``+ k_t z'``.
The paper has no ``m ddh_d`` feed-forward (that is why its parabolic altitude IAE is not zero);
``feedforward=True`` adds it, off for the reproduction.

``r33 = R(q)[2, 2]`` is the cosine of the tilt. Near 90 deg of tilt the rotors push sideways and
altitude cannot be held; past 90 deg they push down. ``r33`` is floored at ``R33_MIN`` (a tilt of
about 84 deg) so the thrust stays finite; beyond that the vehicle loses altitude by physics, and
the mixer's rotor limit caps the thrust anyway.
"""

import numpy as np

from fc.jit import njit
from fc.vehicle import P_G, P_KTZ, P_M

R33_MIN = 0.1


@njit
def altitude_thrust(
    x: np.ndarray, sp: np.ndarray, r33: float, k3: float, k4: float, feedforward: bool, vp: np.ndarray
) -> float:
    """Collective thrust (N) of Eq. (33-34) for state ``x`` and setpoint ``sp`` (fc.signals layouts)."""
    h = -x[2]
    dh = -x[5]
    v = -k3 * (h - sp[10]) - k4 * (dh - sp[11])
    if feedforward:
        v += vp[P_M] * sp[12]
    return (vp[P_M] * vp[P_G] + v + vp[P_KTZ] * dh) / max(r33, R33_MIN)
