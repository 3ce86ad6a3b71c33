"""The batched engine (sitl.batch) flies what gcs sim flies: one vehicle with the nominal truth
and still air gives the same metrics to 1e-9, for every controller; and its truths and air do
what they say."""

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fc.model.vehicle import VehicleParams
from groundstation.campaign.engine import fly
from groundstation.scenario import load_scenario
from groundstation.sim import SimConfig, simulate
from sitl.batch.layout import ATTITUDE_CHANNELS, CHANNELS, METRICS

ROOT = Path(__file__).resolve().parents[1]

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


@pytest.mark.parametrize(
    "controller",
    [
        *("proposed", "nonlinear1", "nonlinear2", "nonlinear3", "nonlinear2-derived"),
        *("indi", "proposed-robust", "cascade"),  # the robust laws, with their filters and observers
    ],
)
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
        for name in CHANNELS[ATTITUDE_CHANNELS:]:  # an attitude scenario judges no place
            assert all(v is None for v in batch.channel(b, name).values()), name
        for name in CHANNELS[:ATTITUDE_CHANNELS]:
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
    from fc.model.signals import hover_state
    from sitl.plant import PLANT_STATE_SIZE, advance

    v = VehicleParams()
    state = np.zeros(PLANT_STATE_SIZE)
    state[:13] = hover_state(10.0)
    state[13:] = v.hover_rotor_speed
    vp = v.as_array(wind=(5.0, -2.0, 0.0))
    advance(state, np.full(4, v.hover_rotor_speed), vp, 1e-3, 60_000, False)  # 60 s, tau = m / k_t = 6.5 s
    assert state[3] == pytest.approx(5.0, rel=1e-3) and state[4] == pytest.approx(-2.0, rel=1e-3)
    assert abs(state[5]) < 1e-9  # the vertical balance is untouched by a horizontal wind


def _roll_step(profile: str, seeds: list[int], trace: bool = False, estimator: str = "ekf"):
    s = load_scenario(ROOT / "scenarios" / "roll-45-step.toml")
    v = VehicleParams()
    return fly(
        s, "proposed", v, [v] * len(seeds), 4000.0, noise_seeds=np.array(seeds), profile=profile, trace=trace,
        estimator=estimator,
    )  # fmt: skip


def test_the_realistic_profile_flies_the_controller_on_fcs_estimate_of_the_truth():
    """Sensor noise and biases into fc's estimator, every tick: the truth is then flown a degree
    or so off the target (the estimate's error), not exactly on it as in the ideal profile."""
    ideal = _roll_step("ideal", [1])
    real = _roll_step("realistic", [1, 2, 1], trace=True)
    assert [real.diverged_reason(b) for b in range(3)] == [None] * 3
    a, b, again = (real.channel(i, "roll") for i in range(3))
    assert a == again and a != b  # the noise is the flight's own seed's
    exact = ideal.channel(0, "roll")
    assert exact["iae"] < a["iae"] < 1.3 * exact["iae"]
    assert ideal.channel(0, "altitude")["max_error"] < 1e-3 < real.channel(0, "altitude")["max_error"] < 0.15
    from fc.model.frames import quats_to_euler

    roll = np.degrees(quats_to_euler(np.ascontiguousarray(real.trace[-8000:, 6:10])))[:, 0]
    assert np.abs(roll - 45.0).max() < 2.5  # the last 2 s: held within the estimate's error


def test_one_loop_flies_every_law_and_both_estimators_and_a_stand_in_step_compiles_it():
    """The engine's loop takes the law and the sensing step by their addresses: a flight with the
    stand-in step (what gcs campaign's warm-up compiles aside), then flights of two laws on either
    estimator, are one compiled loop; and the stand-in senses nothing (its estimate stays put)."""
    from sitl.batch.loop import flight_loop
    from sitl.batch.sensing import sensing_stand_in

    s = replace(load_scenario(ROOT / "scenarios" / "roll-45-step.toml"), duration=0.5)
    v = VehicleParams()
    with sensing_stand_in():
        blind = fly(s, "proposed", v, [v], 2000.0, profile="realistic", trace=True)
    flights = [
        fly(s, law, v, [v], 2000.0, profile="realistic", estimator=estimator, trace=True)
        for law in ("proposed", "nonlinear3")
        for estimator in ("ekf", "mahony")
    ]
    loop = flight_loop(True)
    assert len(loop.signatures) == 1, loop.signatures
    # blind, the law flies on the start's estimate (level, at rest) and never sees the roll it makes
    assert blind.channel(0, "roll")["overshoot_pct"] > 100.0
    assert all(f.diverged_reason(0) is None and f.channel(0, "roll")["overshoot_pct"] < 10.0 for f in flights)
    assert flights[0].channel(0, "roll") != flights[1].channel(0, "roll")  # the estimators differ


def test_every_guarded_law_flies_one_loop_and_a_raise_in_its_tick_is_a_trip_on_that_tick(tmp_path):
    """A guarded law's tick is caught in its own compiled try and called through its address, as
    the trusted law's is: two users' laws are one compiled loop; the one that raises after 1 s
    hands the flight to the trusted law on that tick, and the other is never tripped."""
    from test_campaign import RAISING_LAW

    from fc.control.guard import Envelope
    from sitl.batch.loop import flight_loop

    (tmp_path / "gives_up.py").write_text(RAISING_LAW)
    s = replace(load_scenario(ROOT / "scenarios" / "roll-45-step.toml"), duration=1.5)
    v = VehicleParams()
    rate = 4000.0
    raised, steady = (
        fly(s, str(law), v, [v], rate, guard=Envelope())
        for law in (tmp_path / "gives_up.py", ROOT / "bench" / "user_proposed.py")
    )
    assert len(flight_loop(False, True).signatures) == 1
    reason, at = raised.guard_trip(0)
    assert reason.startswith("raised") and 1.0 < at <= 1.0 + 2.0 / rate
    assert raised.diverged_reason(0) is None  # the trusted law flew on
    assert steady.guard_trip(0) is None and steady.channel(0, "roll")["max_error"] == pytest.approx(45.0, abs=0.5)


@pytest.mark.parametrize("estimator", ["ekf", "mahony"])
def test_without_gps_a_sustained_bank_corrupts_the_estimate_and_the_flight_shows_it(estimator):
    """Without GPS neither estimator can tell the bank's sideways acceleration from gravity. The
    complementary filter's estimate is pulled so far that the truth overshoots by 9-10 % (3 % with
    GPS; its IAE grows by 2-5 % only, too little to tell from the seeds' spread); the EKF reads
    gravity more weakly (within 5 % of 1 g, against its own covariance), and over three seeds the
    roll step's median IAE grows by a third."""
    seeds = [4, 5, 6]
    aided = _roll_step("realistic", seeds, estimator=estimator)
    unaided = _roll_step("realistic-nogps", seeds, estimator=estimator)

    def median(batch, metric):
        return np.median([batch.channel(b, "roll")[metric] for b in range(len(seeds))])

    if estimator == "mahony":
        assert median(unaided, "overshoot_pct") > 2.0 * median(aided, "overshoot_pct")
        assert median(unaided, "overshoot_pct") > 3.0 > median(aided, "overshoot_pct")
    else:
        assert median(unaided, "iae") > 1.2 * median(aided, "iae")


def test_the_realistic_engine_flies_what_gcs_sim_profile_realistic_flies():
    """The engine's sensing loop (fc's estimator on the truth's sensors, allocating nothing) against
    ``gcs sim --profile realistic`` (fc's autopilot in process, sitl's sensors, its motor lag and
    latency), both at fc's 250 Hz with fc's gains, the roll step judged on the truth over seeds of
    the sensor noise: the median IAE agrees within 5 %, and both hold the bank within 0.3 deg of
    the target on the truth (fc's complementary filter left 0.8-0.9 deg there). gcs sim's own
    report judges fc's reported (estimated) attitude, so its numbers are not these: the truth is
    compared here."""
    from fc.control.gain_sets import gain_set
    from fc.model.frames import quats_to_euler
    from fc.process.profiles import load_profile
    from groundstation.sim import TRACE_COLUMNS, FcSimConfig, simulate_fc

    s = load_scenario(SCENARIOS / "roll-45-step.toml")
    n, rate = 10, 250.0
    col = {name: i for i, name in enumerate(TRACE_COLUMNS)}
    in_fc = []
    for seed in range(n):
        trace = simulate_fc(s, FcSimConfig(profile="realistic", seed=seed)).trace
        t, ref = trace[:, col["t"]], trace[:, col["roll_ref_deg"]]
        error = np.abs(trace[:, col["roll_deg"]] - ref)
        start = t[np.argmax(ref > 22.5)]  # the step: the scenario's t = 0 (the hold before it tilts a little)
        window = (t >= start) & (t <= start + s.duration)
        in_fc.append((np.trapezoid(error[window], t[window]), error[window][-int(2 * rate) :].mean()))
    profile = load_profile("realistic")
    truth = replace(VehicleParams(), motor_tau=profile.motor_tau)
    latency = np.full(n, profile.actuator_latency_frames / profile.imu_rate_hz)
    batch = fly(
        s,
        "proposed",
        VehicleParams(),
        [truth] * n,
        rate,
        plant_rate_hz=profile.physics_rate_hz,
        delays_s=latency,
        noise_seeds=np.arange(1000, 1000 + n),
        profile="realistic",
        gains=gain_set("realtime", "proposed"),
        trace=True,
    )
    roll = np.degrees(quats_to_euler(np.ascontiguousarray(batch.trace[:, 6:10])))[:, 0]
    engine_iae = np.median([batch.channel(b, "roll")["iae"] for b in range(n)])
    fc_iae, fc_tail = np.median(in_fc, axis=0)
    assert engine_iae == pytest.approx(fc_iae, rel=0.05)
    engine_tail = np.abs(roll[-int(2 * rate) :] - 45.0).mean()
    # the bank's bias that fc's complementary filter left (0.8-0.9 deg) is gone in both: the EKF holds
    # the truth within issue 25's 0.3 deg of the target
    assert fc_tail < 0.3 and engine_tail < 0.3


def test_the_engines_estimator_is_fcs_frame_for_frame():
    """The batched engine's sensing (sitl.batch.sensing._sense: the truth's sensors into fc's EKF) against
    fc's own Estimator fed the very samples the engine drew, every frame for 10 s of a roll step's
    motion: the two filters' memories agree to 1e-9 (relative), the delayed horizon, the rings
    and the output predictor included. One source, compiled once, flies both."""
    from fc.estimation import ekf
    from fc.estimation.estimator import Estimator, SensorFigures
    from fc.model.frames import euler_to_quat
    from fc.model.signals import hover_state
    from fc.process.profiles import load_profile
    from groundstation.campaign.engine import sensing
    from sitl.batch.layout import SENSE_BARO_EVERY, SENSE_ON
    from sitl.batch.sensing import _sense, sensing_scratch, start_sensing
    from sitl.plant import PLANT_STATE_SIZE
    from sitl.sensors import FIELD_ALTITUDE_MSL_M

    profile = load_profile("realistic")
    rate = profile.imu_rate_hz
    sense = sensing("realistic", rate)
    kind = int(sense[SENSE_ON])
    v = VehicleParams()
    vp = v.as_array()
    state = np.zeros(PLANT_STATE_SIZE)
    state[:13] = hover_state(2.0)
    state[13:] = v.hover_rotor_speed
    scratch = np.zeros(sensing_scratch(sense))
    sensed, noise, d = np.zeros((6, 3)), np.zeros(13), np.zeros(13)
    start_sensing(state, sense, scratch, kind, 7)
    fc_side = Estimator(v.g, SensorFigures.of(profile))
    fc_side.memory[ekf.K_H0], fc_side.memory[ekf.K_HAS_H0] = FIELD_ALTITUDE_MSL_M, 1.0  # as the engine's
    fc_side.memory[ekf.K_BARO_N] = ekf.BARO_ORIGIN_SAMPLES
    size = fc_side.memory.size
    worst = 0.0
    for k in range(round(10.0 * rate)):
        t = k / rate
        roll = math.radians(min(max(t - 2.0, 0.0), 1.0) * 30.0)
        state[6:10] = euler_to_quat(roll, 0.0, 0.0)
        state[10] = math.radians(30.0) if 2.0 <= t < 3.0 else 0.0
        _sense(state, vp, v.g, sense, k, 1.0 / rate, scratch, sensed, noise, d, kind)
        has_baro = k % int(sense[SENSE_BARO_EVERY]) == 0
        baro = FIELD_ALTITUDE_MSL_M - state[2] + profile.baro_noise_m * noise[9]
        gps = k % round(rate / profile.gps_rate_hz) == 0
        fc_side.update(
            sensed[0].copy(),
            sensed[1].copy(),
            sensed[2].copy(),
            baro if has_baro else None,
            1.0 / rate,
            sensed[3].copy() if gps else None,
            sensed[5].copy() if gps else None,
        )
        fc_side.drain_events()
        scratch[ekf.K_EVENTS] = 0.0
        ours, theirs = scratch[:size], fc_side.memory
        worst = max(worst, float(np.max(np.abs(ours - theirs) / np.maximum(1.0, np.abs(theirs)))))
    assert worst < 1e-9
    # the data moved the filters: aided, and rolled well away from level (the motion is synthetic: its
    # velocity is held, so the EKF settles between the gyro's 30 deg and the GPS's level flight)
    assert fc_side.memory[ekf.K_AIDING] == 1.0 and math.degrees(2.0 * math.asin(fc_side.q[1])) > 10.0
