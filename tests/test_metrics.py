import math

import numpy as np
import pytest

from groundstation.metrics import channel_metrics

T = np.linspace(0.0, 10.0, 100001)
DT = T[1] - T[0]


def test_first_order_step_has_the_textbook_settling_time_and_iae():
    tau = 0.5
    y = 45.0 * (1 - np.exp(-T / tau))
    m = channel_metrics(T, y, np.full_like(T, 45.0), fixed_band=1.0)
    assert math.isclose(m["settling_time"], tau * math.log(50), abs_tol=2 * DT)  # 2 % band: e^-t/tau = 0.02
    assert m["overshoot_pct"] == 0.0
    assert math.isclose(m["iae"], 45.0 * tau * (1 - math.exp(-10 / tau)), rel_tol=1e-6)
    assert math.isclose(m["mae"], m["iae"] / 10.0)
    assert math.isclose(m["max_error"], 45.0)
    assert m["steady_state_error"] < 1e-6


def test_overshoot_is_measured_past_the_final_value():
    y = np.interp(T, [0, 1, 2, 10], [0, 1.3, 1.0, 1.0])
    m = channel_metrics(T, y, np.ones_like(T), fixed_band=0.02)
    assert math.isclose(m["overshoot_pct"], 30.0, rel_tol=1e-9)


def test_channel_that_never_leaves_its_band_settles_at_zero():
    m = channel_metrics(T, 0.3 * np.sin(T), np.zeros_like(T), fixed_band=1.0)
    assert m["settling_time"] == 0.0 and m["overshoot_pct"] is None


def test_channel_that_leaves_and_returns_settles_when_it_returns():
    y = np.where((T > 2.0) & (T < 3.0), 5.0, 0.0)
    m = channel_metrics(T, y, np.zeros_like(T), fixed_band=1.0)
    assert math.isclose(m["settling_time"], 3.0, abs_tol=2 * DT)


def test_channel_still_outside_at_the_end_never_settles():
    m = channel_metrics(T, T, np.zeros_like(T), fixed_band=1.0)
    assert m["settling_time"] is None


def test_a_delayed_step_is_timed_from_when_the_reference_moves():
    r = np.where(T >= 4.0, 1.0, 0.0)
    y = np.where(T >= 4.0, 1 - np.exp(-(T - 4.0) / 0.5), 0.0)
    m = channel_metrics(T, y, r, fixed_band=0.1)  # a step of 1 is a command against a band of 0.1
    assert math.isclose(m["settling_time"], 0.5 * math.log(50), abs_tol=2 * DT)


def test_telemetry_noise_about_a_still_reference_is_judged_against_the_fixed_band():
    y = 0.03 * np.sin(7.0 * T) + 0.025  # a held zero, as an estimator reports it
    m = channel_metrics(T, y, np.zeros_like(T), fixed_band=1.0)
    assert m["settling_time"] == 0.0 and m["overshoot_pct"] is None
    far = channel_metrics(T, y + 5.0, np.zeros_like(T), fixed_band=1.0)  # starting 5 off is a command
    assert far["settling_time"] is None and far["overshoot_pct"] is not None
    small = channel_metrics(T, y, np.full_like(T, 0.2), fixed_band=1.0)  # a hold 0.2 off: the fixed band
    assert small["settling_time"] == 0.0


def test_angle_errors_wrap_around_180_degrees():
    m = channel_metrics(T, np.full_like(T, 179.0), np.full_like(T, -179.0), fixed_band=1.0, angle=True)
    assert math.isclose(m["max_error"], 2.0, rel_tol=1e-9)


def test_iae_is_the_integral_of_the_absolute_error():
    t = np.linspace(0, 2 * math.pi, 200001)
    m = channel_metrics(t, np.sin(t), np.zeros_like(t), fixed_band=10.0)
    assert math.isclose(m["iae"], 4.0, rel_tol=1e-6)


def test_steady_state_error_is_the_mean_over_the_last_second():
    y = np.where(T >= 9.0, 0.5, 0.0)
    m = channel_metrics(T, y, np.zeros_like(T), fixed_band=1.0)
    assert math.isclose(m["steady_state_error"], 0.5, rel_tol=1e-3)


def test_metrics_need_two_samples():
    with pytest.raises(ValueError):
        channel_metrics(np.array([0.0]), np.array([1.0]), np.array([1.0]), 1.0)


def test_attitude_error_is_the_rotation_angle_between_state_and_setpoint():
    from fc.model.frames import euler_to_quat
    from groundstation.metrics import attitude_error_deg

    state = np.zeros((3, 13))
    sp = np.zeros((3, 13))
    for i, (q, qd) in enumerate(
        [
            ((0.3, 0.2, 0.1), (0.3, 0.2, 0.1)),
            ((0, 0, 0), (0.5, 0, 0)),
            ((0, math.radians(120), 0), (0, math.radians(100), 0)),
        ]
    ):
        state[i, 6:10] = euler_to_quat(*q)
        sp[i, 0:4] = -euler_to_quat(*qd)  # q and -q are the same attitude
    np.testing.assert_allclose(attitude_error_deg(state, sp), [0.0, math.degrees(0.5), 20.0], atol=1e-6)
