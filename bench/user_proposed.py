"""The paper's proposed law (Eq. 21 corrected, Eq. 33-34) written as a user would write it, on the
controller contract with its views: a user's law as heavy as the built-in one, for
``bench/bench_campaign.py``'s comparison of the two in the batched engine."""

from fc.control.contract import (
    Gain,
    altitude,
    attitude,
    body_rates,
    climb_rate,
    gain_index,
    gravity,
    gyro_speed,
    inertia,
    mass,
    quat_product,
    rotation_entries,
    rotational_drag,
    rotor_inertia,
    target_altitude,
    target_angular_acceleration,
    target_attitude,
    target_body_rates,
    target_climb_rate,
    vertical_drag,
)

NAME = "proposed-as-a-user-law"
GAINS = {
    "k1": Gain(4.0, "1/s", 1e-6, 1e6),
    "k2": Gain(4.0, "N m s", 1e-6, 1e6),
    "k3": Gain(4.0, "N/m", 1e-6, 1e6),
    "k4": Gain(4.0, "N s/m", 1e-6, 1e6),
}
G = gain_index(GAINS)
CLIMB_TIME_CONSTANT = 1.0


def tick(state, setpoint, rotor_speeds, gains, memory, dt, vehicle, out):
    k1, k2 = gains[G.k1], gains[G.k2]
    qw, qx, qy, qz = attitude(state)
    dw, dx, dy, dz = target_attitude(setpoint)
    ew, ex, ey, ez = quat_product(dw, -dx, -dy, -dz, qw, qx, qy, qz)  # q_e = q_d^* q (Eq. 6)
    if ew < 0.0:
        ew, ex, ey, ez = -ew, -ex, -ey, -ez
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries(ew, ex, ey, ez)
    v0, v1, v2 = target_body_rates(setpoint)
    d0 = r00 * v0 + r10 * v1 + r20 * v2  # R_e^T Omega_d
    d1 = r01 * v0 + r11 * v1 + r21 * v2
    d2 = r02 * v0 + r12 * v1 + r22 * v2
    a0, a1, a2 = target_angular_acceleration(setpoint)
    f0 = r00 * a0 + r10 * a1 + r20 * a2
    f1 = r01 * a0 + r11 * a1 + r21 * a2
    f2 = r02 * a0 + r12 * a1 + r22 * a2
    w0, w1, w2 = body_rates(state)
    o0, o1, o2 = w0 - d0, w1 - d1, w2 - d2  # Omega_e (Eq. 15)
    xe0, xe1, xe2 = o0 + k1 * ex, o1 + k1 * ey, o2 + k1 * ez  # x_e (Eq. 16)
    dq0 = 0.5 * (ew * o0 + (ey * o2 - ez * o1))
    dq1 = 0.5 * (ew * o1 + (ez * o0 - ex * o2))
    dq2 = 0.5 * (ew * o2 + (ex * o1 - ey * o0))
    jx, jy, jz = inertia(vehicle)
    krx, kry, krz = rotational_drag(vehicle)
    jr, w_r = rotor_inertia(vehicle), gyro_speed(rotor_speeds)
    ff0 = -(w1 * d2 - w2 * d1) + f0
    ff1 = -(w2 * d0 - w0 * d2) + f1
    ff2 = -(w0 * d1 - w1 * d0) + f2
    out[1] = -k1 * jx * dq0 - k2 * xe0 + jx * ff0 + (w1 * jz * w2 - w2 * jy * w1) + jr * w1 * w_r + krx * w0
    out[2] = -k1 * jy * dq1 - k2 * xe1 + jy * ff1 + (w2 * jx * w0 - w0 * jz * w2) - jr * w0 * w_r + kry * w1
    out[3] = -k1 * jz * dq2 - k2 * xe2 + jz * ff2 + (w0 * jy * w1 - w1 * jx * w0) + krz * w2
    r33 = max(1.0 - 2.0 * (qx * qx + qy * qy), 0.1)
    dh = climb_rate(state)
    v = -gains[G.k3] * (altitude(state) - target_altitude(setpoint)) - gains[G.k4] * (dh - target_climb_rate(setpoint))
    out[0] = (mass(vehicle) * gravity(vehicle) + v + vertical_drag(vehicle) * dh) / r33
