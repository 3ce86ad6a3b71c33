"""`gcs fly`, `record`, `replay` and `report` against a real fc process in real time: a scenario
flown over MAVLink, its tlog written, read back, replayed and judged."""

from __future__ import annotations

import json
import socket
import subprocess
import sys

import pytest
from gcs_script import fc_process, wall_paced

from groundstation.link.tlog import TlogError, flight_report, read_tlog

# the module's flight (`flown`) is one flight in real time, and its tests assert what it did (its
# setpoints at 50 Hz, its settling time): the serial pass flies it (gcs_script.wall_paced); CI's
# crowded pass once let it send 138 setpoints in 4 s, not more than 150
pytestmark = pytest.mark.wall_paced

SCENARIO = """\
name = "roll-20-step"
duration = 4.0
[roll]
shape = "step"
final = 20.0
start = 0.5
"""


def gcs(*args: str, timeout: float = 90.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "groundstation.cli", *args], capture_output=True, text=True, timeout=timeout
    )


@pytest.fixture(scope="module")
def flown(tmp_path_factory):
    """One real-time flight of SCENARIO by `gcs fly --tlog`, then 2 s of `gcs record`.

    The ideal profile: the controller flies on the true state, so the roll channel shows the
    control law's own response, not also the estimator's."""
    d = tmp_path_factory.mktemp("flown")
    scenario = d / "roll-20-step.toml"
    scenario.write_text(SCENARIO)
    with fc_process("--profile", "ideal") as (_, port):
        connect = f"udpin:127.0.0.1:{port}"
        fly = gcs(
            "fly",
            str(scenario),
            "--connect",
            connect,
            "--json",
            "--tlog",
            str(d / "fly.tlog"),
            "--plot",
            str(d / "fly.png"),
        )
        record = gcs("record", str(d / "rec.tlog"), "--connect", connect, "--duration", "2")
    assert fly.returncode == 0, fly.stderr + fly.stdout
    return {"fly": json.loads(fly.stdout), "fly_err": fly.stderr, "tlog": d / "fly.tlog", "record": record, "dir": d}


def test_gcs_fly_flies_the_scenario_and_judges_it_by_the_vehicles_telemetry(flown):
    data = flown["fly"]
    assert data["scenario"] == "roll-20-step" and data["controller"] == "proposed" and data["rate_hz"] == 250
    assert not data["diverged"] and data["start_altitude_m"] == 2.0
    roll = data["channels"]["roll"]
    assert roll["settling_time"] is not None and roll["settling_time"] < 3.0
    assert roll["steady_state_error"] < 0.5 and roll["max_error"] == pytest.approx(20.0, abs=0.5)
    assert data["channels"]["altitude"]["max_error"] < 0.1  # 2 m held through the roll
    assert any(text == "disarmed: landed" for _, text in data["events"])


def test_the_tlog_of_a_flight_gives_the_flights_own_metrics(flown):
    log = read_tlog(flown["tlog"])
    assert log.bad_records == 0
    window = flown["fly"]["window_s"]
    again = flight_report(log.messages, (window[0], window[1]))
    assert again["channels"] == flown["fly"]["channels"]
    sent = [m for _, m in log.messages if m.get_type() == "SET_ATTITUDE_TARGET"]
    assert 150 < len(sent) <= 201  # both directions are logged; one setpoint per 50 Hz ATTITUDE, 4 s


def test_gcs_report_reads_the_tlog(flown):
    out = gcs("report", str(flown["tlog"]), "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    assert data["controller"] == "proposed" and data["bad_records"] == 0
    modes = [mode for _, mode in data["modes"]]
    assert "GUIDED, armed" in modes and "LAND, armed" in modes
    text = gcs("report", str(flown["tlog"]))
    assert text.returncode == 0 and "roll (deg)" in text.stdout and "disarmed: landed" in text.stdout


def test_a_damaged_record_costs_that_record_only(flown, tmp_path):
    """40 zeroed bytes lose exactly the packets they touch (a touched timestamp alone loses
    nothing), wherever they fall: the reader resyncs only on a packet whose CRC checks out."""
    data = flown["tlog"].read_bytes()
    whole = read_tlog(flown["tlog"])
    starts, at = [], 0
    for _, packet in whole.raw:
        starts.append((at + 8, at + 8 + len(packet)))
        at += 8 + len(packet)
    for damage in range(len(data) // 3, len(data) // 3 + 600, 13):
        broken = bytearray(data)
        broken[damage : damage + 40] = bytes(40)
        (tmp_path / "broken.tlog").write_bytes(bytes(broken))
        log = read_tlog(tmp_path / "broken.tlog")
        touched = sum(1 for a, b in starts if a < damage + 40 and b > damage)
        assert log.bad_records >= 1 and len(whole.messages) - len(log.messages) == touched, damage


@pytest.mark.parametrize(
    ("content", "expected"), [(None, "no such file"), (b"# not a tlog\n" * 50, "no MAVLink packets")]
)
def test_a_file_that_is_not_a_tlog_is_a_clear_error(tmp_path, content, expected):
    path = tmp_path / "flight.tlog"
    if content is not None:
        path.write_bytes(content)
    with pytest.raises(TlogError, match=expected):
        read_tlog(path)
    out = gcs("report", str(path))
    assert out.returncode == 2 and expected in out.stderr and "Traceback" not in out.stderr


def test_gcs_replay_sends_every_packet_unchanged(flown):
    log = read_tlog(flown["tlog"])
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as rx:
        rx.bind(("127.0.0.1", 0))
        rx.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 8 << 20)
        rx.settimeout(5.0)
        port = rx.getsockname()[1]
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "groundstation.cli",
                "replay",
                str(flown["tlog"]),
                "--speed",
                "0",
                "--out",
                f"udpout:127.0.0.1:{port}",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        got = []
        try:
            while len(got) < len(log.raw):
                got.append(rx.recv(65535))
        except TimeoutError:
            pass
        finally:
            out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    assert got == [packet for _, packet in log.raw]
    assert f"{len(log.raw)} packets sent" in out


def test_gcs_record_writes_what_the_vehicle_sends(flown):
    rec = flown["record"]
    assert rec.returncode == 0, rec.stderr
    log = read_tlog(flown["dir"] / "rec.tlog")
    kinds = {m.get_type() for _, m in log.messages}
    assert {"HEARTBEAT", "ATTITUDE", "SYS_STATUS"} <= kinds
    stamps = [s for s, _ in log.messages]
    boot = [m.time_boot_ms for _, m in log.messages if m.get_type() == "ATTITUDE"]
    assert stamps == sorted(stamps) and boot == sorted(boot)
    assert 1.5 < (boot[-1] - boot[0]) / 1000 < 2.5 and len(boot) > 60  # 2 s of a 50 Hz stream
    assert not [m for _, m in log.messages if m.get_srcComponent() != 1]  # it listened, it sent nothing


def mavlogdump_attitude(path) -> list[dict[str, str]]:
    """pymavlink's own mavlogdump.py, as a user runs it: ATTITUDE as CSV, one dict per row."""
    out = subprocess.run(
        [sys.executable, "-m", "pymavlink.tools.mavlogdump", "--types", "ATTITUDE", "--format", "csv", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    header, *rows = out.stdout.strip().splitlines()
    names = header.split(",")
    names = [n.removeprefix("ATTITUDE.") for n in names]
    assert names[0] == "timestamp" and "roll" in names
    return [dict(zip(names, row.split(","), strict=True)) for row in rows]


@pytest.mark.parametrize("name", ["fly.tlog", "rec.tlog"])
def test_mavlogdump_reads_every_tlog_the_ground_station_writes(flown, name):
    path = flown["dir"] / name
    rows = mavlogdump_attitude(path)
    ours = [m for _, m in read_tlog(path).messages if m.get_type() == "ATTITUDE"]
    assert len(rows) == len(ours) > 50
    assert [float(r["roll"]) for r in rows] == pytest.approx([m.roll for m in ours], abs=1e-6)


def test_gcs_fly_and_gcs_report_draw_the_flight(flown, tmp_path):
    """The PNGs are real pictures of the flight (size, shape, colour), from both paths."""
    import matplotlib.image

    out = gcs("report", str(flown["tlog"]), "--plot", str(tmp_path / "report.png"))
    assert out.returncode == 0, out.stderr
    for png in (flown["dir"] / "fly.png", tmp_path / "report.png"):
        image = matplotlib.image.imread(png)
        assert image.shape[0] > 1000 and image.shape[1] > 800  # five panels
        assert image[..., :3].std() > 0.05  # lines drawn, not a blank canvas


def test_gcs_report_plot_of_a_file_without_attitude_is_a_clear_error(tmp_path):
    from pymavlink.dialects.v20 import common as mavlink

    from fc.process.link import tlog_record

    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    path = tmp_path / "hb.tlog"
    hb = mavlink.MAVLink_heartbeat_message(2, 0, 0, 0, 0, 3)
    path.write_bytes(b"".join(tlog_record(hb.pack(mav), 1.0 + i) for i in range(3)))
    out = gcs("report", str(path), "--plot", str(tmp_path / "x.png"))
    assert out.returncode == 2 and "no ATTITUDE telemetry to plot" in out.stderr and "Traceback" not in out.stderr


def test_replay_refly_flies_the_recorded_setpoints_again_with_another_controller(flown):
    """The fly tlog's setpoints, flown again by Nonlinear3 against a new fc: both flights judged."""
    with fc_process("--profile", "ideal", "--controller", "nonlinear3") as (_, port):
        out = gcs("replay", str(flown["tlog"]), "--refly", "--connect", f"udpin:127.0.0.1:{port}", "--json")
    assert out.returncode == 0, out.stderr + out.stdout
    doc = json.loads(out.stdout)
    before, after = doc["recorded"], doc["again"]
    assert before["controller"] == "proposed" and after["controller"] == "nonlinear3"
    # the same 20 deg roll step, flown by two laws: both reach it, at their own pace
    for flight in (before, after):
        roll = flight["channels"]["roll"]
        assert roll["max_error"] == pytest.approx(20.0, abs=1.0) and roll["settling_time"] is not None
    assert after["channels"]["roll"]["settling_time"] != pytest.approx(before["channels"]["roll"]["settling_time"])
    text = gcs("replay", str(flown["dir"] / "rec.tlog"), "--refly", "--connect", "udpin:127.0.0.1:9")
    assert text.returncode == 2 and "no ground-station setpoints" in text.stderr  # gcs record sends nothing


@wall_paced
@pytest.mark.parametrize("clock", [("--lockstep",), ("--speedup", "2")])
def test_gcs_fly_flies_a_lockstep_or_sped_up_vehicle_to_the_same_metrics(flown, tmp_path, clock):
    """Paced by the vehicle's clock, heartbeats by it too: the GCS-loss failsafe, which counts
    vehicle time, does not land a vehicle whose clock runs faster than ours."""
    scenario = flown["dir"] / "roll-20-step.toml"
    with fc_process("--profile", "ideal", *clock) as (_, port):
        fly = gcs("fly", str(scenario), "--connect", f"udpin:127.0.0.1:{port}", "--json")
    assert fly.returncode == 0, fly.stderr + fly.stdout
    fast, real = json.loads(fly.stdout), flown["fly"]
    assert not fast["diverged"], fast["diverged_reason"]
    # its clock ran ahead of ours (how far is a benchmark's business, not a test's: bench/bench_sim.py)
    assert fast["real_time_factor"] > 1.0
    for metric in ("settling_time", "iae", "max_error"):  # the commanded channel: within 3 %
        a, b = fast["channels"]["roll"][metric], real["channels"]["roll"][metric]
        assert a == pytest.approx(b, rel=0.03), metric
    # the held altitude: millimetres either way (real time adds its own jitter to them)
    assert fast["channels"]["altitude"]["max_error"] < 0.005 and real["channels"]["altitude"]["max_error"] < 0.005
