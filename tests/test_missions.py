"""The mission protocol over a real fc: answers addressed to the sender, ArduCopter's home as item
0 of the GCS link, and MAVSDK's own mission plugin downloads, uploads and clears. (The flights of
missions are in tests/test_navigation.py and tests/test_mavsdk_examples.py.)"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from gcs_script import ScriptedGcs, fc_process, free_udp_port, mavlink

from fc.model.frames import GPS_ORIGIN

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
            request = _answer(g, "MISSION_REQUEST_INT")
            g.mav.mission_clear_all_send(1, 1, mavlink.MAV_MISSION_TYPE_MISSION)
            cleared = _answer(g, "MISSION_ACK")
            g.mav.mission_request_list_send(7, 1, mavlink.MAV_MISSION_TYPE_MISSION)  # another vehicle's
            g.mav.mission_request_list_send(1, 1, mavlink.MAV_MISSION_TYPE_MISSION)
            counts = [m for _, m in g.log if m.get_type() == "MISSION_COUNT"]
            home = g.wait_for("MISSION_COUNT", timeout=10, condition=lambda m: m not in counts)
            g.mav.mission_request_int_send(1, 1, 0, mavlink.MAV_MISSION_TYPE_MISSION)
            item = _answer(g, "MISSION_ITEM_INT")
        finally:
            g.close()
    assert count.count == 0 and count.mission_type == mavlink.MAV_MISSION_TYPE_FENCE
    assert (count.target_system, count.target_component) == (255, 190)  # ScriptedGcs's ids
    assert request.seq == 0 and (request.target_system, request.target_component) == (255, 190)
    assert cleared.type == mavlink.MAV_MISSION_ACCEPTED  # and the upload under way is dropped
    assert home.count == 1 and item.seq == 0  # ArduPilot's item 0: home
    assert (item.x, item.y) == (round(GPS_ORIGIN[0] * 1e7), round(GPS_ORIGIN[1] * 1e7))
    assert len([m for _, m in g.log if m.get_type() == "MISSION_COUNT"]) == 2  # not the other vehicle's


def test_mavsdks_mission_plugin_downloads_home_alone_uploads_a_mission_and_clears_it(tmp_path):
    with fc_process("--profile", "ideal") as (fc, port):
        cmd = [sys.executable, str(HERE / "mavsdk_mission_probe.py"), str(port), str(free_udp_port())]
        done = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=180)
        assert fc.poll() is None
    steps = {e["step"]: e for e in map(json.loads, (x for x in done.stdout.splitlines() if x.startswith("{")))}
    assert "done" in steps, done.stdout + done.stderr
    assert steps["download"] == {"step": "download", "result": "ok", "items": 1}  # home, as ArduPilot's
    assert steps["upload"]["result"] == "ok", steps
    assert steps["clear"]["result"] == "ok", steps
