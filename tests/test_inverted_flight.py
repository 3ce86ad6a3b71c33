"""Past 90 deg of tilt the thrust law keeps attitude authority without driving the vehicle into
the ground (fc/control/altitude.py): a 360 deg pitch flip in 1.2 s loses at most 8 m and recovers."""

from pathlib import Path

import pytest

from groundstation.scenario import load_scenario
from groundstation.sim import SimConfig, simulate

FLIP = Path(__file__).resolve().parents[1] / "scenarios" / "pitch-flip-360.toml"


@pytest.mark.parametrize("controller", ["proposed", "nonlinear3"])
def test_a_360_deg_pitch_flip_loses_at_most_8_m_and_recovers_its_altitude(controller):
    scenario = load_scenario(FLIP)
    result = simulate(scenario, SimConfig(controller=controller))
    assert not result.record.diverged, result.record.diverged_reason
    h = -result.record.state[:, 2]
    start = scenario.initial_altitude
    assert start - h.min() <= 8.0
    assert start - h.min() > 1.0  # it does lose height: the rotors cannot hold it while inverted
    altitude = result.metrics["altitude"]
    assert altitude["settling_time"] is not None and altitude["settling_time"] < scenario.duration - 1.0
    assert abs(h[-1] - start) < 0.05
    pitch_error = result.metrics["attitude"]
    assert pitch_error["settling_time"] is not None
