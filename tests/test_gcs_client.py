"""The `gcs` vehicle commands against a real fc process."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from gcs_script import fc_process, free_udp_port

from groundstation.link.client import VehicleError

ROLL_STEP = Path(__file__).resolve().parents[1] / "scenarios" / "roll-45-step.toml"

TIMEOUT = 120


def gcs(*args):
    return subprocess.run(
        [sys.executable, "-m", "groundstation.cli", *args], capture_output=True, text=True, timeout=TIMEOUT
    )


def test_no_vehicle_is_a_clear_error():
    out = gcs("status", "--connect", f"udpin:127.0.0.1:{free_udp_port()}", "--timeout", "1")
    assert out.returncode == 1 and "no vehicle heard" in out.stderr and "Traceback" not in out.stderr


def test_demo_flies_a_first_flight_and_the_commands_report_the_vehicles_answers():
    with fc_process("--speedup", "2") as (proc, port):
        connect = ("--connect", f"udpin:127.0.0.1:{port}")
        status = gcs("status", *connect, "--json")
        assert status.returncode == 0, status.stderr
        assert '"mode": "ALT_HOLD"' in status.stdout and '"armed": false' in status.stdout
        refused = gcs("param", "set", "ATT_K2", "100", *connect)
        assert refused.returncode == 1 and "kept 0.2" in refused.stderr and "sampled-data bound" in refused.stderr
        bad_mode = gcs("mode", "FLIP", *connect)
        assert bad_mode.returncode == 1 and "unknown mode 'FLIP'" in bad_mode.stderr
        demo = gcs("demo", *connect, "--altitude", "1.5", "--hold", "3")
        if demo.returncode != 0:
            proc.terminate()
            log, _ = proc.communicate(timeout=10)
            raise AssertionError(f"{demo.stderr}{demo.stdout}\nfc said:\n{log}")
        assert "landed and disarmed" in demo.stdout
        flew = demo.stdout.strip().splitlines()[-1]  # "flew to 1.49 m and held roll 19.3 deg"
        altitude, roll = float(flew.split()[2]), float(flew.split()[-2])
        assert altitude == pytest.approx(1.5, abs=0.1) and roll == pytest.approx(20.0, abs=2.0)


def test_gcs_fly_answers_timesync_so_fc_gcs_sync_flies_the_same_scenario_twice_to_the_bit():
    # fc stops at every barrier until gcs fly answers (unanswered for 10 s, fc exits and gcs fly fails);
    # while fc asks, gcs fly reads each stretch up to its barrier and what it sends goes out with the
    # answer, so every command and setpoint lands at the same vehicle time whatever the wall clock did
    reports = []
    for _ in range(2):
        with fc_process("--lockstep", "--gcs-sync", "0.02", "--profile", "realistic", "--seed", "3") as (proc, port):
            out = gcs("fly", str(ROLL_STEP), "--json", "--connect", f"udpin:127.0.0.1:{port}")
            assert out.returncode == 0, out.stderr
            assert proc.poll() is None  # still flying: every barrier was answered
        reports.append(json.loads(out.stdout))
    assert reports[0]["channels"]["roll"]["iae"] > 1.0  # it flew the step
    assert reports[0]["channels"] == reports[1]["channels"]
    assert reports[0]["events"] == reports[1]["events"]


def test_gcs_goto_flies_to_a_place_at_the_altitude_its_takeoff_reached_and_refuses_one_beyond_the_fence(tmp_path):
    tlog = tmp_path / "goto.tlog"
    with fc_process("--speedup", "2", "--tlog", str(tlog)) as (_, port):
        connect = ("--connect", f"udpin:127.0.0.1:{port}")
        steps = [("param", "set", "FS_GCS_TIMEOUT", "60"), ("arm",), ("takeoff", "3")]
        for step in steps:
            done = gcs(*step, *connect)
            assert done.returncode == 0, done.stderr
        # at once, while it climbs: no --altitude, so it waits for the climb and flies at 3 m
        went = gcs("goto", "8", "-4", *connect)
        assert went.returncode == 0, went.stderr
        there = went.stdout.strip().splitlines()[-1]  # "there: 7.9 m N, -3.8 m E, 3.0 m up"
        north, east, up = (float(word) for word in there.replace(",", "").split()[1::3])
        assert abs(north - 8.0) <= 1.0 and abs(east + 4.0) <= 1.0 and abs(up - 3.0) <= 0.5, went.stdout
        status = json.loads(gcs("status", "--json", *connect).stdout)
        assert status["mode"] == "GUIDED" and abs(status["north_m"] - 8.0) < 1.5 and abs(status["east_m"] + 4.0) < 1.5
        far = gcs("goto", "400", "0", *connect)
        assert far.returncode == 1 and "beyond the fence" in far.stderr and "Traceback" not in far.stderr
        nowhere = gcs("goto", "nan", "0", *connect)
        assert nowhere.returncode != 0 and "finite" in nowhere.stderr and "Traceback" not in nowhere.stderr
        landed = gcs("land", "--wait", *connect)
        assert landed.returncode == 0 and "landed and disarmed" in landed.stdout, landed.stderr
    # the flight's tlog: the refusal (longer than a STATUSTEXT's 50 characters, sent in chunks) is
    # one event, and the plot draws north and east because the vehicle flew to a place
    from groundstation.link.tlog import read_tlog, telemetry_series

    report = gcs("report", str(tlog), "--json", "--plot", str(tmp_path / "goto.png"))
    assert report.returncode == 0, report.stderr
    events = [text for _, text in json.loads(report.stdout)["events"]]
    assert "go to location refused: 400 m from home is beyond the fence (FENCE_RADIUS 300 m)" in events, events
    series = telemetry_series(read_tlog(str(tlog)).messages)
    assert series["horizontal_targeted"].any() and not series["horizontal_targeted"].all()
    assert (tmp_path / "goto.png").stat().st_size > 10_000


def test_a_refusals_reason_is_what_the_vehicle_warned_not_what_else_it_said_meanwhile():
    # `gcs goto 10 0 --altitude 200` right after `gcs takeoff 2` answered "denied: ... above the
    # fence (FENCE_ALT_MAX 100 m); takeoff complete at 2 m; vertical axis: holding the altitude"
    from pymavlink.dialects.v20 import common as mavlink

    from groundstation.link.simulated_vehicle import SimulatedVehicle
    from sitl.inprocess import InProcessVehicle

    v = SimulatedVehicle(InProcessVehicle(profile="ideal", gcs_socket=False))
    parser, packer = mavlink.MAVLink(None), mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    before = len(v.statustexts)
    refused = "go to location refused: altitude 200 m is above the fence (FENCE_ALT_MAX 100 m)"
    texts = [(mavlink.MAV_SEVERITY_WARNING, refused), (mavlink.MAV_SEVERITY_INFO, "takeoff complete at 2 m")]
    for severity, text in texts:
        ident = 7 if len(text) > 50 else 0
        for seq, i in enumerate(range(0, len(text), 50)):  # as fc chunks a long text
            chunk = mavlink.MAVLink_statustext_message(severity, text[i : i + 50].encode(), ident, seq)
            (m,) = parser.parse_buffer(chunk.pack(packer))
            v._take(m)
    assert v.reasons_since(before) == refused
    assert v.reasons_since(before + 1) == "takeoff complete at 2 m"  # nothing warned: all that was said
    with pytest.raises(VehicleError, match="no place this vehicle flies to"):
        v.go_to(1e9, 0.0, 5.0)  # not a traceback from packing a latitude of 9,000 deg


def test_gcs_orbit_circles_a_place_for_the_turns_asked_then_the_vehicle_holds():
    with fc_process("--speedup", "2") as (_, port):
        connect = ("--connect", f"udpin:127.0.0.1:{port}")
        for step in [("param", "set", "FS_GCS_TIMEOUT", "60"), ("arm",), ("takeoff", "3")]:
            done = gcs(*step, *connect)
            assert done.returncode == 0, done.stderr
        went = gcs("orbit", "6", "0", "--radius", "4", "--speed", "1.5", "--turns", "0.25", "--watch", "90", *connect)
        assert went.returncode == 0, went.stderr
        lines = went.stdout.strip().splitlines()
        assert lines[0] == "orbiting 6 m N, 0 m E at 4 m, clockwise" and lines[-1] == "orbit: 90 deg flown, holding"
        watched = [float(line.split()[0]) for line in lines if "m from the centre" in line]
        assert watched and abs(watched[-1] - 4.0) < 1.0, lines  # on the circle by the end (the GPS wanders)
        tight = gcs("orbit", "6", "0", "--radius", "0.5", *connect)
        assert tight.returncode == 1 and "radius 0.5 m is not within 1-1000 m" in tight.stderr
        landed = gcs("land", "--wait", *connect)
        assert landed.returncode == 0, landed.stderr


def _mission_file(path: Path, *rows: tuple) -> Path:
    """A QGC WPL 110 file: home, then ``rows`` of (frame, command, p1, p2, p3, p4, x, y, z)."""
    lines = ["QGC WPL 110", "0\t1\t0\t16\t0\t0\t0\t0\t47.397742\t8.545594\t488\t1"]
    lines += ["\t".join(str(v) for v in (seq, 0, *row, 1)) for seq, row in enumerate(rows, start=1)]
    path.write_text("\n".join(lines) + "\n")
    return path


def test_gcs_mission_uploads_a_file_flies_it_in_auto_to_its_landing_and_again_from_its_start(tmp_path):
    from groundstation.missionfile import read_mission

    north_4m = 47.397742 + 4.0 / 111_194.9  # 4 m north of the origin (fc's sphere: 1 deg = 111.19 km)
    good = _mission_file(
        tmp_path / "hop.waypoints",
        (3, 22, 0, 0, 0, 0, 0, 0, 3),  # takeoff to 3 m
        (3, 16, 0, 0, 0, 0, north_4m, 8.545594, 3),  # a waypoint 4 m north
        (2, 177, 2, 0, 0, 0, 0, 0, 0),  # DO_JUMP to it, no times: a jump's number to renumber on PX4's link
        (3, 21, 0, 0, 0, 0, 0, 0, 0),  # land where it is
    )
    spline = _mission_file(tmp_path / "spline.waypoints", (3, 22, 0, 0, 0, 0, 0, 0, 3), (3, 82, 0, 0, 0, 0, 0, 0, 3))
    with fc_process("--speedup", "2", "--profile", "ideal") as (proc, port):
        connect = ("--connect", f"udpin:127.0.0.1:{port}")
        none = gcs("mission", "fly", *connect)
        assert none.returncode == 1 and "has no mission: gcs mission upload FILE first" in none.stderr, none.stderr
        refused = gcs("mission", "upload", str(spline), *connect)
        assert refused.returncode == 1 and "Traceback" not in refused.stderr
        assert "mission refused at item 2 (SPLINE_WAYPOINT)" in refused.stderr, refused.stderr
        assert "unsupported" in refused.stderr.lower()
        # up on PX4's link (no home item: renumbered), down on ArduCopter's, as QGroundControl would
        up = gcs("mission", "upload", str(good), "--connect", f"udpin:127.0.0.1:{proc.api_port}")
        assert up.returncode == 0 and up.stdout.strip() == "mission uploaded: 4 items", up.stdout + up.stderr
        down = gcs("mission", "download", str(tmp_path / "down.plan"), *connect)
        assert down.returncode == 0, down.stderr
        assert read_mission(tmp_path / "down.plan").items[1:] == read_mission(good).items[1:]
        assert "   2  WAYPOINT 4.0 m N, 0.0 m E, 3.0 m up" in down.stdout.splitlines(), down.stdout
        runs = [gcs("mission", "fly", str(good), *connect), gcs("mission", "fly", *connect)]
        px4 = gcs("mission", "fly", "--connect", f"udpin:127.0.0.1:{proc.api_port}")  # in AUTO.MISSION
        # a QGroundControl plan goes up whole: its mission, and its geofence, which fc enforces
        fenced = tmp_path / "fenced.plan"
        hole = {"circle": {"center": [47.397742, 8.545594], "radius": 10}, "inclusion": False, "version": 1}
        fenced.write_text(json.dumps({
            "fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
            "mission": {"version": 2, "items": [], "plannedHomePosition": [47.397742, 8.545594, 488]},
            "geoFence": {"version": 2, "polygons": [], "circles": [hole]}, "rallyPoints": {"version": 2, "points": []},
        }))  # fmt: skip
        plan_up = gcs("mission", "upload", str(fenced), *connect)
        plan_down = gcs("mission", "download", str(tmp_path / "back.plan"), *connect)
        refused_arm = gcs("arm", *connect)
        cleared = gcs("mission", "clear", *connect)  # the fence too, as QGroundControl's Plan > Clear
        listed = gcs("mission", "download", *connect)
        armed = gcs("arm", *connect)
    for flown in [*runs, px4]:
        lines = flown.stdout.splitlines()
        assert flown.returncode == 0 and lines[-1] == "landed and disarmed: mission flown", flown.stdout + flown.stderr
        said = [line for line in lines if line.startswith("item ")]
        expected = ["item 1: TAKEOFF to 3.0 m", "item 2: WAYPOINT 4.0 m N, 0.0 m E, 3.0 m up"]
        assert said == [*expected, "item 4: LAND where it is, 0.0 m up"], lines
        # arming in GUIDED, then AUTO: each said once by the vehicle (arming starts the mode again, unsaid)
        # (fc's texts number items as the plan was uploaded: here on ArduCopter's link, home 0)
        first = "vehicle: mission: item 1 TAKEOFF"
        assert lines.count("vehicle: mode GUIDED") == (flown is not px4) and lines.count(first) == 1, lines
    assert cleared.returncode == 0 and listed.stdout.strip() == "no mission", listed.stdout + listed.stderr
    assert armed.returncode == 0, armed.stderr  # no fence left
    assert plan_up.returncode == 0 and "fence uploaded: 1 items" in plan_up.stdout, plan_up.stdout + plan_up.stderr
    assert plan_down.returncode == 0 and "1 fence items, 0 rally points" in plan_down.stdout, plan_down.stderr
    assert read_mission(tmp_path / "back.plan").fence == read_mission(fenced).fence  # the whole plan, back
    assert refused_arm.returncode == 1, refused_arm.stdout
    assert "pre-arm: the vehicle is inside the fence's exclusion circle of 10 m" in refused_arm.stderr, refused_arm
