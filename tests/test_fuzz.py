"""A seeded fuzz of fc's GCS port: 100,000 bad datagrams while the vehicle hovers.

fc runs in lockstep with the ground station in the loop (``--gcs-sync``): at every barrier the
fuzzer sends a batch, and fc reads every datagram that came before the barrier's echo before its
clock moves on, so each one is parsed and handled (fc's GCS_RX counter proves it) at a known
vehicle time. Afterwards the vehicle must hover where it was, with every parameter unchanged,
its loop at rate and its telemetry flowing. Loopback only, bounded in count and time.
"""

import math
import multiprocessing
import socket
from collections import Counter

import pytest
from gcs_script import SYNC_S, LiveGcs, ScriptedGcs, fc_process, mavlink, wall_paced

from fc.process.params import SPECS
from fc.process.refusals import REASONS
from groundstation.fuzz import Fuzzer, flood

DATAGRAMS = 100_000
PER_BARRIER = 125
HOVER_M = 2.0


def _params(g) -> dict[str, float]:
    values = {}
    for _, m in g.log:
        if m.get_type() == "PARAM_VALUE":
            values[m.param_id] = m.param_value
    return values


def _tilt_deg(attitude) -> float:
    return math.degrees(math.acos(max(-1.0, min(1.0, math.cos(attitude.roll) * math.cos(attitude.pitch)))))


def test_100k_bad_datagrams_while_hovering_change_nothing():
    fuzzer = Fuzzer(seed=2026)
    kinds: Counter = Counter()
    state = {"phase": "arm", "arm_t": -1.0}
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)

    def step(g, t):
        phase = state["phase"]
        if phase == "arm":
            if any(a.result == mavlink.MAV_RESULT_ACCEPTED for a in g.acks(400)):
                g.command(22, 0, 0, 0, 0, 0, 0, HOVER_M)
                state["phase"] = "climb"
            elif t - state["arm_t"] >= 0.2:  # pre-arm waits for the estimator
                g.command(400, 1)
                state["arm_t"] = t
        elif phase == "climb" and any("takeoff complete" in s for s in g.statustexts):
            state.update(phase="settle", t=t)
        elif phase == "settle" and t - state["t"] > 2.0:
            g.mav.param_request_list_send(1, 1)
            state.update(phase="before", t=t)
        elif phase == "before" and t - state["t"] > 1.0:
            state.update(phase="fuzz", sent=0, start=t, params=_params(g), address=next(iter(g.conn.clients)))
        elif phase == "fuzz":
            # a ground station in GUIDED keeps streaming its setpoints (level, at 2 m) through it all
            g.mav.set_attitude_target_send(0, 1, 1, 0b111, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.5)
            g.mav.set_position_target_local_ned_send(0, 1, 1, 1, 0b110111111011, 0, 0, -HOVER_M, *[0] * 8)
            for _ in range(min(PER_BARRIER, DATAGRAMS - state["sent"])):
                kind, data = fuzzer.datagram()
                kinds[kind] += 1
                sock.sendto(data, state["address"])
            state["sent"] += PER_BARRIER
            if state["sent"] >= DATAGRAMS:
                state.update(phase="after", end=t)
        elif phase == "after" and t - state["end"] > 2.0:
            g.mav.param_request_list_send(1, 1)
            state.update(phase="read", t=t)
        elif phase == "read" and t - state["t"] > 1.0:
            state["phase"] = "done"

    with fc_process("--lockstep", "--gcs-sync", str(SYNC_S)) as (proc, port):
        g = ScriptedGcs(port)
        try:
            g.fly(lambda: state["phase"] == "done", step, timeout=600)
        finally:
            g.close()
            sock.close()

    assert sum(kinds.values()) == DATAGRAMS and len(kinds) == len(fuzzer.kinds)
    assert "Traceback" not in proc.output
    counters = {m.name: m.value for _, m in g.log if m.get_type() == "NAMED_VALUE_INT"}
    assert counters["GCS_RX"] >= DATAGRAMS  # every datagram was read (and the client's own besides)
    assert "RJ_ERROR" not in counters  # no handler raised
    assert counters["RJ_FRAME"] > 0.3 * DATAGRAMS
    share = DATAGRAMS // len(fuzzer.kinds)  # datagrams of each kind
    assert counters["RJ_ATT_Q"] >= share and counters["RJ_FENCE"] > DATAGRAMS / 30  # in GUIDED throughout
    assert counters["RJ_ATT_T"] >= share and counters["RJ_CMD"] >= share  # every bad thrust and crossed mode
    assert counters["RJ_POS"] >= 0.7 * share  # bad horizontal targets (beyond FENCE_RADIUS: RJ_FENCE)
    texts = [m.text for t, m in g.log if m.get_type() == "STATUSTEXT" and state["start"] <= t <= state["end"]]
    assert texts and not any(text.startswith("mode ") for text in texts)  # no mode change either
    flown = [m for t, m in g.log if t >= state["start"]]
    altitudes = [-m.z for m in flown if m.get_type() == "LOCAL_POSITION_NED"]
    tilts = [_tilt_deg(m) for m in flown if m.get_type() == "ATTITUDE"]
    assert max(abs(h - HOVER_M) for h in altitudes) < 0.3
    assert max(tilts) < 5.0
    assert _params(g) == state["params"] and len(state["params"]) == len(SPECS)
    loop = [m.value for m in flown if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "LOOP_HZ"]
    assert loop[-1] == pytest.approx(250.0, rel=0.01)
    after = [m for t, m in g.log if t > state["end"] + 1.0 and m.get_type() == "ATTITUDE"]
    assert len(after) > 50  # telemetry still flows at 50 Hz


@wall_paced
def test_a_flood_in_real_time_neither_moves_the_vehicle_nor_floods_the_ground_station():
    """The short form of bench/bench_flood.py (whose figures are in docs/reliability.md)."""
    seconds, rate = 3.0, 20_000.0
    with fc_process("--profile", "ideal") as (_proc, port):
        g = LiveGcs(port)
        g.take_off(HOVER_M)
        start, first, first_text = g.t, len(g.log), len(g.statustexts)
        with multiprocessing.get_context("spawn").Pool(1) as pool:
            sent = pool.apply_async(flood, (next(iter(g.conn.clients)), rate, seconds, 5))
            g.run(lambda g: sent.ready(), timeout=60)
            assert sent.get() >= rate * seconds
        flooded = g.t - start
        g.run(lambda g: g.t > start + flooded + 1.0)
        g.close()
    during = g.log[first:]
    texts = g.statustexts[first_text:]
    altitudes = [-m.z for _, m in during if m.get_type() == "LOCAL_POSITION_NED"]
    attitudes = [m for _, m in during if m.get_type() == "ATTITUDE"]
    assert max(abs(h - HOVER_M) for h in altitudes) < 0.3
    assert max(_tilt_deg(m) for m in attitudes) < 5.0
    assert len(attitudes) > 0.8 * 50 * (flooded + 1.0)  # telemetry kept flowing at its 50 Hz
    # at most one per reason per second (and the first at once), not one per datagram
    assert len(texts) <= len(REASONS) * (flooded + 2.0) and len(texts) < rate * seconds / 500
    counters = {m.name: m.value for _, m in during if m.get_type() == "NAMED_VALUE_INT"}
    assert counters["RJ_FRAME"] > 1000 and "RJ_ERROR" not in counters


def test_the_plant_links_samples_fuzzed_never_end_the_autopilot_nor_put_a_nan_in_its_estimate():
    """Issue 25: no field of any plant-link message may end fc or reach the law. For 20 s on the
    ground, a third of the frames have one field of one of their messages (HIL_SENSOR, HIL_GPS,
    ODOMETRY, BATTERY_STATUS) replaced by a bad value (NaN, inf, 3.4e38... for a float; the
    extremes of 32 bits for an integer, a fix's latitude say), seeded. The
    autopilot's handlers never raise, its telemetry still goes out, the estimator never holds a
    NaN, and 8 s after the fuzz stops it has converged again (the pre-arm check passes)."""
    import numpy as np

    from groundstation.fuzz import BAD_FLOATS
    from sitl.inprocess import InProcessVehicle

    v = InProcessVehicle(profile="realistic", seed=4, gcs_socket=False)
    rng = np.random.default_rng(25)
    real = v.plant.frame_messages
    spoilt: Counter = Counter()

    def fuzzed(stamp):
        messages = list(real(stamp))
        if v.t < 20.0 and rng.random() < 1 / 3:
            msg = messages[rng.integers(len(messages))]
            fields = [f for f in msg.fieldnames if isinstance(getattr(msg, f), (float, int))]
            if fields:
                name = fields[rng.integers(len(fields))]
                if isinstance(getattr(msg, name), float):
                    bad = float(BAD_FLOATS[rng.integers(len(BAD_FLOATS))])
                else:
                    bad = int(rng.choice([2**31 - 1, -(2**31), 32767, -32768, 0]))
                setattr(msg, name, bad)
                spoilt[f"{msg.get_type()}.{name}"] += 1
        return tuple(messages)

    v.plant.frame_messages = fuzzed
    worst = 0
    while v.t < 28.0:
        v.run(0.5)
        assert np.all(np.isfinite(v.autopilot.estimator.memory)), v.t
        worst = max(worst, len(v.sent))
    assert len(spoilt) > 20 and sum(spoilt.values()) > 1000  # many fields, every message kind
    assert {k.split(".")[0] for k in spoilt} >= {"HIL_SENSOR", "HIL_GPS", "ODOMETRY"}
    assert v.autopilot.refusals.total("RJ_ERROR") == 0
    assert v.autopilot.estimator.not_converged() is None
    assert v.messages("ATTITUDE")[-1].time_boot_ms > 27_000  # telemetry to the end
