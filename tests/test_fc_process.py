"""fc and sitl as real processes, flown by a real pymavlink ground station."""

import math
import os
import select
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest
from gcs_script import SYNC_S, ScriptedGcs, fc_process, free_udp_port, mavlink

from fc.process.inputs import signing_key

ARM, TAKEOFF, LAND = 400, 22, 21
ALT_HOLD, GUIDED, LAND_MODE = 2, 4, 9
SYNCED = ("--lockstep", "--gcs-sync", str(SYNC_S))


def _armer(g, t):
    """Arm, retrying every 0.2 s until accepted (pre-arm checks wait for the estimator)."""
    if not g.armed_ok and t - g.arm_tried >= 0.2:
        g.command(ARM, 1)
        g.arm_tried = t


def _ack_ok(g, command):
    return any(a.result == mavlink.MAV_RESULT_ACCEPTED for a in g.acks(command))


def _flight_script(roll_deg=20.0, hold_s=4.0, takeoff_m=2.0, stop_stream_at=None):
    """Arm, take off, hold a roll target streamed at 50 Hz, then land; returns step()."""
    state = {"phase": "arm", "t_phase": 0.0}

    def step(g, t):
        if not hasattr(g, "armed_ok"):
            g.armed_ok, g.arm_tried = False, -1.0
            g.mav.param_request_list_send(1, 1)
        g.armed_ok = g.armed_ok or _ack_ok(g, ARM)
        phase = state["phase"]
        if phase == "arm":
            _armer(g, t)
            if g.armed_ok:
                g.command(TAKEOFF, 0, 0, 0, 0, 0, 0, takeoff_m)
                state.update(phase="climb", t_phase=t)
        elif phase == "climb":
            pos = g.last("LOCAL_POSITION_NED")
            if pos is not None and -pos.z > takeoff_m - 0.05 and t - state["t_phase"] > 1.0:
                state.update(phase="hold", t_phase=t)
                g.hold_t = t
        elif phase == "hold":
            if stop_stream_at is None or t - state["t_phase"] < stop_stream_at:
                g.attitude_target(roll_deg)
                g.last_setpoint_t = t
            if t - state["t_phase"] >= hold_s:
                g.command(LAND)
                state.update(phase="land", t_phase=t)
        g.phase = state["phase"]
        g.phase_t = state["t_phase"]

    return step


@pytest.fixture
def synced_flight():
    flights = []

    def run(until, step, *extra, params=None):
        ctx = fc_process(*SYNCED, *extra, params=params)
        proc, port = ctx.__enter__()
        flights.append(ctx)
        g = ScriptedGcs(port)
        try:
            g.fly(until, step)
        finally:
            g.close()
        return g, proc

    yield run
    for ctx in flights:
        ctx.__exit__(None, None, None)


def test_a_client_lists_parameters_arms_takes_off_holds_20_deg_roll_lands_and_disarms(synced_flight):
    step = _flight_script()
    g, _ = synced_flight(25.0, step)
    names = {m.param_id for _, m in g.log if m.get_type() == "PARAM_VALUE"}
    assert {
        "FC_CTRL",
        "ATT_K1",
        "ATT_K2",
        "ALT_K3",
        "ALT_K4",
        "FC_RATE_HZ",
        "FS_SP_TIMEOUT",
        "FS_GCS_TIMEOUT",
        "N1_Q_ATT",
        "N2_C1",
        "N3_GAMMA",
    } <= names
    assert _ack_ok(g, ARM) and _ack_ok(g, TAKEOFF) and _ack_ok(g, LAND)
    alt = g.series("LOCAL_POSITION_NED", "z")
    assert max(-z for _, z in alt) == pytest.approx(2.0, abs=0.15)
    hold_end = max(t for t, _ in alt if t <= g.phase_t) if g.phase == "land" else None
    assert hold_end is not None, "the script never reached LAND"
    rolls = [math.degrees(r) for t, r in g.series("ATTITUDE", "roll") if hold_end - 1.0 <= t <= hold_end]
    assert rolls and abs(sum(rolls) / len(rolls) - 20.0) < 1.5
    final = g.last("HEARTBEAT")
    assert not final.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED  # landed and disarmed itself
    assert any("landed" in s for s in g.statustexts)
    assert -alt[-1][1] < 0.2


def test_setpoint_stream_loss_falls_back_to_alt_hold_within_the_timeout(synced_flight):
    step = _flight_script(hold_s=6.0, stop_stream_at=2.0)
    g, _ = synced_flight(20.0, step)
    stopped = g.last_setpoint_t
    switched = [t for t, m in g.log if m.get_type() == "STATUSTEXT" and "setpoints silent" in m.text]
    assert switched, "never fell back to ALT_HOLD"
    # FS_SP_TIMEOUT = 1 s after the last setpoint, and within the 0.5 s margin
    assert 1.0 <= switched[0] - stopped <= 1.0 + 0.5
    after = [m.custom_mode for t, m in g.log if m.get_type() == "HEARTBEAT" and switched[0] < t < switched[0] + 1.5]
    assert after and all(mode == ALT_HOLD for mode in after)


def test_gcs_heartbeat_loss_while_armed_lands(synced_flight):
    state = {}

    def step(g, t):
        if not hasattr(g, "armed_ok"):
            g.armed_ok, g.arm_tried = False, -1.0
        g.armed_ok = g.armed_ok or _ack_ok(g, ARM)
        if not g.armed_ok:
            _armer(g, t)
        elif "t_armed" not in state:
            state["t_armed"] = t
            g.command(TAKEOFF, 0, 0, 0, 0, 0, 0, 1.0)
        elif t - state["t_armed"] > 3.0:
            g.heartbeats = False

    g, _ = synced_flight(14.0, step)
    assert any("no GCS heartbeat" in s for s in g.statustexts)
    assert any(m.custom_mode == LAND_MODE for _, m in g.log if m.get_type() == "HEARTBEAT")


def test_a_refused_parameter_keeps_its_old_value_and_says_why(synced_flight):
    def step(g, t):
        if t == 0.0 or not hasattr(g, "sent"):
            g.sent = True
            g.mav.param_set_send(1, 1, b"ATT_K2", 100.0, mavlink.MAV_PARAM_TYPE_REAL32)
            g.mav.param_set_send(1, 1, b"FS_SP_TIMEOUT", 2.5, mavlink.MAV_PARAM_TYPE_REAL32)
            g.mav.param_set_send(1, 1, b"FC_CTRL", 99, mavlink.MAV_PARAM_TYPE_REAL32)  # no such law

    g, _ = synced_flight(0.5, step)
    values = {}
    for _, m in g.log:
        if m.get_type() == "PARAM_VALUE":
            values.setdefault(m.param_id, []).append(m.param_value)
    assert values["ATT_K2"][-1] == pytest.approx(0.2)  # the old value
    assert values["FS_SP_TIMEOUT"][-1] == pytest.approx(2.5)  # an accepted one
    assert values["FC_CTRL"][-1] == 0
    assert any("ATT_K2 refused" in s for s in g.statustexts)
    joined = " ".join(g.statustexts)
    assert "sampled-data bound" in joined


def test_parameters_persist_to_the_params_file(synced_flight, tmp_path):
    path = tmp_path / "fc.parm"

    def step(g, t):
        if not hasattr(g, "sent"):
            g.sent = True
            g.mav.param_set_send(1, 1, b"FS_GCS_TIMEOUT", 7.0, mavlink.MAV_PARAM_TYPE_REAL32)

    synced_flight(0.3, step, params=str(path))
    assert "FS_GCS_TIMEOUT 7" in path.read_text()
    g, _ = synced_flight(0.1, lambda g, t: g.mav.param_request_read_send(1, 1, b"FS_GCS_TIMEOUT", -1), params=str(path))
    assert g.last("PARAM_VALUE").param_value == pytest.approx(7.0)


def _telemetry(g):
    keep = ("ATTITUDE", "LOCAL_POSITION_NED", "SERVO_OUTPUT_RAW", "HEARTBEAT")
    return [
        (m.get_type(), tuple(v for k, v in m.to_dict().items() if k != "mavpackettype"))
        for _, m in g.log
        if m.get_type() in keep
    ]


def test_two_lockstep_runs_of_the_same_commands_give_identical_telemetry(synced_flight):
    runs = []
    for _ in range(2):
        g, _ = synced_flight(10.0, _flight_script(roll_deg=15.0, hold_s=2.0, takeoff_m=1.0))
        runs.append(_telemetry(g))
    assert len(runs[0]) > 500
    assert runs[0] == runs[1]


def test_commands_are_acknowledged_and_unknown_ones_unsupported(synced_flight):
    def step(g, t):
        if not hasattr(g, "sent"):
            g.sent = True
            g.command(31010)  # MAV_CMD_USER_1: not ours
            g.command(511, 30, 100000)  # ATTITUDE every 100 ms
            g.command(512, 148)  # AUTOPILOT_VERSION, once
            g.command(176, 1, 99)  # an unknown mode
            g.mav.command_long_send(1, 0, 176, 0, 1, GUIDED, 0, 0, 0, 0, 0)  # component 0: broadcast

    g, _ = synced_flight(2.0, step)
    results = {a.command: a.result for _, a in g.log if a.get_type() == "COMMAND_ACK"}
    assert results[31010] == mavlink.MAV_RESULT_UNSUPPORTED
    assert results[511] == mavlink.MAV_RESULT_ACCEPTED and results[512] == mavlink.MAV_RESULT_ACCEPTED
    assert g.last("AUTOPILOT_VERSION") is not None
    assert [a.result for _, a in g.log if a.get_type() == "COMMAND_ACK" and a.command == 176] == [
        mavlink.MAV_RESULT_DENIED,
        mavlink.MAV_RESULT_ACCEPTED,
    ]
    late = [m for t, m in g.log if m.get_type() == "ATTITUDE" and m.time_boot_ms > 500]
    span = (late[-1].time_boot_ms - late[0].time_boot_ms) / 1000.0
    assert (len(late) - 1) / span == pytest.approx(10.0, rel=0.15)


def test_fc_sends_its_first_heartbeat_to_the_gcs_port_quickly_in_real_time():
    with fc_process() as (_proc, port):
        g = ScriptedGcs(port)
        start = time.monotonic()
        hb = g.wait_for("HEARTBEAT", timeout=10)
        assert time.monotonic() - start < 5
        assert hb.type == mavlink.MAV_TYPE_QUADROTOR and hb.custom_mode == ALT_HOLD
        assert hb.base_mode & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        g.mav.timesync_send(0, 12345)
        ts = g.wait_for("TIMESYNC", condition=lambda m: m.ts1 == 12345 and m.tc1 != 0)
        assert ts.tc1 > 0
        g.close()


def _children(pid):
    try:
        with open(f"/proc/{pid}/task/{pid}/children") as f:
            return [int(p) for p in f.read().split()]
    except FileNotFoundError:
        return []


def _alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    with open(f"/proc/{pid}/stat") as f:
        return f.read().split()[2] != "Z"


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_a_signal_stops_fc_and_its_plant(sig):
    with fc_process() as (proc, port):
        g = ScriptedGcs(port)
        g.wait_for("HEARTBEAT", timeout=10)
        g.wait_for("STATUSTEXT", timeout=10, condition=lambda m: "plant connected" in m.text)
        kids = _children(proc.pid)
        assert kids
        proc.send_signal(sig)
        assert proc.wait(timeout=10) == 0
        end = time.monotonic() + 5
        while any(_alive(k) for k in kids) and time.monotonic() < end:
            time.sleep(0.05)
        assert not any(_alive(k) for k in kids)
        g.close()


def _mapped_files(pid: int) -> str:
    with open(f"/proc/{pid}/maps") as f:
        return f.read()


def test_fc_and_its_plant_fly_without_numba_in_memory():
    """The processes run the ahead-of-time kernels (fc/kernels/jit.py): numba and LLVM would cost them
    about 125 MB resident each. A lazily imported numba would show up as its libraries here."""
    with fc_process("--lockstep", "--gcs-sync", "0.5") as (proc, port):
        g = ScriptedGcs(port)
        g.wait_for("STATUSTEXT", timeout=10, condition=lambda m: "plant connected" in m.text)
        g.fly(2.0, lambda g, t: None)  # the kernels have run: fc ticked, the plant stepped
        for pid in (proc.pid, *_children(proc.pid)):
            maps = _mapped_files(pid)
            assert "quadsitl_kernels" in maps, pid
            assert "llvmlite" not in maps and "numba" not in maps, pid
        g.close()


def test_a_busy_plant_port_is_a_one_line_error():
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        out = subprocess.run(
            [sys.executable, "-m", "fc.cli", "--no-sim", "--plant-port", str(port), "--udp", str(free_udp_port())],
            capture_output=True,
            text=True,
            timeout=30,
        )
    assert out.returncode == 2 and "cannot listen for the plant" in out.stderr and "Traceback" not in out.stderr


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--udp", "99999"], "port in 1-65535"),
        (["--gcs-sync", "0.02"], "--gcs-sync needs --lockstep"),
        (["--profile", "bumpy"], "unknown profile 'bumpy'"),
        (["--rate", "50"], "breaks the sampled-data bound"),
    ],
)
def test_bad_options_are_clear_errors(args, expected):
    out = subprocess.run([sys.executable, "-m", "fc.cli", *args], capture_output=True, text=True, timeout=30)
    assert out.returncode == 2 and expected in out.stderr and "Traceback" not in out.stderr


def test_tlog_is_readable_by_pymavlink(synced_flight, tmp_path):
    tlog = tmp_path / "flight.tlog"
    synced_flight(1.0, lambda g, t: None, "--tlog", str(tlog))
    from pymavlink import mavutil

    log = mavutil.mavlink_connection(str(tlog))
    kinds = []
    while (m := log.recv_match()) is not None:
        kinds.append(m.get_type())
    assert "HEARTBEAT" in kinds and "ATTITUDE" in kinds and "TIMESYNC" in kinds
    from test_gcs_logs import mavlogdump_attitude

    assert len(mavlogdump_attitude(tlog)) == kinds.count("ATTITUDE")  # pymavlink's mavlogdump.py reads it too


@pytest.mark.parametrize("controller", ["proposed", "nonlinear1", "nonlinear2", "nonlinear3", "nonlinear2-derived"])
def test_every_controller_flies_with_the_default_profile_and_gains(synced_flight, controller):
    step = _flight_script(roll_deg=10.0, hold_s=3.0, takeoff_m=1.0)
    g, _ = synced_flight(12.0, step, "--controller", controller)
    assert g.phase == "land", f"{controller} never finished its hold"
    alt = [-z for t, z in g.series("LOCAL_POSITION_NED", "z") if g.hold_t < t < g.hold_t + 3.0]
    assert alt and max(abs(a - 1.0) for a in alt) < 0.25
    rolls = [math.degrees(r) for t, r in g.series("ATTITUDE", "roll") if g.hold_t + 2.0 < t < g.hold_t + 3.0]
    assert rolls
    if controller == "nonlinear2-derived":  # stable but slow: its roll settles in ~10 s (the paper study)
        assert 0.0 < rolls[0] < rolls[-1] < 10.0
    else:
        assert all(abs(r - 10.0) < 3.0 for r in rolls)
    assert not any("failsafe" in s for s in g.statustexts)


def test_fc_no_sim_flies_with_a_plant_started_by_hand():
    plant_port = free_udp_port()
    with fc_process("--no-sim", "--plant-port", str(plant_port)) as (_proc, port):
        sitl = subprocess.Popen(
            [sys.executable, "-m", "sitl.cli", "--fc", f"127.0.0.1:{plant_port}"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
        try:
            g = ScriptedGcs(port)
            g.wait_for("STATUSTEXT", timeout=20, condition=lambda m: "plant connected" in m.text)
            att = g.wait_for("ATTITUDE", timeout=5)
            assert abs(att.roll) < 0.1
            g.close()
        finally:
            sitl.terminate()
            sitl.wait(timeout=10)


def test_a_missing_plant_is_a_one_line_error():
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "fc.cli",
            "--no-sim",
            "--plant-port",
            str(free_udp_port()),
            "--udp",
            str(free_udp_port()),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2
    assert "no plant: nothing received" in out.stderr and "sitl --fc" in out.stderr and "Traceback" not in out.stderr


def test_altitude_setpoints_ftp_nak_and_a_controller_change_while_armed_inside_the_envelope(synced_flight):
    state = {}

    def step(g, t):
        if not hasattr(g, "armed_ok"):
            g.armed_ok, g.arm_tried = False, -1.0
            ftp = bytearray(251)
            ftp[3] = 4  # OpenFileRO, as MAVProxy asks for @PARAM/param.pck
            g.mav.file_transfer_protocol_send(0, 1, 1, ftp)
        g.armed_ok = g.armed_ok or _ack_ok(g, ARM)
        if not g.armed_ok:
            _armer(g, t)
            return
        if "t_armed" not in state:
            state["t_armed"] = t
            g.command(176, 1, GUIDED)
            g.mav.param_set_send(1, 1, b"FC_CTRL", 1, mavlink.MAV_PARAM_TYPE_REAL32)
        ignore_all_but_z = 0b110111111011
        g.mav.set_position_target_local_ned_send(
            0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, ignore_all_but_z, 0, 0, -1.5, 0, 0, 0, 0, 0, 0, 0, 0
        )

    g, _ = synced_flight(12.0, step)
    nak = g.last("FILE_TRANSFER_PROTOCOL")
    assert nak is not None and nak.payload[3] == 129  # NAK: fall back to the parameter protocol
    # armed on the ground, level and still: inside the guard's envelope, so the switch is taken
    assert not any("FC_CTRL refused" in s for s in g.statustexts), g.statustexts
    ctrl = [m.param_value for _, m in g.log if m.get_type() == "PARAM_VALUE" and m.param_id == "FC_CTRL"]
    assert ctrl == [1.0]  # Nonlinear1 flies the climb
    alt = g.series("LOCAL_POSITION_NED", "z")
    assert -alt[-1][1] == pytest.approx(1.5, abs=0.1)
    target = g.last("POSITION_TARGET_LOCAL_NED")
    assert target.z == pytest.approx(-1.5)


def test_priority_out_of_range_is_refused():
    out = subprocess.run(
        [sys.executable, "-m", "fc.cli", "--priority", "150"], capture_output=True, text=True, timeout=30
    )
    assert out.returncode == 2 and "must be in 1-99" in out.stderr


def _wait_for_line(proc, text: str, timeout: float = 10.0) -> str:
    """The first line of fc's output containing ``text`` (fc prints one line per event)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        ready, _, _ = select.select([proc.stdout], [], [], 0.2)
        if ready:
            line = proc.stdout.readline()
            if text in line:
                return line
    raise AssertionError(f"fc never printed {text!r} within {timeout} s")


def test_with_a_signing_key_fc_signs_everything_and_obeys_only_signed_commands():
    from groundstation.link.client import Vehicle, VehicleError, arm_when_ready

    key = signing_key("correct horse battery staple")
    with fc_process("--signing-key", "correct horse battery staple") as (proc, port):
        _wait_for_line(proc, "plant connected")
        stranger = Vehicle(f"udpin:127.0.0.1:{port}", timeout=10)  # hears fc: signatures are optional to read
        raw = stranger.heartbeat.get_msgbuf()
        assert raw[0] == 0xFD and raw[2] & 0x01 and len(raw) == 12 + raw[1] + 13  # MAVLink 2, signed
        stranger.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        assert "not signed with our key" in _wait_for_line(proc, "ignoring MAVLink from")
        assert stranger.pump(0.5, "COMMAND_ACK") is None  # an answer would have followed the log line
        stranger.conn.close()
        owner = Vehicle(f"udpin:127.0.0.1:{port}", timeout=10, signing_key=key)
        arm_when_ready(owner, say=lambda line: None)  # accepted once the estimator is valid
        assert owner.conn.mav.signing.goodsig_count > 0 and owner.conn.mav.signing.badsig_count == 0
        owner.command(400, 0)
        owner.conn.close()
        with pytest.raises(VehicleError, match="not signing with our --signing-key"):  # a wrong key trusts nothing
            Vehicle(f"udpin:127.0.0.1:{port}", timeout=3, signing_key=signing_key("wrong"))


@pytest.mark.parametrize(("profile", "worst"), [("realistic", (0.0, 2.5)), ("realistic-nogps", (5.0, 90.0))])
def test_fc_reports_its_estimates_error_and_gps_keeps_it_small_in_a_roll_hold(synced_flight, profile, worst):
    """EST_ATT: the angle between fc's estimate and the plant's truth. In a 20 deg roll hold the
    vehicle accelerates sideways; without GPS its thrust soon reads as gravity (docs/findings.md)."""
    step = _flight_script(roll_deg=20.0, hold_s=8.0)
    g, _ = synced_flight(20.0, step, "--profile", profile)
    assert g.phase == "land"
    errors = [
        m.value
        for _, m in g.log
        if m.get_type() == "NAMED_VALUE_FLOAT"
        and m.name == "EST_ATT"
        and g.hold_t + 2 < m.time_boot_ms / 1000 < g.phase_t
    ]
    assert len(errors) >= 5
    assert worst[0] < max(errors) < worst[1]


def test_a_controller_flying_on_the_truth_reports_no_estimate_error(synced_flight):
    g, _ = synced_flight(3.0, lambda g, t: None, "--profile", "ideal")
    names = {m.name for _, m in g.log if m.get_type() == "NAMED_VALUE_FLOAT"}
    assert "LOOP_HZ" in names and "EST_ATT" not in names


def test_sim_wind_set_in_flight_reaches_the_plant_and_guided_holds_its_position(synced_flight):
    """SIM_WIND_SPD set over the GCS link goes to the sitl process on the plant link: the vehicle
    leans into it (SIM_STATE, the plant's truth) and GUIDED's position hold keeps it in place."""
    state = {"phase": "arm", "t": 0.0}

    def step(g, t):
        if not hasattr(g, "armed_ok"):
            g.armed_ok, g.arm_tried = False, -1.0
        g.armed_ok = g.armed_ok or _ack_ok(g, ARM)
        if state["phase"] == "arm":
            _armer(g, t)
            if g.armed_ok:
                g.command(TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0)
                state.update(phase="climb", t=t)
        elif state["phase"] == "climb" and t - state["t"] > 4.0:
            g.mav.param_set_send(1, 1, b"SIM_WIND_DIR", 0.0, mavlink.MAV_PARAM_TYPE_REAL32)  # from the north
            g.mav.param_set_send(1, 1, b"SIM_WIND_SPD", 6.0, mavlink.MAV_PARAM_TYPE_REAL32)
            state.update(phase="wind", t=t)
        elif state["phase"] == "wind" and t - state["t"] > 12.0:
            state["phase"] = "done"

    g, _ = synced_flight(lambda: state["phase"] == "done", step)
    windy = [m for t, m in g.log if m.get_type() == "SIM_STATE" and t > state["t"] + 4.0]
    assert windy and np.mean([math.degrees(m.pitch) for m in windy]) < -2.0  # nose down, into a wind from the north
    held = [(m.x, m.y) for t, m in g.log if m.get_type() == "LOCAL_POSITION_NED" and t > state["t"]]
    start = held[0]
    assert max(math.dist(p, start) for p in held) < 1.5
