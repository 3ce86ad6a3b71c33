"""MAVSDK-Python's own examples fly fc on its offboard API port (tests/mavsdk_examples_probe.py):
go-to, a mission with its return, offboard position and velocity (body and NED), and RTL, each
ending landed and disarmed where the example should leave the vehicle."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from gcs_script import fc_process, free_udp_port

HERE = Path(__file__).resolve().parent


def _fly(example: str, tmp_path, speedup: int = 4) -> dict:
    """One example against ``fc --speedup N`` (1 for the examples timed by sleeps: velocity x time)."""
    with fc_process("--speedup", str(speedup)) as (fc, _):
        cmd = [sys.executable, str(HERE / "mavsdk_examples_probe.py"), str(fc.api_port), str(free_udp_port()), example]
        done = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300)
        assert fc.poll() is None
    steps = {e["step"]: e for e in map(json.loads, (x for x in done.stdout.splitlines() if x.startswith("{")))}
    assert "done" in steps and "landed" in steps, done.stdout + done.stderr + fc.output[-3000:]
    steps["fc says"] = fc.output[-3000:]  # in an assertion's message: what the vehicle did
    return steps


@pytest.mark.parametrize(
    ("example", "where", "speedup"),
    [
        ("goto", (10.0, 0.0), 4),
        # about the origin, from where it armed (start); at 2x, as MAVSDK streams its setpoint at
        # 20 Hz of wall time, a 0.5 s stall of a busy machine is FS_SP_TIMEOUT's 1 s
        ("offboard_position_ned", (5.0, 5.0), 2),
        ("offboard_velocity_body", (6.0, 0.0), 1),  # 2 m/s forward (north) for 3 s
        ("offboard_velocity_ned", (0.0, 6.0), 1),  # 2 m/s east for 3 s
    ],
)
def test_a_mavsdk_example_flies_where_it_says(example, where, speedup, tmp_path):
    steps = _fly(example, tmp_path, speedup)
    there = steps["there"]
    start = steps.get("start", {"north": 0.0, "east": 0.0})
    moved = (there["north"] - start["north"], there["east"] - start["east"])
    assert math.dist(moved, where) < 1.5, steps  # the GPS wanders by about a metre (profile realistic)


def test_mavsdks_mission_and_return_to_launch_examples_fly_and_land_home(tmp_path):
    steps = _fly("mission", tmp_path)
    assert steps["progress"]["current"] == steps["progress"]["total"] == 2, steps
    assert math.hypot(steps["home"]["north"], steps["home"]["east"]) < 1.5, steps
    steps = _fly("return_to_launch", tmp_path)
    assert math.hypot(steps["away"]["north"] - 6.0, steps["away"]["east"] + 4.0) < 1.5, steps
    assert math.hypot(steps["home"]["north"], steps["home"]["east"]) < 1.5, steps
