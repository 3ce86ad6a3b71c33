"""The batched engine (sitl.batch) flies what gcs sim flies: one vehicle with the nominal truth
and still air gives the same metrics to 1e-9, for every controller; and its truths and air do
what they say."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fc.vehicle import VehicleParams
from groundstation.campaign.engine import fly
from groundstation.scenario import load_scenario
from groundstation.sim import SimConfig, simulate
from sitl.batch import CHANNELS, METRICS

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


@pytest.mark.parametrize("controller", ["proposed", "nonlinear1", "nonlinear2", "nonlinear3", "nonlinear2-derived"])
@pytest.mark.parametrize("scenario", ["roll-45-step.toml", "step-3.toml", "step-4.toml"])
def test_one_nominal_vehicle_in_still_air_gives_gcs_sims_metrics(controller, scenario):
    s = load_scenario(SCENARIOS / scenario)
    sim = simulate(s, SimConfig(controller=controller))
    vehicle = VehicleParams()
    batch = fly(s, controller, vehicle, [vehicle, vehicle], rate_hz=4000.0)
    assert batch.vehicle_steps == 2 * len(sim.record.t)
    for b in range(2):
        assert batch.diverged_reason(b) == (
            None if not sim.record.diverged else f"{sim.record.diverged_reason} at t = {sim.record.diverged_at:.3f} s"
        )
        for name in CHANNELS:
            ours = batch.channel(b, name)
            theirs = sim.metrics[name]
            for m in METRICS:
                if theirs[m] is None:
                    assert ours[m] is None, (name, m)
                else:
                    assert ours[m] == pytest.approx(theirs[m], rel=1e-9, abs=1e-12), (name, m)


def test_a_heavier_truth_than_the_controller_believes_sags_and_recovers():
    s = load_scenario(SCENARIOS / "hover.toml")
    nominal = VehicleParams()
    heavy = replace(nominal, m=nominal.m * 1.3)
    batch = fly(s, "proposed", nominal, [nominal, heavy], rate_hz=4000.0)
    assert batch.channel(0, "altitude")["max_error"] < 1e-6
    assert batch.channel(1, "altitude")["max_error"] > 0.05  # no integrator: a 30 % heavier truth sags


def test_a_steady_wind_carries_a_level_hovering_vehicle_at_the_winds_speed():
    """Wind acts through the drag on the air-relative velocity: with no horizontal control, a
    level vehicle ends up moving with the air."""
    from fc.signals import hover_state
    from sitl.plant import PLANT_STATE_SIZE, advance

    v = VehicleParams()
    state = np.zeros(PLANT_STATE_SIZE)
    state[:13] = hover_state(10.0)
    state[13:] = v.hover_rotor_speed
    vp = v.as_array(wind=(5.0, -2.0, 0.0))
    advance(state, np.full(4, v.hover_rotor_speed), vp, 1e-3, 60_000, False)  # 60 s, tau = m / k_t = 6.5 s
    assert state[3] == pytest.approx(5.0, rel=1e-3) and state[4] == pytest.approx(-2.0, rel=1e-3)
    assert abs(state[5]) < 1e-9  # the vertical balance is untouched by a horizontal wind
