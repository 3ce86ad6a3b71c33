"""A deliberately broken law, to watch fc's guard take over (docs/controllers.md).

It flies the geometric law of ``geometric.py`` (the same equations, copied here so that this
file stands alone), then, ``BREAK_AFTER`` seconds after arming, returns NaN for its thrust: what a
division by a vanishing denominator or an uninitialised filter does in a real law. Under fc's guard
the trusted built-in law takes the vehicle within that same tick, a CRITICAL STATUSTEXT says why,
and ``param set GRD_REARM 1`` hands it back, its memory (and so its clock) restarted.
"""

import math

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
    target_altitude,
    target_attitude,
)

NAME = "broken"
GAINS = {
    "k_r": Gain(40.0, "1/s^2", 0.0, 1e4, "attitude stiffness"),
    "k_omega": Gain(12.0, "1/s", 0.0, 1e3, "attitude damping"),
    "break_after": Gain(10.0, "s", 0.0, 1e6, "seconds of flight before it returns NaN"),
}
G = gain_index(GAINS)
MEMORY = 1  # its clock


def tick(state, setpoint, rotor_speeds, gains, memory, dt, vehicle, out):
    memory[0] += dt
    qw, qx, qy, qz = attitude(state)
    dw, dx, dy, dz = target_attitude(setpoint)
    ew, ex, ey, ez = quat_product(dw, -dx, -dy, -dz, qw, qx, qy, qz)
    _, e01, e02, e10, _, e12, e20, e21, _ = rotation_entries(ew, ex, ey, ez)
    p, q, r = body_rates(state)
    jx, jy, jz = inertia(vehicle)
    k_r, k_w = gains[G.k_r], gains[G.k_omega]
    out[1] = jx * (-k_r * 0.5 * (e21 - e12) - k_w * p)
    out[2] = jy * (-k_r * 0.5 * (e02 - e20) - k_w * q)
    out[3] = jz * (-k_r * 0.5 * (e10 - e01) - k_w * r)
    r33 = max(1.0 - 2.0 * (qx * qx + qy * qy), 0.1)
    v = 4.0 * (target_altitude(setpoint) - altitude(state)) - 4.0 * climb_rate(state)
    out[0] = mass(vehicle) * (gravity(vehicle) + v) / r33
    if memory[0] > gains[G.break_after]:
        out[0] = math.nan
