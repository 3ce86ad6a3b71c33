"""Physics of the plant: each test could fail if a sign, a factor or the integrator were wrong."""

import math

import numpy as np
import pytest

from fc.model.frames import euler_to_quat, quat_to_euler, quat_to_rotation
from fc.model.signals import hover_state
from fc.model.vehicle import VehicleParams
from sitl.plant import EVENT_GROUND_CONTACT, EVENT_ROTOR_JUMP, Plant, rk4_step


def _fly_open_loop(vehicle, rotors, seconds, rate=1000.0, state=None, ground=False):
    plant = Plant(vehicle, rate, ground=ground, state=hover_state(10.0) if state is None else state)
    plant.reset(plant.body.copy(), rotor_speed=None)
    plant.state[13:] = rotors
    events = 0
    for _ in range(round(seconds * rate)):
        events |= plant.step(np.asarray(rotors, dtype=float))
    return plant, events


def test_hover_equilibrium_holds(vehicle):
    w = vehicle.hover_rotor_speed
    plant, _ = _fly_open_loop(vehicle, [w] * 4, 5.0)
    start = hover_state(10.0)
    np.testing.assert_allclose(plant.body, start, atol=1e-9)


def test_free_fall_matches_gravity_with_linear_drag(vehicle):
    plant, _ = _fly_open_loop(vehicle, [0.0] * 4, 2.0)
    k, m, g = vehicle.ktz, vehicle.m, vehicle.g
    t = 2.0
    vz = m * g / k * (1 - math.exp(-k * t / m))
    fallen = m * g / k * (t - m / k * (1 - math.exp(-k * t / m)))
    assert math.isclose(plant.body[5], vz, rel_tol=1e-9)  # NED: positive is down
    assert math.isclose(plant.body[2] - (-10.0), fallen, rel_tol=1e-9)
    # without drag it would be g t = 19.62 m/s: drag is really there
    assert plant.body[5] < 0.98 * g * t


def test_positive_roll_torque_rolls_right(vehicle):
    w = vehicle.hover_rotor_speed
    d = 2000.0  # equal and opposite change of w^2: pure roll torque, no yaw, same thrust
    plant, _ = _fly_open_loop(vehicle, [w, math.sqrt(w * w - d), w, math.sqrt(w * w + d)], 0.2)
    roll, pitch, yaw = quat_to_euler(plant.body[6:10])
    assert roll > math.radians(2) and plant.body[10] > 0
    # unequal speeds leave a small w_r, whose gyroscopic torque couples a trace of pitch
    assert abs(pitch) < 1e-4 and abs(yaw) < 1e-6
    right_wing_world = quat_to_rotation(plant.body[6:10]) @ np.array([0.0, 1.0, 0.0])
    assert right_wing_world[2] > 0  # right wing down (NED z is down)


def test_positive_pitch_torque_pitches_nose_up(vehicle):
    w = vehicle.hover_rotor_speed
    d = 2000.0  # front faster than back, in w^2: pure pitch torque
    plant, _ = _fly_open_loop(vehicle, [math.sqrt(w * w + d), w, math.sqrt(w * w - d), w], 0.2)
    roll, pitch, _ = quat_to_euler(plant.body[6:10])
    assert pitch > math.radians(2) and abs(roll) < 1e-4
    nose_world = quat_to_rotation(plant.body[6:10]) @ np.array([1.0, 0.0, 0.0])
    assert nose_world[2] < 0  # nose up


def test_yaw_torque_yaws_clockwise_seen_from_above(vehicle):
    w = vehicle.hover_rotor_speed
    plant, _ = _fly_open_loop(vehicle, [w + 10, w - 10, w + 10, w - 10], 0.5)  # +tau_z
    roll, pitch, yaw = quat_to_euler(plant.body[6:10])
    assert yaw > math.radians(2) and plant.body[12] > 0  # heading grows: north -> east
    assert abs(roll) < 1e-6 and abs(pitch) < 1e-6
    tau = vehicle.kM * 2 * ((w + 10) ** 2 - (w - 10) ** 2)
    # Jz dr = tau - krz r from rest: r(t) = tau / krz (1 - exp(-krz t / Jz))
    t = 0.02
    early, _ = _fly_open_loop(vehicle, [w + 10, w - 10, w + 10, w - 10], t, rate=10000.0)
    expected = tau / vehicle.krz * (1 - math.exp(-vehicle.krz * t / vehicle.Jz))
    assert math.isclose(early.body[12], expected, rel_tol=1e-6)


def test_torque_free_spin_conserves_angular_momentum_and_energy():
    v = VehicleParams(krx=0, kry=0, krz=0, Jr=0, Jz=1.3e-2)
    state = hover_state(100.0)
    state[10:13] = [1.0, 0.5, 3.0]  # not about a principal axis: the body nutates
    plant, _ = _fly_open_loop(v, [0.0] * 4, 5.0, state=state)
    J = np.array(v.inertia)

    def momentum(x):
        return quat_to_rotation(x[6:10]) @ (J * x[10:13])

    np.testing.assert_allclose(momentum(plant.body), momentum(state), atol=1e-8)
    assert math.isclose(
        0.5 * np.dot(J * plant.body[10:13], plant.body[10:13]),
        0.5 * np.dot(J * state[10:13], state[10:13]),
        rel_tol=1e-8,
    )
    assert not np.allclose(plant.body[10:13], state[10:13], atol=0.1)  # it really moved


def test_rk4_error_shrinks_sixteen_fold_when_dt_halves(vehicle):
    vp = vehicle.as_array()
    x0 = hover_state(5.0)
    x0[10:13] = [2.0, -1.0, 4.0]
    w = np.array([260.0, 200.0, 240.0, 180.0])

    def integrate(dt, t_end=0.512):  # a whole number of steps for every dt below
        x = x0.copy()
        for _ in range(round(t_end / dt)):
            x = rk4_step(x, w, vp, dt)
        return x

    reference = integrate(0.25e-4)
    errors = [np.linalg.norm(integrate(dt) - reference) for dt in (2e-3, 1e-3, 0.5e-3)]
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(14.0 < r < 19.0 for r in ratios), ratios  # fourth order: 2^4


def test_motor_lag_follows_a_first_order_response():
    v = VehicleParams(motor_tau=0.05)
    plant = Plant(v, 1000.0, ground=False, state=hover_state(10))
    plant.state[13:] = 200.0
    for _ in range(50):  # one time constant
        plant.step(np.full(4, 300.0))
    expected = 300.0 - 100.0 * math.exp(-1.0)
    np.testing.assert_allclose(plant.rotor_speeds, expected, rtol=1e-9)


def test_rotor_speed_is_limited_and_a_large_jump_is_reported(vehicle):
    plant = Plant(vehicle, 1000.0, ground=False, state=hover_state(10))
    event = plant.step(np.array([1000.0, -5.0, 300.0, 300.0]))
    np.testing.assert_allclose(plant.rotor_speeds, [450.0, 0.0, 300.0, 300.0])
    assert event & EVENT_ROTOR_JUMP
    assert not plant.step(np.array([440.0, 10.0, 310.0, 290.0])) & EVENT_ROTOR_JUMP  # small changes are not


def test_ground_holds_a_resting_vehicle_and_reports_contact(vehicle):
    plant, events = _fly_open_loop(vehicle, [0.0] * 4, 1.0, state=hover_state(0.0), ground=True)
    assert plant.body[2] == 0.0 and plant.body[5] == 0.0
    assert events & EVENT_GROUND_CONTACT


def test_a_vehicle_on_the_ground_stays_level_and_put_under_uneven_rotors_and_settles_level_after_a_tilted_landing(
    vehicle,
):
    w = vehicle.hover_rotor_speed
    uneven = [0.9 * w, 0.88 * w, 0.9 * w, 0.92 * w]  # below its weight, with roll and yaw torque
    # 2 s idling: zeroing the rates alone let each step's torque turn it 0.1 deg a second (0.2 deg here)
    plant, events = _fly_open_loop(vehicle, uneven, 2.0, state=hover_state(0.0), ground=True)
    assert events & EVENT_GROUND_CONTACT
    roll, pitch, yaw = np.degrees(quat_to_euler(plant.body[6:10]))
    assert max(abs(roll), abs(pitch), abs(yaw)) < 0.01
    assert plant.body[0] == 0.0 and plant.body[1] == 0.0 and plant.body[2] == 0.0
    # touching down at 8 deg of roll and 5 of pitch, heading 30 deg: level at 30 deg a second later,
    # turned by body rates (a gyro sees it), not put there
    start = hover_state(0.05)
    start[6:10] = euler_to_quat(math.radians(8.0), math.radians(5.0), math.radians(30.0))
    start[5] = 1.0
    plant, _ = _fly_open_loop(vehicle, uneven, 0.06, state=start, ground=True)
    assert plant.body[2] == 0.0 and plant.body[10] < -1.0 and plant.body[11] < -0.5  # rolling and pitching back
    plant, _ = _fly_open_loop(vehicle, uneven, 1.0, state=start, ground=True)
    roll, pitch, yaw = np.degrees(quat_to_euler(plant.body[6:10]))
    assert abs(roll) < 0.01 and abs(pitch) < 0.01
    assert yaw == pytest.approx(30.0, abs=0.5)  # it yawed a little in the air


def test_a_vehicle_touching_down_with_a_drift_slides_to_rest_at_half_a_g(vehicle):
    start = hover_state(0.0)
    start[3] = 3.0  # 3 m/s north, on the ground, rotors off
    # dv/dt = -a - c v: friction a = 0.5 g and the paper's drag c = k_tx / m (Eq. 4)
    a, c = 0.5 * vehicle.g, vehicle.ktx / vehicle.m
    plant, _ = _fly_open_loop(vehicle, [0.0] * 4, 0.3, state=start, ground=True)
    assert plant.body[3] == pytest.approx((3.0 + a / c) * math.exp(-c * 0.3) - a / c, abs=2e-3)  # not stopped at once
    stop = math.log(1.0 + 3.0 * c / a) / c
    plant, _ = _fly_open_loop(vehicle, [0.0] * 4, stop + 0.01, state=start, ground=True)
    assert plant.body[3] == 0.0
    assert plant.body[0] == pytest.approx((3.0 - a * stop) / c, abs=0.01)  # the integral of v to rest


@pytest.mark.parametrize("ground", [True, False])
def test_ground_plane_can_be_switched_off(vehicle, ground):
    plant, _ = _fly_open_loop(vehicle, [0.0] * 4, 1.0, state=hover_state(1.0), ground=ground)
    assert (plant.body[2] == 0.0) == ground
    if not ground:
        assert plant.body[2] > 2.0  # fell through z = 0
