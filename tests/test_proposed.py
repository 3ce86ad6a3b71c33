import math

import numpy as np
import pytest
from scipy import signal

from fc.control.controllers import make_controller
from fc.control.controllers.proposed import ProposedGains, proposed_torque
from fc.control.gains import GainError
from fc.model.frames import cross, quat_conjugate, quat_multiply, quat_to_rotation
from fc.model.signals import setpoints_from_euler
from fc.model.vehicle import VehicleParams
from groundstation.scenario import parse_scenario
from groundstation.sim import SimConfig, simulate


def _x_e(x, sp, k1):
    """Eq. (15)-(16) written out again, independently of the controller's code."""
    q = x[6:10] / np.linalg.norm(x[6:10])
    q_e = quat_multiply(quat_conjugate(sp[0:4]), q)
    if q_e[0] < 0:
        q_e = -q_e
    omega_e = x[10:13] - quat_to_rotation(q_e).T @ sp[4:7]
    return omega_e + k1 * q_e[1:4]


def _setpoint_at(t):
    """A moving attitude reference with analytic derivatives (roll, pitch sines, yaw ramp)."""
    eta = np.array([[0.6 * math.sin(2 * t), 0.4 * math.sin(3 * t), 0.5 * t + 0.3]])
    deta = np.array([[1.2 * math.cos(2 * t), 1.2 * math.cos(3 * t), 0.5]])
    ddeta = np.array([[-2.4 * math.sin(2 * t), -3.6 * math.sin(3 * t), 0.0]])
    z = np.zeros(1)
    return setpoints_from_euler(eta, deta, ddeta, z, z, z)[0]


@pytest.mark.parametrize("seed", range(6))
def test_closed_loop_is_J_dx_e_equals_minus_k2_x_e(seed):
    """Eq. (22) along the continuous dynamics of Eq. (2)-(3) under the law of Eq. (21), corrected."""
    rng = np.random.default_rng(seed)
    v = VehicleParams()
    vp = v.as_array()
    J = np.array(v.inertia)
    k_r = np.array([v.krx, v.kry, v.krz])
    k1, k2, w_r = 4.0, 4.0, 37.0
    x = np.zeros(13)
    q = rng.normal(size=4)
    x[6:10] = q / np.linalg.norm(q)
    x[10:13] = rng.normal(scale=2.0, size=3)
    t0 = rng.uniform(0, 3)

    torque = proposed_torque(x, _setpoint_at(t0), w_r, k1, k2, vp)

    def dx(state):
        omega = state[10:13]
        d = np.zeros(13)
        d[6:10] = 0.5 * quat_multiply(state[6:10], np.array([0.0, *omega]))
        gyro = v.Jr * cross(omega, np.array([0.0, 0.0, w_r]))
        d[10:13] = (torque - cross(omega, J * omega) - gyro - k_r * omega) / J
        return d

    h = 1e-6
    d = dx(x)
    dx_e = (_x_e(x + h * d, _setpoint_at(t0 + h), k1) - _x_e(x - h * d, _setpoint_at(t0 - h), k1)) / (2 * h)
    np.testing.assert_allclose(J * dx_e, -k2 * _x_e(x, _setpoint_at(t0), k1), rtol=1e-5, atol=1e-8)


def _fly(toml: dict, rate=4000.0, **cfg):
    return simulate(parse_scenario({"duration": 10.0, **toml}), SimConfig(rate_hz=rate, **cfg))


def test_roll_45_step_settles_in_about_2_s_without_overshoot():
    result = _fly({"roll": {"shape": "step", "final": 45.0}})
    roll, alt = result.metrics["roll"], result.metrics["altitude"]
    assert not result.record.diverged
    assert 1.8 < roll["settling_time"] < 2.2  # paper: 1.77 s; k1 = 4 gives tau = 0.5 s
    assert roll["overshoot_pct"] < 0.5
    assert roll["steady_state_error"] < 0.01
    assert alt["max_error"] < 0.005  # altitude stays within a few millimetres


def test_roll_step_result_has_converged_in_dt_at_4_khz():
    a = _fly({"roll": {"shape": "step", "final": 45.0}}, rate=4000.0)
    b = _fly({"roll": {"shape": "step", "final": 45.0}}, rate=8000.0)
    assert abs(a.metrics["roll"]["settling_time"] - b.metrics["roll"]["settling_time"]) < 0.005
    assert abs(a.metrics["roll"]["iae"] - b.metrics["roll"]["iae"]) / b.metrics["roll"]["iae"] < 0.005


def test_altitude_step_settles_like_the_linearised_second_order_loop():
    """Eq. (33)-(34) make altitude exactly m ddh = -k3 e - k4 de; its 2 % settling time is known."""
    v, g = VehicleParams(), ProposedGains()
    t = np.linspace(0, 15, 150001)
    _, y = signal.step(([g.k3], [v.m, g.k4, g.k3]), T=t)
    expected = t[np.nonzero(np.abs(y - 1) > 0.02)[0][-1] + 1]
    result = _fly({"duration": 15.0, "altitude": {"shape": "step", "final": 1.0}})
    assert math.isclose(result.metrics["altitude"]["settling_time"], expected, abs_tol=0.002)
    assert result.metrics["altitude"]["overshoot_pct"] < 0.01  # overdamped: no overshoot


def test_lyapunov_condition_is_refused_with_the_reason():
    with pytest.raises(GainError, match="must exceed 1/8"):
        ProposedGains(k1=0.3, k2=0.4)


def test_paper_gains_at_1_khz_are_refused_on_the_yaw_axis():
    controller = make_controller("proposed", VehicleParams())
    with pytest.raises(GainError) as err:
        controller.check_rate(1000.0)
    message = str(err.value)
    assert "yaw axis" in message and "3.08 >= 2" in message and "1538 Hz" in message


def test_paper_gains_fly_at_2_khz_and_above():
    controller = make_controller("proposed", VehicleParams())
    for rate in (2000.0, 4000.0):
        controller.check_rate(rate)


def test_corrected_jz_moves_the_bound_to_the_roll_axis():
    controller = make_controller("proposed", VehicleParams(Jz=1.3e-2))
    controller.check_rate(1000.0)
    controller.check_rate(500.0)
    with pytest.raises(GainError, match="roll axis"):
        controller.check_rate(250.0)


def test_unknown_gain_name_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown gain 'kk' for proposed; known: k1, k2, k3, k4"):
        make_controller("proposed", VehicleParams(), kk=1.0)
