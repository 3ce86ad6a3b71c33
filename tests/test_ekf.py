"""fc's EKF (fc.estimation.ekf) driven by sitl's sensor models along known motions, in the manner of
PX4's EKF2 tests (src/modules/ekf2/test/: a sensor simulator, tolerances asserted). The figures
are issue 25's, from EKF2's own test tolerances; docs/estimator.md tabulates what they reach."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from fc.estimation import ekf
from fc.estimation.estimator import BAD_DATA_EVENTS, EVENT_TEXT, Estimator, SensorFigures
from fc.model.atmosphere import pressure_altitude_m
from fc.model.frames import attitude_angle, euler_to_quat
from fc.model.signals import hover_state
from fc.process.profiles import load_profile
from sitl.estimator_flight import fly_estimator, perfect
from sitl.sensors import ABS_PRESSURE_BIT, MAG_FIELD_NED, SensorModel

G = 9.81


def bank(profile, roll_deg: float, seconds: float, seed: int = 3, after=None):
    """sitl.estimator_flight's bank: the attitude and altitude errors from t = 5 s, the estimator."""
    flight = fly_estimator(profile, roll_deg, seconds, seed=seed, after=after)
    late = flight.t >= 5.0
    return flight.attitude_error[late], flight.altitude_error[late], flight.estimator


def rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2)))


def test_the_generated_code_is_what_the_derivation_generates():
    """fc/estimation/generated.py is committed; regenerating it from the symbolic model must give
    the same file (nobody edits it by hand)."""
    pytest.importorskip("sympy")
    from fc.estimation.derivation import TARGET, generate

    assert TARGET.read_text(encoding="utf-8") == generate()


def test_a_held_bank_with_perfect_sensors_and_gps_at_10_hz_is_known_to_a_twentieth_of_a_degree():
    """EKF2: a 40-45 deg bank held with GPS at 10 Hz, perfect sensors: attitude error RMS <= 0.05 deg,
    with and without the GPS's 110 ms delay (which the filter's horizon compensates)."""
    profile = perfect(load_profile("realistic"))
    for delay in (0.0, profile.gps_delay_s):
        attitude, _, _ = bank(replace(profile, gps_delay_s=delay), 40.0, 25.0)
        assert rms(attitude) <= 0.05, delay


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_a_held_bank_on_the_realistic_profile_is_known_to_three_tenths_of_a_degree(seed):
    """EKF2: the same 40 deg bank on the realistic profile (noise, biases, the fix's wander, its
    110 ms delay): attitude error RMS <= 0.3 deg, and the altitude within 5 cm (the bank tilts
    the accelerometer's vertical bias out of the axis that learns it)."""
    attitude, altitude, _ = bank(load_profile("realistic"), 40.0, 25.0, seed=seed)
    assert rms(attitude) <= 0.3
    assert rms(altitude) <= 0.05


def test_an_uncompensated_gps_delay_is_what_the_horizon_removes():
    """The same bank, the GPS 110 ms late but the filter fusing each fix as if it were of the
    horizon's time: the fix's velocity is 0.9 m/s behind the vehicle's, and the attitude error is
    several times larger (in a steady bank the lag is a steady offset, which the velocity state
    mostly absorbs: the error is in the transient)."""
    profile = perfect(load_profile("realistic"))
    sensors_late = replace(profile, gps_delay_s=0.11)

    def untold(est, t):  # the filter believes the fix is current
        est.memory[ekf.K_DELAY] = 0.0

    told, _, _ = bank(sensors_late, 40.0, 12.0)
    wrong, _, _ = bank(sensors_late, 40.0, 12.0, after=untold)
    assert rms(told) <= 0.05
    assert rms(wrong) > 2.0 * max(rms(told), 0.03)


def unobservable_hover_error_deg(accel_bias: tuple[float, float, float]) -> float:
    """The attitude error (deg, geodesic) no estimator can remove in a hover at a fixed heading:
    the horizontal accelerometer bias reads as a tilt (the specific force's direction is all that
    tells the tilt, ``b_x / g`` of pitch and ``b_y / g`` of roll), and the magnetometer, which sees
    no rotation about the field's own direction, turns the roll's error into a heading error of
    ``field_down / field_north`` times it (the 63 deg dip: twice). Only a yaw turn, or a
    calibration, tells the bias from the tilt."""
    north, _, down = MAG_FIELD_NED
    roll, pitch = accel_bias[1] / G, accel_bias[0] / G
    return math.degrees(math.sqrt(roll * roll + pitch * pitch + (roll * down / north) ** 2))


@pytest.mark.parametrize("seed", [1, 2, 3, 4, 5, 6])
def test_hovering_on_the_realistic_profile_the_altitude_is_known_to_about_a_centimetre(seed):
    """EKF2 hovering: altitude error RMS <= 1.2 cm for every seed (the baro's 5 cm of noise at
    50 Hz, its origin averaged over 10 s at rest before the flight, as fc's vehicle sits disarmed;
    the accelerometer's vertical bias learned). Attitude: <= 0.3 deg, heading included, when the
    accelerometer has no horizontal bias; with the profile's (0.02 and -0.03 m/s^2), what is left is
    what that bias makes unobservable (``unobservable_hover_error_deg``: 0.41 deg), and no more."""
    profile = load_profile("realistic")
    flight = fly_estimator(profile, 0.0, 30.0, seed=seed, rest_s=10.0)
    assert flight.rms(flight.altitude_error) <= 0.012
    calibrated = replace(profile, accel_bias=(0.0, 0.0, profile.accel_bias[2]))
    level = fly_estimator(calibrated, 0.0, 30.0, seed=seed, rest_s=10.0)
    assert level.rms(level.attitude_error) <= 0.3
    floor = unobservable_hover_error_deg(profile.accel_bias)
    assert floor - 0.05 <= flight.rms(flight.attitude_error) <= floor + 0.15


def test_a_gyro_bias_is_learned_within_thirty_seconds():
    """EKF2 (test_EKF_gyroscope): a 0.005 rad/s gyro bias learned to within 0.0008 rad/s on roll and
    pitch in 30 s (the rest of the profile as it is)."""
    profile = replace(load_profile("realistic"), gyro_bias=(0.005, -0.005, 0.005))
    _, _, est = bank(profile, 0.0, 30.0)
    assert np.all(np.abs(est.bias[:2] - np.array([0.005, -0.005])) <= 0.0008)


def test_a_vertical_accelerometer_bias_is_learned_within_thirty_seconds():
    """EKF2 (test_EKF_accelerometer): 0.1 m/s^2 on the vertical axis, learned to 0.01 m/s^2 in 30 s."""
    profile = replace(load_profile("realistic"), accel_bias=(0.0, 0.0, 0.1))
    _, _, est = bank(profile, 0.0, 30.0)
    assert abs(est.accel_bias[2] - 0.1) <= 0.01


def test_an_error_injected_into_the_output_predictor_is_gone_within_four_seconds():
    """EKF2 (test_EKF_output_predictor): 2 deg put into the present attitude decays below 0.05 deg
    in 4 s: the output predictor tracks the horizon's state."""
    profile = perfect(load_profile("realistic"))
    errors = {}

    def kick(est, t):
        if abs(t - 10.0) < 1e-9:
            q = est.memory[ekf.O_Q : ekf.O_Q + 4]
            q[:] = np.array([math.cos(math.radians(1.0)), math.sin(math.radians(1.0)), 0.0, 0.0])  # 2 deg roll
        if abs(t - 10.004) < 1e-9:
            errors["kicked"] = math.degrees(attitude_angle(est.q, np.array([1.0, 0.0, 0.0, 0.0])))
        if abs(t - 14.0) < 1e-9:
            errors["after"] = math.degrees(attitude_angle(est.q, np.array([1.0, 0.0, 0.0, 0.0])))

    bank(profile, 0.0, 15.0, after=kick)
    assert errors["kicked"] > 1.9 and errors["after"] < 0.05


def test_without_gps_a_sustained_bank_degrades_the_estimate_and_it_recovers_when_level():
    """realistic-nogps: nothing can tell the bank's thrust from gravity, so the estimate is pulled
    toward the thrust axis while it banks (the accelerometer is read as gravity only within 5 % of
    1 g: a 10 deg bank reads 1.5 % more); level again, it comes back instead of diverging."""
    profile = load_profile("realistic-nogps")
    sensors = SensorModel(profile, G, seed=3)
    est = Estimator(G, SensorFigures.of(profile))
    dt = 1.0 / profile.imu_rate_hz
    x = hover_state(2.0)
    worst_banked = 0.0
    for k in range(round(40.0 / dt)):
        t = k * dt
        angle = math.radians(10.0) if 2.0 <= t < 22.0 else 0.0
        accel_world = np.array([0.0, G * math.tan(angle), 0.0])
        x[6:10] = euler_to_quat(angle, 0.0, 0.0)
        frame = sensors.measure(x, accel_world)
        baro = pressure_altitude_m(frame.abs_pressure) if frame.fields_updated & ABS_PRESSURE_BIT else None
        est.update(frame.gyro, frame.accel, frame.mag, baro, dt)
        error = math.degrees(attitude_angle(est.q, x[6:10]))
        if t < 22.0:
            worst_banked = max(worst_banked, error)
    assert np.all(np.isfinite(est.memory))
    assert worst_banked > 3.0  # it degrades, as any estimator must here
    assert error < 1.5  # and recovers


def test_no_bad_sample_reaches_the_filters_state():
    """NaN and inf in every sensor, a 50 m GPS jump, a stuck baro, the GPS lost for 10 s: the
    filter never holds a NaN, says what happened, and the attitude stays within a degree."""
    profile = load_profile("realistic")
    sensors = SensorModel(profile, G, seed=5)
    est = Estimator(G, SensorFigures.of(profile))
    dt = 1.0 / profile.imu_rate_hz
    x = hover_state(2.0)
    said: list[str] = []
    worst = 0.0
    stuck = None
    for k in range(round(45.0 / dt)):
        t = k * dt
        frame = sensors.measure(x, np.zeros(3))
        baro = pressure_altitude_m(frame.abs_pressure) if frame.fields_updated & ABS_PRESSURE_BIT else None
        gyro, accel, mag = frame.gyro.copy(), frame.accel.copy(), frame.mag.copy()
        gps_v, gps_p = frame.gps_velocity, frame.gps_position
        if 5.0 <= t < 6.0:
            accel[:] = math.nan
        if 6.0 <= t < 6.2:
            gyro[1] = math.inf
            mag[0] = math.nan
            baro = math.nan if baro is not None else None
        if 8.0 <= t < 11.0 and gps_p is not None:
            gps_p = gps_p + np.array([50.0, 0.0, 0.0])  # a glitch, rejected, then gone
        if 14.0 <= t < 24.0:
            gps_v = gps_p = None  # the GPS lost for 10 s
        if 28.0 <= t < 34.0 and baro is not None:
            stuck = baro if stuck is None else stuck
            baro = stuck
        est.update(gyro, accel, mag, baro, dt, gps_v, gps_p)
        said += [text for text, _ in est.drain_events()]
        assert np.all(np.isfinite(est.memory)), t
        if t > 3.0:
            worst = max(worst, math.degrees(attitude_angle(est.q, x[6:10])))
    assert worst < 1.0
    for bit, text in EVENT_TEXT.items():
        if bit & BAD_DATA_EVENTS:
            assert text in said, text
    assert said.count("EKF: GPS aiding started") == 2  # at the start, and when the GPS came back
    assert abs(est.state()[0] - x[0]) < 3.0  # the 50 m jump never moved the position


def test_the_pre_arm_check_waits_for_the_filter():
    """Before a second of data, and before GPS aiding on a GPS profile, the filter says why it is
    not ready; after it, it is."""
    profile = load_profile("realistic")
    sensors = SensorModel(profile, G, seed=1)
    est = Estimator(G, SensorFigures.of(profile))
    dt = 1.0 / profile.imu_rate_hz
    x = hover_state(0.0)
    reasons = []
    for k in range(round(3.0 / dt)):
        frame = sensors.measure(x, np.zeros(3))
        baro = pressure_altitude_m(frame.abs_pressure) if frame.fields_updated & ABS_PRESSURE_BIT else None
        est.update(frame.gyro, frame.accel, frame.mag, baro, dt, frame.gps_velocity, frame.gps_position)
        if k in (10, round(2.9 / dt)):
            reasons.append(est.not_converged())
    assert reasons[0] is not None and reasons[1] is None
