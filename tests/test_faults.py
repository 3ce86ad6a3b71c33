"""Faults of the plant link and of the processes, and the failsafes, with real fc and sitl
processes and a real pymavlink ground station: lockstep never deadlocks, real time fails safe,
a dead process is noticed, nothing is left behind, and the timeouts count vehicle time."""

import contextlib
import os
import signal
import subprocess
import sys
import time

import pytest
from gcs_script import SYNC_S, LiveGcs, ScriptedGcs, fc_process, free_udp_port, mavlink

ALT_HOLD, GUIDED, LAND = 2, 4, 9
FAULTS = ("--drop", "0.05", "--duplicate", "0.1", "--reorder", "0.1", "--delay", "2", "--fault-seed", "3")


def _children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(p) for p in f.read().split()]
    except FileNotFoundError:
        return []


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def _wait_gone(pid: int, timeout: float) -> float | None:
    """Seconds until ``pid`` is gone, or None if it is still there after ``timeout``."""
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        if not _alive(pid):
            return time.monotonic() - start
        time.sleep(0.01)
    return None


def _mode(g) -> int | None:
    hb = g.last("HEARTBEAT")
    return None if hb is None else hb.custom_mode


def test_lockstep_over_a_lossy_reordering_link_flies_to_the_end_without_deadlock():
    with fc_process("--lockstep", "--gcs-sync", str(SYNC_S), *FAULTS) as (_proc, port):
        g = ScriptedGcs(port)
        state = {}

        def step(g, t):
            armed = any(a.result == mavlink.MAV_RESULT_ACCEPTED for a in g.acks(400))
            if not armed and t - state.get("arm_t", -1.0) >= 0.2:  # pre-arm waits for the estimator
                g.command(400, 1)
                state["arm_t"] = t
            elif armed and "takeoff" not in state:
                g.command(22, 0, 0, 0, 0, 0, 0, 2.0)
                state["takeoff"] = t

        g.fly(8.0, step, timeout=120)
        g.close()
    pos = [m for _, m in g.log if m.get_type() == "LOCAL_POSITION_NED"]
    assert pos and -pos[-1].z == pytest.approx(2.0, abs=0.1)
    times = [m.time_boot_ms for _, m in g.log if m.get_type() == "ATTITUDE"]
    assert times == sorted(times)  # vehicle time never went back, whatever the link did
    assert times[-1] >= 7900


def test_real_time_hover_holds_over_a_lossy_reordering_link():
    lossy = ("--drop", "0.2", "--duplicate", "0.2", "--reorder", "0.2", "--delay", "5")
    with fc_process("--profile", "ideal", *lossy) as (_proc, port):
        g = LiveGcs(port)
        g.take_off(2.0)
        start = g.t
        g.run(lambda g: g.t > start + 3.0)
        g.close()
    alts = [-m.z for t, m in g.log if m.get_type() == "LOCAL_POSITION_NED" and t > start]
    assert min(alts) > 1.7 and max(alts) < 2.3
    assert not g.texts_with("no sensor data")


def test_a_sensor_silence_lands_the_vehicle_and_the_flight_recovers_when_data_returns():
    with fc_process("--profile", "ideal") as (proc, port):
        g = LiveGcs(port)
        g.take_off(2.0)
        (plant,) = _children(proc.pid)
        os.kill(plant, signal.SIGSTOP)  # the plant stalls: no frames
        time.sleep(0.6)
        os.kill(plant, signal.SIGCONT)
        g.run(lambda g: bool(g.texts_with("landed")) or bool(g.texts_with("disarmed")), timeout=60)
        g.close()
    critical = [m for _, m in g.log if m.get_type() == "STATUSTEXT" and "no sensor data" in m.text]
    assert critical and critical[0].severity == mavlink.MAV_SEVERITY_CRITICAL
    assert g.texts_with("failsafe: sensors silent")
    assert g.texts_with("sensor data back after")
    assert g.altitude() < 0.2  # landed, in one piece: fc kept flying on its last estimate, then on data


def test_a_killed_plant_is_reported_at_once_and_fc_stops_with_no_orphan():
    with fc_process("--profile", "ideal") as (proc, port):
        g = LiveGcs(port)
        g.run(lambda g: bool(g.texts_with("plant connected")), timeout=60)
        (plant,) = _children(proc.pid)
        os.kill(plant, signal.SIGKILL)
        killed = time.monotonic()
        g.run(lambda g: bool(g.texts_with("plant process killed by SIGKILL")), timeout=10)
        noticed = time.monotonic() - killed
        assert proc.wait(timeout=10) == 2
        g.close()
    assert noticed < 0.2
    assert "plant process killed by SIGKILL; fc stops" in proc.output
    assert not _alive(plant)


@pytest.mark.parametrize("lockstep", [False, True])
def test_a_killed_fc_takes_its_plant_with_it_and_a_new_fc_flies_on_the_same_ports(lockstep):
    port, plant_port = free_udp_port(), free_udp_port()
    mode = ("--lockstep",) if lockstep else ()
    args = (*mode, "--profile", "ideal", "--plant-port", str(plant_port))
    with fc_process(*args, port=port) as (proc, _):
        g = LiveGcs(port)
        g.run(lambda g: bool(g.texts_with("plant connected")), timeout=60)
        (plant,) = _children(proc.pid)
        os.kill(proc.pid, signal.SIGKILL)
        gone = _wait_gone(plant, 5.0)
        g.close()
    assert gone is not None and gone < 1.0
    with fc_process(*args, port=port) as (proc, _):
        g = LiveGcs(port)
        g.run(lambda g: bool(g.texts_with("plant connected")) and g.last("ATTITUDE") is not None, timeout=60)
        (plant,) = _children(proc.pid)
        g.close()
    assert _wait_gone(plant, 5.0) is not None


@pytest.mark.parametrize("speedup", [1, 5])
def test_setpoint_loss_and_gcs_loss_failsafes_count_vehicle_time(speedup):
    with fc_process("--profile", "ideal", "--speedup", str(speedup)) as (_proc, port):
        g = LiveGcs(port)
        g.take_off(2.0, timeout=60)
        stream_end = g.t + 1.0

        def stream(g, t):
            if t < stream_end:
                g.attitude_target(5.0)
                g.last_setpoint_t = t

        g.run(lambda g: _mode(g) == ALT_HOLD and g.t > stream_end, stream, timeout=30)
        (fallback_t, _), *_ = g.texts_with("failsafe: setpoints silent")
        g.heartbeats = False
        quiet_from = g.t
        g.run(lambda g: bool(g.texts_with("failsafe: no GCS heartbeat")), timeout=30)
        (land_t, _), *_ = g.texts_with("failsafe: no GCS heartbeat")
        g.close()
    sp_timeout, gcs_timeout = 1.0, 5.0
    # the client's clock is the newest ATTITUDE: 20 ms of vehicle time, plus delivery
    assert fallback_t - g.last_setpoint_t == pytest.approx(sp_timeout, abs=0.1)
    assert g.last_heartbeat_t <= quiet_from
    assert land_t - g.last_heartbeat_t == pytest.approx(gcs_timeout, abs=0.1)


def test_fault_options_are_checked_before_anything_starts():
    for args, expected in (
        (["--drop", "1.5"], "probability in [0, 1)"),
        (["--delay", "-3"], "milliseconds in [0, 5000]"),
    ):
        out = subprocess.run(
            [sys.executable, "-m", "fc.cli", "--udp", str(free_udp_port()), *args],
            capture_output=True,
            text=True,
            timeout=30,
        )
        assert out.returncode == 2 and expected in out.stderr and "Traceback" not in out.stderr


@pytest.fixture(autouse=True)
def _no_stray_children():
    yield
    with contextlib.suppress(FileNotFoundError):
        assert not _children(os.getpid()) or all(not _alive(p) for p in _children(os.getpid()))
