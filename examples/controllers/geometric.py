"""A geometric attitude controller on SO(3) (T. Lee, M. Leok and N. H. McClamroch, "Geometric
tracking control of a quadrotor UAV on SE(3)", CDC 2010), with a PD altitude law.

With ``R`` the attitude, ``R_d`` the desired one and ``E = R_d^T R`` (``q_e = q_d^* q``)::

    e_R = 1/2 vee(E - E^T),   e_Omega = Omega - E^T Omega_d                      (Lee Eq. 10-11)
    M = J (-k_R e_R - k_Omega e_Omega) + Omega x J Omega - J (Omega x E^T Omega_d - E^T dOmega_d) + k_r Omega

(the inertia-scaled form of Lee's Eq. 16: the gains are in 1/s^2 and 1/s, the same for every
axis, so the yaw axis is as stiff as roll despite its small ``Jz``), and for the altitude
``T = m (g + k_h (h_d - h) + k_dh (dh_d - dh) + ddh_d) / max(r33, 0.1)``.

The last term cancels the rotational drag of the paper's plant (Eq. 3), as the paper's law does:
this vehicle's ``k_r,z = 0.15 N m s`` is ten times the damping ``Jz k_Omega`` of the yaw axis, and
uncancelled it slows a 60 deg yaw step from about 2 s to 13 s. Unlike the paper's law it does not
cancel the rotors' gyroscopic torque, and its
attitude error ``e_R`` is ``sin`` of the angle, not the half-angle: it is defined on all of SO(3)
and smooth, with no sign flip of the quaternion to choose.

Gains: ``k_R = 40`` and ``k_Omega = 12`` put the attitude loop's poles at 6.3 rad/s with a damping
of 0.95; ``k_Omega dt`` is 0.05 at 250 Hz, far inside the sampled-data bound, and the loop is a
decade slower than a 20 ms motor lag.
"""

from fc.control.contract import (
    Gain,
    altitude,
    attitude,
    body_rates,
    climb_rate,
    gain_index,
    gravity,
    inertia,
    mass,
    quat_product,
    rotation_entries,
    rotational_drag,
    target_altitude,
    target_angular_acceleration,
    target_attitude,
    target_body_rates,
    target_climb_acceleration,
    target_climb_rate,
)

NAME = "geometric"
GAINS = {
    "k_r": Gain(40.0, "1/s^2", 0.0, 1e4, "attitude stiffness k_R"),
    "k_omega": Gain(12.0, "1/s", 0.0, 1e3, "attitude damping k_Omega"),
    "k_h": Gain(4.0, "1/s^2", 0.0, 100.0, "altitude stiffness"),
    "k_dh": Gain(4.0, "1/s", 0.0, 100.0, "altitude damping"),
}
G = gain_index(GAINS)
MEMORY = 0
CLIMB_TIME_CONSTANT = 1.0  # k_dh / k_h


def check_rate(gains, vehicle, rate_hz):
    if gains["k_omega"] / rate_hz >= 1.0:
        raise ValueError(f"k_omega = {gains['k_omega']:g} 1/s needs a control rate above {gains['k_omega']:g} Hz")


def tick(state, setpoint, rotor_speeds, gains, memory, dt, vehicle, out):
    qw, qx, qy, qz = attitude(state)
    dw, dx, dy, dz = target_attitude(setpoint)
    # E = R_d^T R = R(q_d^* q)
    ew, ex, ey, ez = quat_product(dw, -dx, -dy, -dz, qw, qx, qy, qz)
    e00, e01, e02, e10, e11, e12, e20, e21, e22 = rotation_entries(ew, ex, ey, ez)
    er0, er1, er2 = 0.5 * (e21 - e12), 0.5 * (e02 - e20), 0.5 * (e10 - e01)
    o0, o1, o2 = target_body_rates(setpoint)
    a0, a1, a2 = target_angular_acceleration(setpoint)
    d0 = e00 * o0 + e10 * o1 + e20 * o2  # E^T Omega_d
    d1 = e01 * o0 + e11 * o1 + e21 * o2
    d2 = e02 * o0 + e12 * o1 + e22 * o2
    f0 = e00 * a0 + e10 * a1 + e20 * a2  # E^T dOmega_d
    f1 = e01 * a0 + e11 * a1 + e21 * a2
    f2 = e02 * a0 + e12 * a1 + e22 * a2
    p, q, r = body_rates(state)
    jx, jy, jz = inertia(vehicle)
    krx, kry, krz = rotational_drag(vehicle)
    k_r, k_w = gains[G.k_r], gains[G.k_omega]
    out[1] = jx * (-k_r * er0 - k_w * (p - d0)) + (q * jz * r - r * jy * q) - jx * ((q * d2 - r * d1) - f0) + krx * p
    out[2] = jy * (-k_r * er1 - k_w * (q - d1)) + (r * jx * p - p * jz * r) - jy * ((r * d0 - p * d2) - f1) + kry * q
    out[3] = jz * (-k_r * er2 - k_w * (r - d2)) + (p * jy * q - q * jx * p) - jz * ((p * d1 - q * d0) - f2) + krz * r
    r33 = max(1.0 - 2.0 * (qx * qx + qy * qy), 0.1)
    v = gains[G.k_h] * (target_altitude(setpoint) - altitude(state)) + gains[G.k_dh] * (
        target_climb_rate(setpoint) - climb_rate(state)
    )
    out[0] = mass(vehicle) * (gravity(vehicle) + v + target_climb_acceleration(setpoint)) / r33
