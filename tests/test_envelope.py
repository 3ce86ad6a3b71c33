"""The climb limit (fc/control/envelope.py) never touches the paper's steps, and bounds a far jump."""

from pathlib import Path

import numpy as np
import pytest

from fc.control.controllers import make_controller
from fc.control.envelope import limit_climb
from fc.control.flight_controller import FlightController
from fc.model.signals import hover_state, level_setpoint
from fc.model.vehicle import VehicleParams
from groundstation.scenario import load_scenario
from sitl.lockstep import fly
from sitl.plant import Plant

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
RATE = 4000.0


def _fly(controller: str, scenario: str, climb_rate_max: float):
    vehicle = VehicleParams()
    s = load_scenario(SCENARIOS / scenario)
    fc = FlightController(make_controller(controller, vehicle, RATE), vehicle, RATE, climb_rate_max=climb_rate_max)
    plant = Plant(vehicle, RATE, ground=False, state=hover_state(s.initial_altitude))
    return fly(plant, fc, s.setpoints(RATE))


@pytest.mark.parametrize("controller", ["proposed", "nonlinear1", "nonlinear2", "nonlinear3"])
@pytest.mark.parametrize("scenario", ["step-3.toml", "step-4.toml", "ramp-3.toml", "parabola-3.toml"])
def test_the_paper_altitude_cases_fly_exactly_as_without_a_climb_limit(controller, scenario):
    limited = _fly(controller, scenario, 3.0)
    free = _fly(controller, scenario, 1e9)
    assert np.array_equal(limited.state, free.state)


def test_a_far_target_is_handed_to_the_law_at_most_reach_metres_away():
    sp = level_setpoint(60.0)
    sp[11], sp[12] = 0.5, 0.1
    limited = limit_climb(sp, 2.0, 3.0)
    assert limited[10] == 5.0 and limited[11] == 0.0 and limited[12] == 0.0
    assert sp[10] == 60.0  # the caller's setpoint is not changed
    assert limit_climb(sp, 58.0, 3.0) is sp
    assert limit_climb(level_setpoint(-50.0), 2.0, 3.0)[10] == -1.0


@pytest.mark.parametrize("controller", ["proposed", "nonlinear1", "nonlinear2", "nonlinear3"])
def test_every_controller_climbs_to_a_far_target_no_faster_than_the_limit(controller):
    vehicle = VehicleParams()
    rate = 2000.0
    fc = FlightController(make_controller(controller, vehicle, rate), vehicle, rate, climb_rate_max=3.0)
    plant = Plant(vehicle, rate, ground=False, state=hover_state(0.0))
    setpoints = np.tile(level_setpoint(40.0), (int(20 * rate), 1))
    record = fly(plant, fc, setpoints)
    climb = -record.state[:, 5]
    assert not record.diverged
    assert climb.max() <= 3.0 * 1.001
    assert climb.max() > 1.5  # and it does climb at a useful rate
