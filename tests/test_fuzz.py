"""A seeded fuzz of fc's GCS port: 100,000 bad datagrams while the vehicle hovers.

fc runs in lockstep with the ground station in the loop (``--gcs-sync``): at every barrier the
fuzzer sends a batch, and fc reads every datagram that came before the barrier's echo before its
clock moves on, so each one is parsed and handled (fc's GCS_RX counter proves it) at a known
vehicle time. Afterwards the vehicle must hover where it was, with every parameter unchanged,
its loop at rate and its telemetry flowing. Loopback only, bounded in count and time.
"""

import math
import socket
from collections import Counter

import pytest
from gcs_script import SYNC_S, ScriptedGcs, fc_process, mavlink

from fc.params import SPECS
from groundstation.fuzz import Fuzzer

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
