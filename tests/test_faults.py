"""Faults of the plant link and of the processes, and the failsafes, with real fc and sitl
processes and a real pymavlink ground station: lockstep never deadlocks, real time fails safe,
a dead process is noticed, nothing is left behind, and the timeouts count vehicle time."""

import contextlib
import math
import os
import signal
import subprocess
import sys
import time

import pytest
from gcs_script import SYNC_S, LiveGcs, ScriptedGcs, fc_process, free_udp_port, mavlink, wall_paced

from fc.estimation import ekf
from fc.estimation.estimator import BAD_DATA_EVENTS, EVENT_TEXT
from fc.model.frames import GPS_ORIGIN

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


def _arm_then_take_off(altitude: float):
    """A synced flight's step(): arm (again every 0.2 s while a pre-arm check waits for the
    estimator), then take off to ``altitude``."""
    state = {}

    def step(g, t):
        armed = any(a.result == mavlink.MAV_RESULT_ACCEPTED for a in g.acks(400))
        if not armed and t - state.get("arm_t", -1.0) >= 0.2:
            g.command(400, 1)
            state["arm_t"] = t
        elif armed and "takeoff" not in state:
            g.command(22, 0, 0, 0, 0, 0, 0, altitude)
            state["takeoff"] = t

    return step


def test_lockstep_over_a_lossy_reordering_link_flies_to_the_end_without_deadlock():
    with fc_process("--lockstep", "--gcs-sync", str(SYNC_S), *FAULTS) as (_proc, port):
        g = ScriptedGcs(port)
        g.fly(8.0, _arm_then_take_off(2.0), timeout=120)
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


@wall_paced
@pytest.mark.parametrize("speedup", [1, 5])
def test_setpoint_loss_and_gcs_loss_failsafes_count_vehicle_time(speedup, tmp_path):
    # the two failsafes under test at their defaults; the plant's silence stretched by the speedup
    # as fc_process stretches it (at 5x its 0.2 s is 40 ms of wall time: a loaded CI machine's
    # stall landed the vehicle before the test began)
    params = tmp_path / "fc.parm"
    params.write_text(f"FS_SENS_TIMEOUT {min(0.2 * speedup, 5.0):g}\n")
    with fc_process("--profile", "ideal", "--speedup", str(speedup), params=str(params), tolerant=False) as (
        _proc,
        port,
    ):
        g = LiveGcs(port)
        g.take_off(2.0, timeout=60)
        stream_end = g.t + 1.0
        sent, sent_at = [], []

        def stream(g, t):
            if t < stream_end and (not sent_at or t != sent_at[-1]):  # one a vehicle report, 50 Hz
                sent.append(5.0 + 0.01 * len(sent))  # each its own roll, to find when it arrived
                sent_at.append(t)
                g.attitude_target(sent[-1])

        g.run(lambda g: _mode(g) == ALT_HOLD and g.t > stream_end, stream, timeout=30)
        assert g.texts_with("failsafe: setpoints silent")
        g.heartbeats = False
        quiet_from = g.t
        g.run(lambda g: bool(g.texts_with("failsafe: no GCS heartbeat")), timeout=30)
        (land_t, _), *_ = g.texts_with("failsafe: no GCS heartbeat")
        g.close()
    (took_after, took_by), (fell_after, fell_by) = _roll_target_window(g, sent[-1])
    sp_timeout, gcs_timeout = 1.0, 5.0
    # the vehicle's own reports bracket when the last setpoint arrived and when fc fell back to a
    # level ALT_HOLD; a busy machine widens the brackets, never shifts them
    tick = 1.0 / 250  # fc counts the silence in ticks of its loop: an edge may fall a tick either way
    assert fell_after - took_by - tick <= sp_timeout <= fell_by - took_after + tick
    # a bracket that still says something: half the timeout at 1x; a wall stall of the script
    # widens it by the speedup times its length (0.54 s was seen at 5x on a loaded machine)
    assert fell_by - took_after - (fell_after - took_by) < 0.5 * max(1.0, speedup / 2.5)
    assert g.last_heartbeat_t <= quiet_from
    assert land_t - g.last_heartbeat_t == pytest.approx(gcs_timeout, abs=0.1)


def _roll_target_window(g, roll_deg: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """When fc took the setpoint of roll ``roll_deg`` and when it let it go, each as the vehicle
    times (after, by) of the two ATTITUDE_TARGET reports (50 Hz) either side of the change."""
    times, rolls = zip(
        *((m.time_boot_ms / 1000.0, math.degrees(2 * math.atan2(m.q[1], m.q[0])))
          for _, m in g.log if m.get_type() == "ATTITUDE_TARGET"),
        strict=True,
    )  # fmt: skip
    held = [i for i, r in enumerate(rolls) if abs(r - roll_deg) < 0.002]
    assert held and held[0] > 0 and held[-1] + 1 < len(times), f"no ATTITUDE_TARGET around roll {roll_deg} deg"
    first, last = held[0], held[-1]
    return (times[first - 1], times[first]), (times[last], times[last + 1])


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


def _hover_with_sensor_faults(*extra: str, until: float = 40.0, takeoff_m: float = 3.0):
    """A synced lockstep flight that arms, takes off to ``takeoff_m`` and holds it, with fc's
    plant spoiling its samples as ``extra`` says (``--sensor-fault``); returns the ground station
    and fc's process (its output read after it stopped)."""
    with fc_process("--lockstep", "--gcs-sync", str(SYNC_S), *extra) as (proc, port):
        g = ScriptedGcs(port)
        try:
            g.fly(until, _arm_then_take_off(takeoff_m), timeout=240)
            alive = proc.poll() is None
        finally:
            g.close()
    return g, proc, alive


def test_bad_sensor_data_never_ends_fc_nor_reaches_the_law_and_fc_says_what_happened():
    """Issue 25's bad data, in flight at 3 m (sitl's --sensor-fault, through the real plant link):
    a second of NaN accelerometer, an inf gyro, NaN compass and baro, a 50 m GPS jump, the GPS lost
    for 10 s and back, a stuck baro. fc flies on; the truth (SIM_STATE) stays level and near 3 m;
    STATUSTEXT says each, as ArduPilot's "GPS Glitch" does."""
    faults = [
        "nan-accel:8:1",
        "inf-gyro:10:0.5",
        "nan-mag:11:0.5",
        "nan-baro:12:0.5",
        "gps-jump:14:3",
        "gps-loss:20:10",
        "baro-stuck:33:4",
    ]
    g, proc, alive = _hover_with_sensor_faults(*(w for f in faults for w in ("--sensor-fault", f)), until=42.0)
    assert alive, proc.output[-2000:]
    assert "Traceback" not in proc.output and "error" not in proc.output.lower(), proc.output[-2000:]
    truth = [m for t, m in g.log if m.get_type() == "SIM_STATE" and t > 7.0]
    assert truth, "no SIM_STATE"
    # level within 5 deg throughout: GUIDED holds the position now, and leans (3.1 deg here) to hold
    # it on an estimate that a second of bad IMU samples and the GPS's jump and loss disturb
    assert max(abs(m.roll) + abs(m.pitch) for m in truth) < 0.09
    heights = [m.alt - GPS_ORIGIN[2] for m in truth]
    assert min(heights) > 2.0 and max(heights) < 4.0
    said = "\n".join(g.statustexts)
    for bit, text in EVENT_TEXT.items():
        if bit & (BAD_DATA_EVENTS | ekf.EV_GPS_START):
            assert text in said, said


def test_a_nan_truth_on_the_ideal_profile_is_ignored_and_counted():
    """The ideal profile flies on the truth the plant sends (ODOMETRY): a second of NaN in it
    must not reach the law; fc counts it (NAMED_VALUE_INT RJ_SENSOR) and hovers on."""
    g, proc, alive = _hover_with_sensor_faults("--profile", "ideal", "--sensor-fault", "nan-truth:8:1", until=14.0)
    assert alive, proc.output[-2000:]
    counts = [m.value for _, m in g.log if m.get_type() == "NAMED_VALUE_INT" and m.name == "RJ_SENSOR"]
    assert counts and counts[-1] >= 200  # a second of frames at 250 Hz
    pos = [m for _, m in g.log if m.get_type() == "LOCAL_POSITION_NED"]
    assert -pos[-1].z == pytest.approx(3.0, abs=0.1)


def test_fc_reports_its_estimator_as_estimator_status_and_refuses_to_arm_before_it_converges():
    """ESTIMATOR_STATUS from a real fc, read by pymavlink: the EKF's flags and test ratios; and the
    first arming attempt, at once, refused with the reason."""
    with fc_process("--lockstep", "--gcs-sync", str(SYNC_S)) as (_proc, port):
        g = ScriptedGcs(port)
        state = {}

        def step(g, t):
            if "first" not in state and g.t > 0.1:
                g.command(400, 1)
                state["first"] = t

        g.fly(6.0, step, timeout=120)
        g.close()
    (first,) = g.acks(400)
    assert first.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert any("pre-arm:" in text and ("EKF" in text or "estimate" in text) for text in g.statustexts), g.statustexts
    status = [m for t, m in g.log if m.get_type() == "ESTIMATOR_STATUS" and t > 4.0]
    assert status
    last = status[-1]
    wanted = (
        mavlink.ESTIMATOR_ATTITUDE
        | mavlink.ESTIMATOR_VELOCITY_HORIZ
        | mavlink.ESTIMATOR_VELOCITY_VERT
        | mavlink.ESTIMATOR_POS_HORIZ_ABS
        | mavlink.ESTIMATOR_POS_VERT_ABS
    )
    assert last.flags & wanted == wanted and not last.flags & mavlink.ESTIMATOR_GPS_GLITCH
    assert 0.0 <= last.vel_ratio < 1.0 and 0.0 <= last.mag_ratio < 1.0 and 0.0 <= last.pos_vert_ratio < 1.0
    assert 0.0 < last.pos_vert_accuracy < 0.1  # the baro's height, known to centimetres
    assert any(m.get_type() == "EKF_STATUS_REPORT" for _, m in g.log)


def test_a_touchdown_is_felt_by_the_accelerometer_and_the_estimate_lands_with_the_vehicle():
    """LAND from 2 m: the ground stops the vehicle within a frame, the plant's accelerometer reads
    that shock (clipped to its 16 g, as a real one), and fc's estimated altitude stays within 10 cm
    of the truth through the touchdown, until fc disarms on its own."""
    with fc_process("--lockstep", "--gcs-sync", str(SYNC_S)) as (_proc, port):
        g = ScriptedGcs(port)
        climb = _arm_then_take_off(2.0)
        state = {}

        def step(g, t):
            if "land" not in state and any("takeoff complete" in s for s in g.statustexts):
                state["complete"] = state.get("complete", t)
                if t - state["complete"] > 3.0:
                    g.command(21)  # MAV_CMD_NAV_LAND
                    state["land"] = t
            elif "land" not in state:
                climb(g, t)

        g.fly(lambda: "land" in state and g.t > state["land"] + 8.0, step, timeout=180)
        g.close()
    assert any("disarmed" in s for s in g.statustexts), g.statustexts
    assert not any("IMU sample not finite" in s for s in g.statustexts), g.statustexts
    estimated = {m.time_boot_ms: -m.z for _, m in g.log if m.get_type() == "LOCAL_POSITION_NED"}
    worst, last_ms = 0.0, None
    for _, m in g.log:
        stamp = getattr(m, "time_boot_ms", None)
        last_ms = stamp if stamp is not None else last_ms
        if m.get_type() == "SIM_STATE" and last_ms in estimated and last_ms / 1000 > state["land"]:
            worst = max(worst, abs(estimated[last_ms] - (m.alt - GPS_ORIGIN[2])))
    assert 0.0 < worst < 0.1
