"""The vehicle on a map: with a GPS in its profile, fc sends GPS_RAW_INT and GLOBAL_POSITION_INT
from the plant's fix, says in SYS_STATUS that its GPS is present, enabled and healthy, and sends
HOME_POSITION at arming, so that MAVSDK's takeoff-and-land example, which waits for the global
position and home to be good, flies; without a GPS (realistic-nogps) none of it is claimed."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from gcs_script import ScriptedGcs, fc_process, free_udp_port, mavlink

from fc.model.frames import GPS_ORIGIN
from fc.process.profiles import load_profile
from sitl.sensors import SensorModel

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
    wander = 5 * load_profile("realistic").gps_position_noise / 111_000  # deg: five of the fix's sigmas
    assert p["lat"] == pytest.approx(GPS_ORIGIN[0], abs=wander) and p["lon"] == pytest.approx(
        GPS_ORIGIN[1], abs=2 * wander
    )
    a = steps["altitude"]
    assert abs(a["rel_alt"]) < 0.3 and a["amsl"] == pytest.approx(GPS_ORIGIN[2], abs=0.3)
    assert steps["gps_info"] == {"step": "gps_info", "satellites": 12, "fix": "FIX_3D"}
    # home: where the vehicle stood at its first fix (ArduPilot's), so within the fix's wander too
    assert steps["home"]["lat"] == pytest.approx(GPS_ORIGIN[0], abs=wander)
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
    sigma_e7 = load_profile(profile).gps_position_noise / 111_000 * 1e7  # the fix's wander, in 1e-7 deg
    assert raw.lat == pytest.approx(GPS_ORIGIN[0] * 1e7, abs=5 * sigma_e7)
    assert position.lat == pytest.approx(raw.lat, abs=sigma_e7)  # the same fix, or one 0.1 s apart
    assert abs(position.relative_alt) < 300  # mm: on the ground, the estimate's altitude
    assert position.alt == pytest.approx(GPS_ORIGIN[2] * 1000, abs=300)


def test_the_fix_wanders_with_the_profiles_sigma_and_correlation_time():
    profile = load_profile("realistic")
    model = SensorModel(profile, 9.81, seed=5)
    dt = profile.gps_every / profile.imu_rate_hz
    errors = np.array([model._gps_wander(dt) for _ in range(200_000)])  # 20,000 s of 10 Hz fixes
    sigma = profile.gps_position_noise
    assert errors[:, 0].std() == pytest.approx(sigma, rel=0.05) and errors[:, 1].std() == pytest.approx(sigma, rel=0.05)
    assert errors[:, 2].std() == pytest.approx(1.5 * sigma, rel=0.05)
    lag = round(profile.gps_position_tau / dt)  # one correlation time apart: e^-1
    north = errors[:, 0]
    assert np.corrcoef(north[:-lag], north[lag:])[0, 1] == pytest.approx(math.exp(-1.0), abs=0.05)
