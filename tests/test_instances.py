"""Several vehicles on one host (issue 18, item 6), as PX4's ``-i N`` and ArduPilot's ``-I N``:
``fc --instance N`` is system id N + 1 with a plant of its own, the GCS port shared. One
pymavlink script flies all three at once, and ``gcs --sysid`` picks one of them; MAVSDK's
several-drones pattern flies three on their offboard API ports."""

import contextlib
import json
import subprocess
import sys
import time
from pathlib import Path

import pytest
from gcs_script import fc_process, free_udp_port
from pymavlink import mavutil

mavlink = mavutil.mavlink
VEHICLES = 3
HERE = Path(__file__).resolve().parent


def _gcs(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "groundstation.cli", *args], capture_output=True, text=True, timeout=timeout
    )


def test_three_instances_fly_at_once_from_one_pymavlink_script_and_gcs_picks_one_by_sysid(tmp_path):
    port = free_udp_port()
    # no GCS failsafe: between this script's link and `gcs status` the vehicles hear no ground
    # station for as long as gcs takes to start, which on a busy machine is FS_GCS_TIMEOUT's 5 s
    for n in range(VEHICLES):
        (tmp_path / f"{n}.parm").write_text("FS_GCS_ENABLE 0\n")
    with contextlib.ExitStack() as stack:
        fcs = [
            stack.enter_context(
                fc_process(
                    "--instance",
                    str(n),
                    "--api",
                    str(free_udp_port()),
                    "--profile",
                    "ideal",
                    port=port,
                    params=str(tmp_path / f"{n}.parm"),
                )
            )[0]
            for n in range(VEHICLES)
        ]
        conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
        try:
            altitude: dict[int, float] = {}
            armed: set[int] = set()
            ready: set[int] = set()
            took_off: set[int] = set()
            targets = {s: 1.0 + s for s in range(1, VEHICLES + 1)}  # 2, 3 and 4 m
            end = time.monotonic() + 120
            last_try = 0.0
            while time.monotonic() < end:
                m = conn.recv_match(blocking=True, timeout=0.2)
                now = time.monotonic()
                if now - last_try > 0.5:  # a GCS heartbeat, and the next step for each vehicle
                    last_try = now
                    conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                    for s in sorted(ready - armed):
                        conn.mav.command_long_send(s, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
                    for s in sorted(armed - took_off):
                        conn.mav.command_long_send(s, 1, 22, 0, 0, 0, 0, 0, 0, 0, targets[s])
                if m is None:
                    continue
                s = m.get_srcSystem()
                kind = m.get_type()
                if kind == "HEARTBEAT" and m.get_srcComponent() == 1 and m.system_status != mavlink.MAV_STATE_BOOT:
                    ready.add(s)
                    if m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED:
                        armed.add(s)
                elif kind == "COMMAND_ACK" and m.command == 22 and m.result == mavlink.MAV_RESULT_ACCEPTED:
                    took_off.add(s)
                elif kind == "LOCAL_POSITION_NED":
                    altitude[s] = -m.z
                if len(took_off) == VEHICLES and all(abs(altitude.get(s, 0.0) - h) < 0.05 for s, h in targets.items()):
                    break
        finally:
            conn.close()
        assert sorted(ready) == [1, 2, 3]
        assert {s: round(h, 1) for s, h in altitude.items()} == targets  # each flew its own takeoff
        picked = _gcs("status", "--connect", f"udpin:127.0.0.1:{port}", "--sysid", "2", "--json")
        assert picked.returncode == 0, picked.stderr
        assert json.loads(picked.stdout)["altitude_m"] == pytest.approx(3.0, abs=0.05)
        landed = _gcs("land", "--connect", f"udpin:127.0.0.1:{port}", "--sysid", "3")
        assert landed.returncode == 0, landed.stderr
        missing = _gcs("status", "--connect", f"udpin:127.0.0.1:{port}", "--sysid", "9", "--timeout", "3")
        assert missing.returncode != 0 and "no vehicle with system id 9" in missing.stderr
        assert all(fc.poll() is None for fc in fcs)
    outputs = [fc.output for fc in fcs]
    for n, out in enumerate(outputs):
        assert f"system id {n + 1}" in out and "Traceback" not in out
    assert "mode LAND" in outputs[2] and "mode LAND" not in outputs[1]


def test_mavsdks_multiple_drones_pattern_flies_three_instances_on_their_offboard_api_ports(tmp_path):
    gcs, api = free_udp_port(), [free_udp_port() for _ in range(VEHICLES)]
    with contextlib.ExitStack() as stack:
        fcs = []
        for n in range(VEHICLES):
            params = tmp_path / f"fc{n}.params"  # MAVSDK's set_takeoff_altitude is a PARAM_SET: saved here
            params.write_text("LAND_SPEED 2.0\n")
            fcs.append(
                stack.enter_context(
                    fc_process("--instance", str(n), "--api", str(api[n]), port=gcs, params=str(params))
                )[0]
            )
        probe = subprocess.run(
            [sys.executable, str(HERE / "mavsdk_swarm_probe.py"), str(free_udp_port()), *map(str, api)],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=180,
        )
        assert all(fc.poll() is None for fc in fcs)
    events = [json.loads(x) for x in probe.stdout.splitlines() if x.startswith("{")]
    assert events and events[-1]["step"] == "done", probe.stdout + probe.stderr
    up = {e["vehicle"]: e for e in events if e["step"] == "up"}
    assert {i: round(e["rel_alt"]) for i, e in up.items()} == {0: 2, 1: 3, 2: 4}  # each its own takeoff altitude
    assert {e["mode"] for e in up.values()} <= {"TAKEOFF", "HOLD"}  # PX4's names, from the API link
    assert sorted(e["vehicle"] for e in events if e["step"] == "landed") == [0, 1, 2]
    for n in range(VEHICLES):
        assert "MIS_TAKEOFF_ALT" in (tmp_path / f"fc{n}.params").read_text()
