"""A PX4-style cascade: attitude P on the quaternion error, rate PI with a saturation-aware
integrator; vertical position P, velocity PI, thrust over the tilt.

The baseline every autopilot user knows (PX4's ``AttitudeControl`` and ``RateControl``, its
multicopter position controller's vertical axis), written on quadsitl's controller contract
(``fc.control.contract``) as a user would write it: one file, no edit inside the package.

Attitude (PX4's ``AttitudeControl::update``), with ``q_e = q^* q_d`` the error in the body frame::

    rate_sp = 2 P sign(q_e0) q_ev + R(q_e) Omega_d

Rate (PX4's ``RateControl``, scaled by the inertia so the gains are in 1/s and 1/s^2)::

    e = rate_sp - Omega,   I += e dt  (frozen while the torque would exceed the rotors' authority)
    M_B = J (P_rate e + I_rate I + R(q_e) dOmega_d) + Omega x J Omega + k_r Omega

Vertical (PX4's ``PositionControl``, z up)::

    v_sp = P_z (h_d - h) + dh_d,   a_sp = P_vz (v_sp - dh) + I_vz Iz + ddh_d
    T = m (g + a_sp) / max(r33, 0.1)   (Iz frozen while T is outside [0, 4 k_f w_max^2])

The ``k_r Omega`` term cancels the rotational drag of the paper's plant (Eq. 3), which PX4's
rate loop leaves to its integrator: this vehicle's ``k_r,z = 0.15 N m s`` is twelve times the yaw
rate loop's ``Jz P_rate``, and without it a 45 deg yaw step took 23 s with 28 % overshoot while the
integrator did the work.

Gains: the attitude P values are PX4's defaults (MC_ROLL_P = MC_PITCH_P = 6.5, MC_YAW_P = 2.8) and
the vertical ones too (MPC_Z_P = 1, MPC_Z_VEL_P_ACC = 4, MPC_Z_VEL_I_ACC = 2, in m/s^2 per m/s);
PX4's rate gains are normalised to its mixer's torque range, so here the rate loop's bandwidth is
chosen instead (20 1/s in roll and pitch, 10 1/s in yaw): four times below what a 20 ms motor lag
follows, and its first-order mode ``P_rate dt`` far inside the sampled-data bound at 250 Hz.
"""

from fc.control.contract import (
    Gain,
    altitude,
    arm_length,
    attitude,
    body_rates,
    climb_rate,
    gain_index,
    gravity,
    inertia,
    mass,
    max_rotor_speed,
    quat_product,
    rotation_entries,
    rotational_drag,
    target_altitude,
    target_angular_acceleration,
    target_attitude,
    target_body_rates,
    target_climb_acceleration,
    target_climb_rate,
    thrust_coefficient,
    torque_coefficient,
)

NAME = "cascade"
GAINS = {
    "att_p": Gain(6.5, "1/s", 0.0, 50.0, "roll and pitch attitude P (PX4 MC_ROLL_P)"),
    "yaw_p": Gain(2.8, "1/s", 0.0, 50.0, "yaw attitude P (PX4 MC_YAW_P)"),
    "rate_p": Gain(20.0, "1/s", 0.0, 400.0, "roll and pitch rate P"),
    "rate_i": Gain(20.0, "1/s^2", 0.0, 1000.0, "roll and pitch rate I"),
    "yaw_rate_p": Gain(10.0, "1/s", 0.0, 400.0, "yaw rate P"),
    "yaw_rate_i": Gain(5.0, "1/s^2", 0.0, 1000.0, "yaw rate I"),
    "z_p": Gain(1.0, "1/s", 0.0, 10.0, "vertical position P (PX4 MPC_Z_P)"),
    "vz_p": Gain(4.0, "1/s", 0.0, 50.0, "vertical velocity P (PX4 MPC_Z_VEL_P_ACC)"),
    "vz_i": Gain(2.0, "1/s^2", 0.0, 50.0, "vertical velocity I (PX4 MPC_Z_VEL_I_ACC)"),
}
G = gain_index(GAINS)
MEMORY = 4  # the three rate integrators, the vertical velocity integrator
CLIMB_TIME_CONSTANT = 1.0  # 1 / z_p: held D metres off its target, it climbs at D / 1 s


def check_rate(gains, vehicle, rate_hz):
    """The rate loop's first-order mode ``P_rate dt`` must be below 1 (no ringing when sampled)."""
    for name in ("rate_p", "yaw_rate_p", "vz_p"):
        if gains[name] / rate_hz >= 1.0:
            raise ValueError(f"{name} = {gains[name]:g} 1/s needs a control rate above {gains[name]:g} Hz")


def tick(state, setpoint, rotor_speeds, gains, memory, dt, vehicle, out):
    qw, qx, qy, qz = attitude(state)
    dw, dx, dy, dz = target_attitude(setpoint)
    # q_e = q^* q_d: the rotation from where the body is to where it should be, in the body frame
    ew, ex, ey, ez = quat_product(qw, -qx, -qy, -qz, dw, dx, dy, dz)
    s = 1.0 if ew >= 0.0 else -1.0
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries(ew, ex, ey, ez)
    o0, o1, o2 = target_body_rates(setpoint)
    a0, a1, a2 = target_angular_acceleration(setpoint)
    # R(q_e) maps the desired body frame's vectors into the current body frame
    ff0 = r00 * o0 + r01 * o1 + r02 * o2
    ff1 = r10 * o0 + r11 * o1 + r12 * o2
    ff2 = r20 * o0 + r21 * o1 + r22 * o2
    sp0 = 2.0 * gains[G.att_p] * s * ex + ff0
    sp1 = 2.0 * gains[G.att_p] * s * ey + ff1
    sp2 = 2.0 * gains[G.yaw_p] * s * ez + ff2
    p, q, r = body_rates(state)
    e0, e1, e2 = sp0 - p, sp1 - q, sp2 - r
    jx, jy, jz = inertia(vehicle)
    acc0 = gains[G.rate_p] * e0 + gains[G.rate_i] * memory[0] + (r00 * a0 + r01 * a1 + r02 * a2)
    acc1 = gains[G.rate_p] * e1 + gains[G.rate_i] * memory[1] + (r10 * a0 + r11 * a1 + r12 * a2)
    acc2 = gains[G.yaw_rate_p] * e2 + gains[G.yaw_rate_i] * memory[2] + (r20 * a0 + r21 * a1 + r22 * a2)
    krx, kry, krz = rotational_drag(vehicle)
    tau_x = jx * acc0 + (q * jz * r - r * jy * q) + krx * p
    tau_y = jy * acc1 + (r * jx * p - p * jz * r) + kry * q
    tau_z = jz * acc2 + (p * jy * q - q * jx * p) + krz * r
    # saturation-aware anti-windup: integrate only while the rotors can give the torque asked
    w_max2 = max_rotor_speed(vehicle) ** 2
    roll_authority = arm_length(vehicle) * thrust_coefficient(vehicle) * w_max2
    yaw_authority = 2.0 * torque_coefficient(vehicle) * w_max2
    if abs(tau_x) < roll_authority:
        memory[0] += e0 * dt
    if abs(tau_y) < roll_authority:
        memory[1] += e1 * dt
    if abs(tau_z) < yaw_authority:
        memory[2] += e2 * dt
    # vertical: position P -> velocity PI -> acceleration -> thrust over the tilt
    m, g = mass(vehicle), gravity(vehicle)
    v_sp = gains[G.z_p] * (target_altitude(setpoint) - altitude(state)) + target_climb_rate(setpoint)
    ev = v_sp - climb_rate(state)
    a_sp = gains[G.vz_p] * ev + gains[G.vz_i] * memory[3] + target_climb_acceleration(setpoint)
    r33 = max(1.0 - 2.0 * (qx * qx + qy * qy), 0.1)
    thrust = m * (g + a_sp) / r33
    if 0.0 < thrust < 4.0 * thrust_coefficient(vehicle) * w_max2:
        memory[3] += ev * dt
    out[0] = thrust
    out[1] = tau_x
    out[2] = tau_y
    out[3] = tau_z
