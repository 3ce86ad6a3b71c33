"""The vehicle on a map: with a GPS in its profile, fc sends GPS_RAW_INT and GLOBAL_POSITION_INT
from the plant's fix, says in SYS_STATUS that its GPS is present, enabled and healthy, and sends
HOME_POSITION at arming, so that MAVSDK's takeoff-and-land example, which waits for the global
position and home to be good, flies; without a GPS (realistic-nogps) none of it is claimed."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from gcs_script import ScriptedGcs, fc_process, free_udp_port, mavlink

from fc.model.frames import GPS_ORIGIN

HERE = Path(__file__).resolve().parent
GPS_BIT = mavlink.MAV_SYS_STATUS_SENSOR_GPS


def test_mavsdks_takeoff_and_land_example_waits_for_a_good_global_position_and_home_then_flies(tmp_path):
    with fc_process("--speedup", "2") as (fc, port):  # the default profile: realistic, with GPS
        cmd = [sys.executable, str(HERE / "mavsdk_position_probe.py"), str(port), str(free_udp_port())]
        done = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=240)
        assert fc.poll() is None
    steps = {e["step"]: e for e in map(json.loads, (x for x in done.stdout.splitlines() if x.startswith("{")))}
    assert "done" in steps, done.stdout + done.stderr
    assert steps["health"] == {"step": "health", "global_position_ok": True, "home_ok": True}
    p = steps["position"]
    assert p["lat"] == pytest.approx(GPS_ORIGIN[0], abs=1e-5) and p["lon"] == pytest.approx(GPS_ORIGIN[1], abs=1e-5)
    a = steps["altitude"]
    assert abs(a["rel_alt"]) < 0.3 and a["amsl"] == pytest.approx(GPS_ORIGIN[2], abs=0.3)
    assert steps["gps_info"] == {"step": "gps_info", "satellites": 12, "fix": "FIX_3D"}
    assert steps["home"]["lat"] == pytest.approx(GPS_ORIGIN[0], abs=1e-6)
    b = steps["battery"]  # the plant's full 3S pack, as MAVSDK reads BATTERY_STATUS
    assert 12.0 < b["voltage"] < 12.6 and b["remaining"] == pytest.approx(100.0, abs=1.0)
    assert steps["climbed"]["rel_alt"] > 2.3


@pytest.mark.parametrize(("profile", "has_gps"), [("realistic", True), ("realistic-nogps", False)])
def test_a_profile_without_gps_sends_no_position_and_claims_no_gps(profile, has_gps):
    with fc_process("--lockstep", "--gcs-sync", "0.02", "--profile", profile) as (_, port):
        g = ScriptedGcs(port)
        try:
            g.fly(3.0, lambda g, t: None)
        finally:
            g.close()
    status = g.last("SYS_STATUS")
    assert bool(status.onboard_control_sensors_present & GPS_BIT) == has_gps
    assert bool(status.onboard_control_sensors_health & GPS_BIT) == has_gps
    raw, position = g.last("GPS_RAW_INT"), g.last("GLOBAL_POSITION_INT")
    if not has_gps:
        assert raw is None and position is None
        return
    assert raw.fix_type == 3 and raw.satellites_visible == 12
    assert raw.lat == pytest.approx(GPS_ORIGIN[0] * 1e7, abs=20) and position.lat == raw.lat
    assert abs(position.relative_alt) < 300  # mm: on the ground, the estimate's altitude
    assert position.alt == pytest.approx(GPS_ORIGIN[2] * 1000, abs=300)
