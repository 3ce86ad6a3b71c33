"""Real third-party ground stations against a real fc: MAVProxy (headless, driven by its own
commands through a module) and MAVSDK-Python (mavsdk_grpc, with its bundled mavsdk_server).
A client we wrote would agree with our own mistakes; these do not. Both are test dependencies
(pyproject's `test` extra), so CI runs them."""

import contextlib
import json
import os
import re
import select
import subprocess
import sys
import time
from pathlib import Path

import pytest
from gcs_script import fc_process, free_udp_port

from fc.model.frames import GPS_ORIGIN
from fc.process.params import SPECS
from groundstation.link.tlog import ANSWERS, read_tlog, requests_answered

HERE = Path(__file__).resolve().parent


def _lines_until(proc: subprocess.Popen, done: str, timeout: float) -> list[str]:
    """Lines of ``proc``'s stdout until one contains ``done`` (or the timeout, or its exit)."""
    lines: list[str] = []
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        ready, _, _ = select.select([proc.stdout], [], [], 0.2)
        if not ready:
            if proc.poll() is not None:
                break
            continue
        line = proc.stdout.readline()
        if not line:
            break
        lines.append(line.rstrip("\n"))
        if done in line:
            break
    return lines


@contextlib.contextmanager
def _client(cmd: list[str], cwd: Path, env: dict | None = None):
    proc = subprocess.Popen(
        cmd, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True
    )
    try:
        yield proc
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, 9)  # mavsdk_server and MAVProxy's helpers too
        proc.wait(timeout=10)
        proc.stdout.close()


def _all_answered(tlog) -> dict:
    """What the client asked fc (the tlog of fc's GCS link), each request's row; every one that
    MAVLink answers was answered within 1 s."""
    rows = requests_answered(read_tlog(tlog).messages)
    for row in rows.values():
        if row.kind.split()[0] in ANSWERS:
            assert row.answered == row.count, row
    if os.environ.get("QUADSITL_PRINT_REQUESTS"):  # docs/sitl.md's table of what each client asks
        for row in rows.values():
            print(f"REQUEST {row.kind} x{row.count}: {', '.join(sorted(row.answers)) or 'no answer'}")
    return rows


def test_mavproxy_lists_the_parameters_switches_to_guided_arms_disarms_and_reads_statustext(tmp_path):
    with fc_process("--tlog", str(tmp_path / "fc.tlog")) as (fc, port):  # realistic: a GPS, for the map
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE), os.environ.get("PYTHONPATH", "")])}
        cmd = [
            sys.executable,
            "-m",
            "MAVProxy.mavproxy",
            f"--master=udpin:127.0.0.1:{port}",
            "--non-interactive",
            f"--state-basedir={tmp_path}",
            "--cmd=module load mavproxy_quadsitl_probe",
        ]
        with _client(cmd, tmp_path, env) as mavproxy:
            lines = _lines_until(mavproxy, "PROBE done", timeout=90)
    text = "\n".join(lines)
    # MAVProxy prints its prompt ("GUIDED> ") without a newline, so a probe line may follow it
    probe = [line[line.index("PROBE ") + len("PROBE ") :] for line in lines if "PROBE " in line]
    assert probe and probe[-1] == "done", text
    assert not any(p.startswith("timeout") for p in probe), text
    (params,) = [p for p in probe if p.startswith("params ")]
    have, _, count, _, seconds, _ = params.split()[1:]
    assert int(have) == int(count) == len(SPECS)
    assert float(seconds) < 3.0  # FTP is NAKed to the sender, so MAVProxy asks for the list at once
    assert any(line.split() == ["FC_CTRL", "0.0"] for line in lines), text  # `param show FC_CTRL`
    assert probe.index("mode GUIDED") < probe.index("armed") < probe.index("disarmed")
    assert "statustext armed" in probe and "statustext disarmed" in probe
    assert "fence breach" not in text  # the altitude fence is reported present, enabled and healthy
    assert "Flight battery:   100%" in text  # MAVProxy's battery module, from fc's BATTERY_STATUS
    (position,) = [line for line in lines if "GLOBAL_POSITION_INT {" in line]  # what its map draws
    lat, lon = (int(re.search(rf"\b{k} : (-?\d+)", position).group(1)) for k in ("lat", "lon"))
    assert lat == pytest.approx(GPS_ORIGIN[0] * 1e7, abs=300) and lon == pytest.approx(GPS_ORIGIN[1] * 1e7, abs=500)
    # fc's EKF as MAVProxy shows ArduPilot's: attitude, velocity and position flags; the test ratios' roots below 1
    (ekf,) = [line for line in lines if "EKF_STATUS_REPORT {" in line]
    flags = int(re.search(r"\bflags : (\d+)", ekf).group(1))
    assert flags & 0b111 == 0b111 and not flags & 1024  # attitude, horizontal and vertical velocity; initialised
    names = ("velocity_variance", "compass_variance")
    ratios = [float(re.search(rf"\b{k} : ([0-9.e-]+)", ekf).group(1)) for k in names]
    assert all(0.0 <= r < 1.0 for r in ratios), ekf
    assert "Traceback" not in fc.output
    asked = _all_answered(tmp_path / "fc.tlog")
    assert "PARAM_REQUEST_LIST" in asked and "COMMAND_LONG 400" in asked  # the list, and the arm


def test_mavsdk_connects_reads_telemetry_and_a_parameter_arms_disarms_and_fc_survives_every_action(tmp_path):
    with fc_process("--profile", "ideal", "--tlog", str(tmp_path / "fc.tlog")) as (fc, port):
        cmd = [sys.executable, str(HERE / "mavsdk_probe.py"), str(port), str(free_udp_port())]
        with _client(cmd, tmp_path) as probe:
            lines = _lines_until(probe, '"done"', timeout=150)
        assert fc.poll() is None  # fc is still flying
    events = [json.loads(line) for line in lines if line.startswith("{")]
    steps = {e["step"]: e for e in events if "step" in e}
    actions = {e["action"]: e["result"] for e in events if "action" in e}
    assert "done" in steps, "\n".join(lines)
    assert steps["attitude"]["roll_deg"] == 0.0 or abs(steps["attitude"]["roll_deg"]) < 1.0
    assert steps["param"]["value"] == 4.0  # ATT_K1, a REAL32 parameter
    assert actions["arm"] == "ok" and steps["armed"]["armed"] is True
    assert actions["disarm"] == "ok" and steps["disarmed"]["disarmed"] is True
    assert actions["takeoff"] == "ok" and actions["land"] == "ok"
    assert actions["reboot"] == "UNSUPPORTED" and actions["goto_location"] == "ok"  # flown (GUIDED)
    assert "timeout" not in actions.values()  # every command was answered
    assert "alive" in steps
    asked = _all_answered(tmp_path / "fc.tlog")
    assert "PARAM_REQUEST_READ" in asked and "COMMAND_LONG 512" in asked  # a parameter; REQUEST_MESSAGE
