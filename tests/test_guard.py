"""fc flies a user's law under the guard of a built-in one: a law that returns NaN, raises, overruns
its budget or tumbles the vehicle is replaced within one tick (the envelope's: once its hold time
is up), the ground station is told why in a CRITICAL STATUSTEXT, the trusted law recovers the hover,
and the user's law flies again only when GRD_REARM says so."""

from __future__ import annotations

import pytest
from gcs_script import SYNC_S, ScriptedGcs, fc_process, mavlink

ARM, TAKEOFF = 400, 22
GUIDED = 4
BREAK_S = 6.0  # the law's own clock (its memory restarts at arming): after the takeoff to 2 m
RATE_HZ = 250.0

# A quaternion PD law that flies (its own, not the paper's), broken at BREAK_S by BREAK.
LAW = """
import math
import time

from fc.control.contract import (Gain, altitude, attitude, body_rates, climb_rate, gain_index, gravity,
                                 inertia, mass, quat_product, target_altitude)

NAME = "pd-{kind}"
GAINS = {{"kp": Gain(40.0, "1/s^2", 0.0, 1e3), "kd": Gain(12.0, "1/s", 0.0, 1e3)}}
G = gain_index(GAINS)
MEMORY = 1  # its clock


def tick(state, setpoint, rotor_speeds, gains, memory, dt, vehicle, out):
    memory[0] += dt
    qw, qx, qy, qz = attitude(state)
    ew, ex, ey, ez = quat_product(qw, -qx, -qy, -qz, setpoint[0], setpoint[1], setpoint[2], setpoint[3])
    s = 1.0 if ew >= 0.0 else -1.0
    p, q, r = body_rates(state)
    jx, jy, jz = inertia(vehicle)
    kp, kd = gains[G.kp], gains[G.kd]
    out[1] = jx * (2.0 * kp * s * ex - kd * p)
    out[2] = jy * (2.0 * kp * s * ey - kd * q)
    out[3] = jz * (2.0 * kp * s * ez - kd * r)
    h_error = target_altitude(setpoint) - altitude(state)
    out[0] = mass(vehicle) * (gravity(vehicle) + 4.0 * h_error - 4.0 * climb_rate(state))
    if memory[0] >= {break_s}:
        {broken}
"""
BROKEN = {
    "nan": "out[0] = math.nan",
    "raise": 'raise ValueError("deliberately broken")',
    "sleep": "time.sleep(0.03)",
    "tumble": "out[1] = 1.0  # 133 rad/s^2 of roll: a full turn in 0.3 s",
}
WHY = {
    "nan": "non-finite wrench",
    "raise": "raised ValueError: deliberately broken",
    "sleep": "over its 10.00 ms budget",
    "tumble": "left the envelope (body rate",
}


def _law_file(tmp_path, kind: str):
    path = tmp_path / f"pd_{kind}.py"
    path.write_text(LAW.format(kind=kind, break_s=BREAK_S, broken=BROKEN[kind]))
    return path


def _fly(law, until: float, rearm_at: float | None = None, budget_ms: float = 50.0) -> ScriptedGcs:
    """``law`` in fc (lockstep), armed, taking off to 2 m. The guard's time budget is wall time: a
    loaded host can stretch a microsecond tick past fc's default 2 ms, so only the test of the
    budget (a law that sleeps 30 ms past 10) flies with a tight one."""
    params = law.with_suffix(".params")
    params.write_text(f"GRD_BUDGET_MS {budget_ms}\n")
    clock = ("--lockstep", "--gcs-sync", str(SYNC_S), "--profile", "ideal", "--controller", str(law))
    with fc_process(*clock, params=str(params)) as (_, port):
        g = ScriptedGcs(port)
        state = {"armed": False, "arm_t": -1.0, "took_off": False, "rearmed": False}

        def step(g, t):
            acks = [a for a in g.acks(ARM) if a.result == mavlink.MAV_RESULT_ACCEPTED]
            if not acks and t - state["arm_t"] >= 0.2:
                g.command(ARM, 1)
                state["arm_t"] = t
            if acks and not state["took_off"]:
                g.armed_at = t
                g.command(176, 1, GUIDED)
                g.command(TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0)
                state["took_off"] = True
            if rearm_at is not None and state["took_off"] and not state["rearmed"] and t - g.armed_at >= rearm_at:
                g.mav.param_set_send(1, 1, b"GRD_REARM", 1, mavlink.MAV_PARAM_TYPE_REAL32)
                state["rearmed"] = True

        try:
            g.fly(until, step, timeout=240.0)
        finally:
            g.close()
    return g


def _after_arming(text: str) -> float:
    return float(text.split(" s after arming")[0].rsplit(" ", 1)[1])


def _trips(g: ScriptedGcs) -> list[str]:
    return [s for s in g.statustexts if s.startswith("guard:") and "flies" in s]


@pytest.mark.parametrize("kind", ["nan", "raise", "sleep", "tumble"])
def test_a_broken_user_law_is_replaced_within_a_tick_and_the_trusted_law_recovers_the_hover(
    tmp_path, monkeypatch, kind
):
    if kind == "sleep":  # numba cannot compile time.sleep: this law flies as plain Python
        monkeypatch.setenv("QUADSITL_KERNELS", "python")
    sleep = kind == "sleep"
    g = _fly(_law_file(tmp_path, kind), until=14.0 if sleep else 16.0, budget_ms=10.0 if sleep else 50.0)
    trips = _trips(g)
    assert len(trips) == 1, g.statustexts
    assert WHY[kind] in trips[0] and "proposed flies" in trips[0], trips[0]
    critical = [m for _, m in g.log if m.get_type() == "STATUSTEXT" and m.text.startswith("guard:")]
    assert critical and all(m.severity == mavlink.MAV_SEVERITY_CRITICAL for m in critical)
    at = _after_arming(trips[0])
    if kind == "tumble":  # once out of the envelope (360 deg/s) for GRD_ENV_TIME (0.05 s)
        assert BREAK_S + 0.05 <= at <= BREAK_S + 0.5
    else:  # the tick that broke is the tick that switched
        assert BREAK_S <= at <= BREAK_S + 1.5 / RATE_HZ
    counts = [m.value for _, m in g.log if m.get_type() == "NAMED_VALUE_INT" and m.name == "GRD_TRIPS"]
    assert counts and counts[-1] == 1
    # the trusted law holds the hover at the takeoff's 2 m, level
    late = [(t, -z) for t, z in g.series("LOCAL_POSITION_NED", "z") if t >= g.t - 2.0]
    assert late and all(abs(h - 2.0) < 0.25 for _, h in late), late[-5:]
    roll = [abs(r) for t, r in g.series("ATTITUDE", "roll") if t >= g.t - 2.0]
    assert max(roll) < 0.05


def test_a_tripped_law_stays_off_until_rearmed_and_rearming_restarts_its_memory(tmp_path):
    # the NaN law breaks at its clock's 6 s; re-armed at 9 s after arming its clock restarts from 0, so it
    # flies again (no trip) for 6 s more: one trip in 14 s, then a second at 15 s
    g = _fly(_law_file(tmp_path, "nan"), until=17.5, rearm_at=9.0)
    assert any("re-armed" in s for s in g.statustexts), g.statustexts
    trips = _trips(g)
    assert len(trips) == 2, trips
    assert _after_arming(trips[1]) == pytest.approx(9.0 + BREAK_S, abs=0.1)


def test_a_controller_change_in_flight_is_refused_outside_the_envelope():
    """FC_CTRL (or GRD_REARM) changes in flight only while the vehicle is inside the guard's envelope."""
    from fc.model.frames import euler_to_quat
    from fc.model.signals import hover_state
    from fc.model.vehicle import VehicleParams
    from fc.process.autopilot import Autopilot
    from fc.process.params import ParamTable
    from fc.process.profiles import load_profile

    ap = Autopilot(ParamTable(), VehicleParams(), load_profile("ideal"), log=lambda _: None)
    x = hover_state(2.0)
    ap.truth, ap.armed = x, True
    ap.setpoint[10] = 2.0
    level = dict(ap.params.values, FC_CTRL=1.0)
    assert ap.validate(level) is None
    x[6:10] = euler_to_quat(1.45, 0.0, 0.0)  # 83 deg of roll: past GRD_TILT_MAX's 70
    reason = ap.validate(level)
    assert reason is not None and "tilt 83 deg > 70 deg" in reason
    ap.armed = False
    assert ap.validate(level) is None  # on the ground, disarmed: anything goes


def test_a_gain_set_in_flight_keeps_the_laws_memory_and_a_rearm_restarts_it():
    """A PARAM_SET of a gain rebuilds the laws with the new value but carries the integrators over
    (an integrator emptied in flight is a bump); GRD_REARM is the one change that restarts them."""
    from pathlib import Path

    from fc.control.law_loader import load_law
    from fc.model.vehicle import VehicleParams
    from fc.process.autopilot import Autopilot
    from fc.process.params import ParamTable
    from fc.process.profiles import load_profile

    cascade = load_law(str(Path(__file__).resolve().parents[1] / "examples" / "controllers" / "cascade.py"))
    ap = Autopilot(ParamTable(law=cascade), VehicleParams(), load_profile("ideal"), log=lambda _: None)
    ap.guarded.user.memory[:] = [0.1, -0.2, 0.3, 0.05]
    assert ap.params.set("U_RATE_P", 25.0, armed=True, validate=ap.validate) is None
    ap.apply_params()
    assert ap.guarded.user.gains["rate_p"] == 25.0
    assert list(ap.guarded.user.memory) == [0.1, -0.2, 0.3, 0.05]
    ap.guard.tripped = True
    msg = mavlink.MAVLink_param_set_message(1, 1, b"GRD_REARM", 1.0, mavlink.MAV_PARAM_TYPE_REAL32)
    ap.handle(msg, 1.0)
    assert not ap.guard.tripped and list(ap.guarded.user.memory) == [0.0, 0.0, 0.0, 0.0]
    assert ap.params["GRD_REARM"] == 0.0
