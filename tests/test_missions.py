"""fc holds no mission (no horizontal loop) and says so at once: the mission protocol's requests
get their answers, not a timeout, from pymavlink and from MAVSDK's own mission plugin."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from gcs_script import ScriptedGcs, fc_process, free_udp_port, mavlink

HERE = Path(__file__).resolve().parent


def _answer(g: ScriptedGcs, kind: str):
    return g.wait_for(kind, timeout=10)


def test_the_mission_protocol_is_answered_at_once_and_addressed_to_the_sender():
    with fc_process("--profile", "ideal") as (_, port):
        g = ScriptedGcs(port)
        try:
            g.wait_for("HEARTBEAT", timeout=60)
            g.mav.mission_request_list_send(1, 1, mavlink.MAV_MISSION_TYPE_FENCE)
            count = _answer(g, "MISSION_COUNT")
            g.mav.mission_count_send(1, 1, 3, mavlink.MAV_MISSION_TYPE_MISSION)
            refused = _answer(g, "MISSION_ACK")
            g.mav.mission_request_int_send(1, 1, 0, mavlink.MAV_MISSION_TYPE_MISSION)
            no_item = g.wait_for("MISSION_ACK", timeout=10, condition=lambda m: m is not refused)
            g.mav.mission_clear_all_send(1, 1, mavlink.MAV_MISSION_TYPE_MISSION)
            cleared = g.wait_for("MISSION_ACK", timeout=10, condition=lambda m: m not in (refused, no_item))
            g.mav.mission_request_list_send(7, 1, mavlink.MAV_MISSION_TYPE_MISSION)  # another vehicle's
            g.mav.mission_request_list_send(1, 1, mavlink.MAV_MISSION_TYPE_MISSION)
            counts = [m for _, m in g.log if m.get_type() == "MISSION_COUNT"]
            g.wait_for("MISSION_COUNT", timeout=10, condition=lambda m: m not in counts)
        finally:
            g.close()
    assert count.count == 0 and count.mission_type == mavlink.MAV_MISSION_TYPE_FENCE
    assert (count.target_system, count.target_component) == (255, 190)  # ScriptedGcs's ids
    assert refused.type == mavlink.MAV_MISSION_UNSUPPORTED
    assert no_item.type == mavlink.MAV_MISSION_INVALID_SEQUENCE
    assert cleared.type == mavlink.MAV_MISSION_ACCEPTED
    assert len([m for _, m in g.log if m.get_type() == "MISSION_COUNT"]) == 2  # not the other vehicle's


def test_mavsdks_mission_plugin_gets_an_empty_mission_and_an_unsupported_upload_not_a_timeout(tmp_path):
    with fc_process("--profile", "ideal") as (fc, port):
        cmd = [sys.executable, str(HERE / "mavsdk_mission_probe.py"), str(port), str(free_udp_port())]
        done = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=180)
        assert fc.poll() is None
    steps = {e["step"]: e for e in map(json.loads, (x for x in done.stdout.splitlines() if x.startswith("{")))}
    assert "done" in steps, done.stdout + done.stderr
    assert steps["download"] == {"step": "download", "result": "ok", "items": 0}
    assert steps["upload"]["result"] == "UNSUPPORTED", steps
    assert steps["clear"]["result"] == "ok", steps
