"""MAVSDK-Python's own examples fly fc on its offboard API port (tests/mavsdk_examples_probe.py):
go-to, a mission with its return, offboard position and velocity (body and NED), RTL and a
geofence, each
ending landed and disarmed where the example should leave the vehicle."""

from __future__ import annotations

import itertools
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
    lines = [json.loads(x) for x in done.stdout.splitlines() if x.startswith("{")]
    steps = {e["step"]: e for e in lines}
    assert "done" in steps and "landed" in steps, done.stdout + done.stderr + fc.output[-3000:]
    steps["fc says"] = fc.output[-3000:]  # in an assertion's message: what the vehicle did
    steps["every"] = lines  # a step said more than once (do_orbit's watch of the turn)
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


def test_mavsdks_do_orbit_example_flies_round_its_centre_facing_it(tmp_path):
    steps = _fly("do_orbit", tmp_path)
    seen = [e for e in steps["every"] if e["step"] == "orbiting"]
    assert len(seen) == 12, steps
    centre = (8.0, 0.0)  # about home, which is where the vehicle armed (the origin, to the GPS's wander)
    for e in seen:
        radius = math.hypot(e["north"] - centre[0], e["east"] - centre[1])
        assert abs(radius - 6.0) < 1.5 and abs(-e["down"] - 4.0) < 0.5, (e, steps["fc says"])
        facing = math.degrees(math.atan2(centre[1] - e["east"], centre[0] - e["north"]))
        assert abs(math.remainder(e["heading"] - facing, 360.0)) < 15.0, e
    bearings = [math.atan2(e["east"] - centre[1], e["north"] - centre[0]) for e in seen]
    # clockwise (the radius is positive) from sample to sample, and well round: half a second of wall
    # time is about 2 s of the vehicle's, 38 deg of a 6 m circle at 2 m/s (not asserted: the wall clock)
    turns = [math.remainder(b - a, 2 * math.pi) for a, b in itertools.pairwise(bearings)]
    assert all(turn > 0.0 for turn in turns) and sum(turns) > math.pi, turns


def test_mavsdks_geofence_example_is_kept_a_go_to_beyond_it_refused_and_a_flight_out_returned(tmp_path):
    steps = _fly("geofence", tmp_path, speedup=2)  # the velocity is streamed at 20 Hz of wall time
    assert steps["goto beyond"]["result"] == "COMMAND_DENIED", steps
    assert 10.0 < steps["breached"]["north"] < 14.0, steps  # the polygon's edge is 11 m north of home
    assert math.hypot(steps["home"]["north"], steps["home"]["east"]) < 1.5, steps
    assert "fence breach: outside the fence's inclusion polygon of 4 vertices" in steps["fc says"], steps
