"""Rotor geometry: the map between rotor speeds and (thrust, body torque), both ways.

Plus configuration, arm ``l``, FRD body: rotor 1 front (+x), 2 right (+y), 3 back (-x), 4 left
(-y); each rotor's thrust ``kf w_i^2`` points along -z body. From ``tau = r_i x F_i``
(PAPER_NOTES section 2):

    T     = kf (w1^2 + w2^2 + w3^2 + w4^2)
    tau_x = l kf (w4^2 - w2^2)              (left rotor up, right rotor down: roll right, +)
    tau_y = l kf (w1^2 - w3^2)              (front up: pitch up, +)
    tau_z = kM (w1^2 - w2^2 + w3^2 - w4^2)

and the gyroscopic speed ``w_r = w1 - w2 + w3 - w4`` of Eq. (3). The plant applies the forward map,
the mixer inverts it: both read this module, so the two cannot disagree.
"""

import numpy as np

from fc.kernels.jit import njit
from fc.model.vehicle import P_KF, P_KM, P_L


@njit(inline=True)
def rotor_wrench(w: np.ndarray, vp: np.ndarray) -> tuple:
    """Rotor speeds (rad/s, 4) -> ``(T, tau_x, tau_y, tau_z, w_r)``: thrust along -z body, body torque."""
    return rotor_wrench_of(w[0], w[1], w[2], w[3], vp)


@njit(inline=True)
def rotor_wrench_of(w1: float, w2: float, w3: float, w4: float, vp: np.ndarray) -> tuple:
    """``rotor_wrench`` of the four rotor speeds as scalars."""
    kf, km, arm = vp[P_KF], vp[P_KM], vp[P_L]
    s1, s2, s3, s4 = w1 * w1, w2 * w2, w3 * w3, w4 * w4
    thrust = kf * (s1 + s2 + s3 + s4)
    tau_x = arm * kf * (s4 - s2)
    tau_y = arm * kf * (s1 - s3)
    tau_z = km * (s1 - s2 + s3 - s4)
    w_r = w1 - w2 + w3 - w4
    return thrust, tau_x, tau_y, tau_z, w_r


@njit(inline=True)
def split_wrench(thrust: float, tau_x: float, tau_y: float, tau_z: float, vp: np.ndarray) -> tuple:
    """Inverse allocation, split in parts: ``s_i = w_i^2 = base + roll_pitch_i + yaw_i``.

    Returns ``(b, rx, ry, yz)``: every rotor's base share ``b``, the roll/pitch part
    ``(ry, -rx, -ry, rx)`` and the yaw part ``(yz, -yz, yz, -yz)`` of rotors 1-4. Their sum is the
    exact inverse of ``rotor_wrench``; the mixer scales the parts separately to respect the rotor
    limits.
    """
    kf, km, arm = vp[P_KF], vp[P_KM], vp[P_L]
    b = thrust / (4.0 * kf)
    rx = tau_x / (2.0 * arm * kf)
    ry = tau_y / (2.0 * arm * kf)
    yz = tau_z / (4.0 * km)
    return b, rx, ry, yz
