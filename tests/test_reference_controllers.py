"""The three reference controllers (and Nonlinear2 as derived): each flies, each is what it claims."""

import math
from dataclasses import replace

import numpy as np
import pytest

from fc.control.controllers import controller_names, make_controller
from fc.control.controllers.euler import euler_reference
from fc.control.controllers.nonlinear1 import lqr_double_integrator
from fc.control.gain_sets import GAIN_SETS, gain_set
from fc.control.gains import GainError
from fc.model.signals import setpoints_from_euler
from fc.model.vehicle import VehicleParams
from groundstation.paper.calibrate import fit_parameter
from groundstation.paper.numbers import CONTROLLERS, PAPER_NUMBERS, SCENARIO_DIR
from groundstation.scenario import load_scenario, parse_scenario
from groundstation.sim import SimConfig, simulate


def test_every_controller_is_selectable_by_name():
    assert set(controller_names()) == {
        *("proposed", "nonlinear1", "nonlinear2", "nonlinear2-derived", "nonlinear3"),
        *("indi", "proposed-robust", "cascade"),
    }
    with pytest.raises(ValueError, match="unknown controller 'pid'"):
        make_controller("pid", VehicleParams())


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_each_controller_tracks_a_small_step_at_its_nominal_rate(controller):
    scenario = parse_scenario(
        {
            "duration": 20.0,
            "roll": {"shape": "step", "final": 10.0},
            "altitude": {"shape": "step", "final": 0.2},
        }
    )
    result = simulate(scenario, SimConfig(controller=controller))
    m = result.metrics
    assert not result.record.diverged
    assert m["roll"]["steady_state_error"] < 0.2, m["roll"]
    assert m["attitude"]["steady_state_error"] < 0.2
    assert m["altitude"]["steady_state_error"] < 0.005
    assert m["roll"]["settling_time"] is not None and m["altitude"]["settling_time"] is not None


@pytest.mark.parametrize(
    ("controller", "case", "channel"),
    [("nonlinear1", 1, "roll"), ("nonlinear1", 3, "altitude"), ("nonlinear3", 1, "roll")],
)
def test_calibrated_cells_are_within_10_percent_of_the_paper(controller, case, channel):
    target = PAPER_NUMBERS.cell("table2", case, controller, channel)
    result = simulate(load_scenario(SCENARIO_DIR / f"step-{case}.toml"), SimConfig(controller=controller))
    assert math.isclose(result.metrics[channel]["settling_time"], target, rel_tol=0.10)


@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("scenario", ["pitch-flip", "pitch-hold-85-89"])
def test_corner_poses_are_a_reported_result_never_a_crash(controller, scenario):
    result = simulate(load_scenario(SCENARIO_DIR / f"{scenario}.toml"), SimConfig(controller=controller))
    data = result.to_json()
    assert isinstance(data["diverged"], bool)
    assert data["channels"]["attitude"]["max_error"] >= 0.0
    if data["diverged"]:
        assert data["diverged_reason"] and " at t = " in data["diverged_reason"]


@pytest.mark.parametrize("controller", ["proposed", "nonlinear3"])
def test_quaternion_controllers_come_through_the_flip(controller):
    result = simulate(load_scenario(SCENARIO_DIR / "pitch-flip.toml"), SimConfig(controller=controller))
    assert not result.record.diverged
    assert result.metrics["attitude"]["steady_state_error"] < 0.5  # back on the reference after pitch 120 deg


def test_nonlinear2_readings_differ_as_the_notes_say():
    s = replace(load_scenario(SCENARIO_DIR / "step-1.toml"), duration=15.0)
    printed = simulate(s, SimConfig(controller="nonlinear2")).metrics["roll"]["settling_time"]
    derived = simulate(s, SimConfig(controller="nonlinear2-derived")).metrics["roll"]["settling_time"]
    assert printed < 4.0 and derived > 8.0  # PAPER_NOTES section 4: a few seconds vs about 10 s


def test_lqr_of_a_double_integrator_matches_the_closed_form():
    for q in (0.1, 4.0, 2.5e4):
        kp, kd = lqr_double_integrator(q)
        assert math.isclose(kp, math.sqrt(q), rel_tol=1e-8)
        assert math.isclose(kd, math.sqrt(2 * math.sqrt(q)), rel_tol=1e-8)


def test_euler_reference_inverts_the_setpoint_builder():
    rng = np.random.default_rng(3)
    eta = rng.uniform(-1.2, 1.2, size=(20, 3))
    deta = rng.normal(size=(20, 3))
    ddeta = rng.normal(size=(20, 3))
    z = np.zeros(20)
    sp = setpoints_from_euler(eta, deta, ddeta, z, z, z)
    for i in range(20):
        e, de, dde = euler_reference(sp[i])
        np.testing.assert_allclose(e, eta[i], atol=1e-9)
        np.testing.assert_allclose(de, deta[i], atol=1e-9)
        np.testing.assert_allclose(dde, ddeta[i], atol=1e-8)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_realtime_gain_sets_pass_the_sampled_data_check_at_250_hz(controller):
    c = make_controller(controller, VehicleParams(), 250.0, **gain_set("realtime", controller))
    c.check_rate(250.0)


def test_paper_gains_of_nonlinear2_as_printed_are_refused_at_250_hz():
    # its error torques are not scaled by J: (c1 + c2)/Jx = 667 1/s needs more than 333 Hz
    with pytest.raises(GainError, match=r"roll axis: .* Use a control rate above 333 Hz"):
        make_controller("nonlinear2", VehicleParams(), 250.0).check_rate(250.0)


def test_gain_sets_name_every_controller():
    from fc.control.law_loader import builtin_names

    for name, sets in GAIN_SETS.items():
        assert set(sets) == set(builtin_names()), name


def test_fit_parameter_finds_the_value_that_reaches_the_target():
    value, reached = fit_parameter(lambda x: 10.0 / math.sqrt(x), 0.63, 1.0, 1e6, log=lambda _: None)
    assert math.isclose(reached, 0.63, rel_tol=1e-3)
    assert math.isclose(value, (10.0 / 0.63) ** 2, rel_tol=1e-2)
