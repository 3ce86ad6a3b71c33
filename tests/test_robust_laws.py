"""The robust laws (indi, proposed-robust, cascade) against their derivations (docs/findings.md)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
import tomllib

from fc.control import margins
from fc.control.controllers import make_controller
from fc.control.controllers.cascade import GAINS as CASCADE_GAINS
from fc.control.controllers.cascade import px4_scaled
from fc.control.controllers.proposed_robust import GAINS as ROBUST_GAINS
from fc.control.controllers.proposed_robust import M_D, default_observer_pole
from fc.control.flight_controller import FlightController
from fc.model.signals import hover_state, level_setpoint
from fc.model.vehicle import VehicleParams
from fc.process.profiles import load_profile
from sitl.lockstep import fly
from sitl.plant import Plant

ROOT = Path(__file__).resolve().parents[1]
ROBUST = ("indi", "proposed-robust", "cascade")
RATE_HZ = 250.0


def _hover(law: str, truth: VehicleParams, seconds: float, nominal: VehicleParams | None = None, **gains):
    """Hold 1 m for ``seconds`` at fc's 250 Hz with the nominal vehicle in the law and ``truth`` in
    the plant; the flight record and the controller."""
    nominal = nominal or VehicleParams()
    controller = make_controller(law, nominal, RATE_HZ, **gains)
    fc = FlightController(controller, nominal, RATE_HZ)
    plant = Plant(truth, 1000.0, ground=False, state=hover_state(1.0))
    n = int(seconds * RATE_HZ)
    return fly(plant, fc, np.tile(level_setpoint(1.0), (n, 1))), controller


@pytest.mark.parametrize("law", ROBUST)
@pytest.mark.parametrize("error", [-0.1, 0.1])
def test_thrust_coefficient_error_leaves_no_altitude_offset(law, error):
    """10 % of thrust-coefficient error: after 10 s the altitude is within 2 mm of its target,
    where the paper's law (no integral action) sits e m g / k3 = 16 mm off."""
    v = VehicleParams()
    truth = dataclasses.replace(v, kf=v.kf * (1.0 + error))
    record, _ = _hover(law, truth, 10.0)
    assert record.diverged_reason is None
    offset = abs(-record.state[-1, 2] - 1.0)
    assert offset < 0.002, f"{law}: {offset * 1e3:.2f} mm off after 10 s"
    paper, _ = _hover("proposed", truth, 10.0, k2=0.2)
    assert abs(-paper.state[-1, 2] - 1.0) > 0.01  # the fault the robust laws mend is there


@pytest.mark.parametrize("law", ROBUST)
def test_mass_error_is_removed(law):
    """A vehicle 10 % heavier than its model settles back to its altitude (the integrator's, or
    the observer's, or the increment's work), and does not oscillate doing it."""
    v = VehicleParams()
    record, _ = _hover(law, dataclasses.replace(v, m=v.m * 1.1), 10.0)
    h = -record.state[:, 2]
    assert abs(h[-1] - 1.0) < 0.002
    last_second = h[-int(RATE_HZ) :]
    assert last_second.max() - last_second.min() < 0.002


def test_observer_stays_at_rest_on_the_nominal_model():
    """proposed-robust's hover-thrust observer learns nothing when the model is the truth: the
    law then flies the paper's altitude law (bumpless start, no drift)."""
    record, controller = _hover("proposed-robust", VehicleParams(), 5.0)
    assert abs(controller.memory[M_D]) < 1e-6
    assert np.max(np.abs(-record.state[:, 2] - 1.0)) < 1e-6


def test_observer_learns_the_missing_acceleration():
    """With 10 % less thrust per rotor speed, the observer's d^ converges to the acceleration the
    model misses at hover: the law commands m g / 0.9, of which the rotors give 0.9: -g / 9."""
    v = VehicleParams()
    _, controller = _hover("proposed-robust", dataclasses.replace(v, kf=v.kf * 0.9), 10.0)
    assert controller.memory[M_D] == pytest.approx(-0.1 / 0.9 * v.g, rel=0.02)


def _angular_acceleration_step(vehicle: VehicleParams, truth: VehicleParams, nu: float):
    """INDI with its outer loops off, commanded ``nu`` rad/s^2 about x from t = 0, at 1 kHz."""
    rate = 1000.0
    controller = make_controller("indi", vehicle, rate, att_p=0.0, att_d=0.0, yaw_p=0.0, yaw_d=0.0)
    plant = Plant(truth, 4000.0, ground=False, state=hover_state(1.0))
    sp = np.tile(level_setpoint(1.0), (int(0.15 * rate), 1))
    sp[:, 7] = nu
    record = fly(plant, FlightController(controller, vehicle, rate), sp)
    return record.t, np.gradient(record.state[:, 10], record.t)


def test_indi_inner_loop_is_the_actuator():
    """INDI's derivation: with its actuator model right (20 ms, the plant's) and the filters alike,
    a step in commanded angular acceleration reaches the body as the actuator does: its
    first-order lag after one control tick. With the inertia wrong (the truth's Jx 30 % above the
    model's) only the transient changes: the increment still settles at nu, where a plain
    inversion with the model's Jx would settle at nu / 1.3. Exact where the plant has no
    rate-dependent torque the rotors must outrun (here without rotational drag)."""
    v = dataclasses.replace(VehicleParams(), motor_tau=0.02, krx=0.0, kry=0.0, krz=0.0)
    nu = 20.0
    t, dp = _angular_acceleration_step(v, v, nu)
    expected = nu * (1.0 - np.exp(-np.maximum(t - 0.001, 0.0) / 0.02))
    window = (t > 0.01) & (t < 0.14)
    assert np.max(np.abs(dp[window] - expected[window])) < 0.05 * nu
    t, dp = _angular_acceleration_step(v, dataclasses.replace(v, Jx=v.Jx * 1.3), nu)
    assert dp[window][-1] == pytest.approx(nu, rel=0.02)


def test_indi_with_drag_settles_where_the_derivation_says():
    """With the plant's rotational drag ``k_r Omega`` the law cancels the drag of the rate it
    measures, which the rotors deliver one actuator lag later: the rate grows at ``nu / (1 + k_r
    tau / J)``, 79 % of nu in roll here, not the 64 % without the model term."""
    v = dataclasses.replace(VehicleParams(), motor_tau=0.02)
    nu = 20.0
    _, dp = _angular_acceleration_step(v, v, nu)
    assert dp[-1] == pytest.approx(nu / (1.0 + v.krx * 0.02 / v.Jx), rel=0.03)


def test_proposed_robust_gains_come_from_the_budget():
    """The inner rate is the largest the budget allows (rounded down), the observer's pole is the
    altitude loop's natural rate, and the budget is the study's: its largest delay at level 0.3,
    the larger of its motor lag and the realistic profile's."""
    campaign = tomllib.loads((ROOT / "campaigns" / "robustness.toml").read_text())
    assert pytest.approx(0.3 * campaign["uncertainty"]["delay_s"]) == margins.DELAY_BUDGET_S
    lag = max(0.3 * campaign["uncertainty"]["motor_time_constant_s"], load_profile("realistic").motor_tau)
    assert pytest.approx(lag) == margins.MOTOR_LAG_BUDGET_S
    k1, inner = ROBUST_GAINS["k1"].default, ROBUST_GAINS["inner"].default
    largest = margins.largest_inner_bandwidth(k1)
    assert 0.97 * largest <= inner <= largest
    m = margins.margins(margins.quaternion_loop(inner, k1))
    assert margins.meets_budget(m)
    assert m.delay_margin_s >= 2.0 * margins.DELAY_BUDGET_S
    paper = margins.margins(margins.quaternion_loop(4.0 / VehicleParams().Jx, 4.0))
    assert not margins.meets_budget(paper) and paper.delay_margin_s < 0.003
    assert ROBUST_GAINS["observer"].default == pytest.approx(default_observer_pole(VehicleParams()), rel=0.01)


def test_cascade_gains_are_px4_defaults_scaled_to_this_vehicle():
    for name, value in px4_scaled(VehicleParams()).items():
        assert CASCADE_GAINS[name].default == pytest.approx(value, rel=0.01), name


@pytest.mark.parametrize("law", ROBUST)
def test_nominal_steps_settle_within_the_targets(law):
    """Issue 17's nominal targets at the study's 4 kHz: roll step <= 1.0 s, altitude step <= 3.5 s."""
    from groundstation.scenario import load_scenario
    from groundstation.sim import SimConfig, simulate

    roll = simulate(load_scenario(ROOT / "scenarios" / "roll-45-step.toml"), SimConfig(controller=law))
    alt = simulate(load_scenario(ROOT / "scenarios" / "altitude-step-15s.toml"), SimConfig(controller=law))
    assert 0.0 < roll.metrics["roll"]["settling_time"] <= 1.0
    assert 0.0 < alt.metrics["altitude"]["settling_time"] <= 3.5
    assert math.isfinite(roll.metrics["roll"]["iae"])
