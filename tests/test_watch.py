"""gcs status --watch in a real pseudo-terminal against a real fc: it draws the live view,
refreshes it, and Ctrl-C leaves it cleanly (exit 0, no traceback)."""

import contextlib
import io
import os
import pty
import select
import signal
import socket
import sys
import time

from gcs_script import fc_process, free_udp_port


def _read_until(fd: int, needles: list[str], timeout: float) -> str:
    out = b""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        ready, _, _ = select.select([fd], [], [], 0.2)
        if ready:
            try:
                chunk = os.read(fd, 65536)
            except OSError:
                break
            if not chunk:
                break
            out += chunk
            text = out.decode(errors="replace")
            if all(n in text for n in needles):
                return text
    return out.decode(errors="replace")


def _wait_bound(port: int, timeout: float) -> None:
    """Until something has bound udp ``port`` (the ground station is listening)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            try:
                probe.bind(("127.0.0.1", port))
            except OSError:
                return
        time.sleep(0.05)
    raise AssertionError(f"nothing listens on {port}")


def test_the_live_view_shows_the_vehicle_and_quits_cleanly_on_ctrl_c():
    port = free_udp_port()
    pid, fd = pty.fork()
    if pid == 0:  # the child: gcs in a terminal of 100 x 40, listening before fc starts
        os.environ["COLUMNS"], os.environ["LINES"] = "100", "40"
        cmd = [
            "-m",
            "groundstation.cli",
            "status",
            "--watch",
            "--connect",
            f"udpin:127.0.0.1:{port}",
            "--timeout",
            "60",
        ]
        os.execv(sys.executable, [sys.executable, *cmd])
    try:
        _wait_bound(port, 30)
        with fc_process("--profile", "ideal", port=port):
            text = _read_until(fd, ["ALT_HOLD", "jitter p99", "plant connected", "msg/s"], timeout=60)
            assert "ALT_HOLD" in text and "disarmed" in text
            assert "altitude (m)" in text and "jitter p99" in text
            assert "plant connected" in text  # a STATUSTEXT line, said while fc was starting
            assert "\x1b[" in text  # drawn with a terminal's escape codes: a live view, not a log
            more = _read_until(fd, ["never"], timeout=1.0)
            assert len(more) > 0  # it keeps refreshing
            os.kill(pid, signal.SIGINT)
            tail = _read_until(fd, ["never"], timeout=5.0)
            _, status = os.waitpid(pid, 0)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
        os.close(fd)
    assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0
    assert "Traceback" not in text + more + tail


def _parsed(*messages):
    """``messages`` packed as fc (system 1, component 1) sends them and parsed as gcs parses them."""
    from pymavlink.dialects.v20 import common as mavlink

    sender, receiver = mavlink.MAVLink(None, srcSystem=1, srcComponent=1), mavlink.MAVLink(None)
    return [receiver.parse_char(m.pack(sender)) for m in messages]


def _screen(w) -> str:
    from rich.console import Console

    console = Console(record=True, width=100, force_terminal=False, file=io.StringIO())
    console.print(w.render())
    return console.export_text()


def test_the_live_view_shows_the_missions_item_and_the_place_targeted_only_while_one_is():
    from pymavlink.dialects.v20 import common as mavlink

    from groundstation.link.watch import Watch

    armed_auto = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, mavlink.MAV_MODE_FLAG_SAFETY_ARMED, 3, 4, 3
    )
    given = 0b110111111000  # position given, the rest ignored

    def target(mask):
        return mavlink.MAVLink_position_target_local_ned_message(0, 1, mask, 10.0, -4.0, -5.0, *[0.0] * 8)

    w = Watch()
    for m in _parsed(
        armed_auto,
        mavlink.MAVLink_mission_current_message(3, 6, mavlink.MISSION_STATE_ACTIVE),
        mavlink.MAVLink_local_position_ned_message(0, 9.51, -3.87, -4.98, 0.0, 0.0, 0.0),
        target(given),
    ):
        w.take(m)
    screen = _screen(w)
    assert "AUTO" in screen and "item 3 of 6, flying" in screen
    assert "north (m)" in screen and "9.51" in screen and "10.00" in screen and "-4.00" in screen
    w.take(_parsed(target(given | 0b11))[0])  # the position no longer given: an altitude flight
    w.take(_parsed(mavlink.MAVLink_mission_current_message(0, 0xFFFF, mavlink.MISSION_STATE_NO_MISSION))[0])
    screen = _screen(w)
    assert "10.00" not in screen and "-4.00" not in screen and "9.51" in screen
    assert "mission" not in screen
    # PX4's link counts a mission's items from 0: its seq 2 is the vehicle's "item 3", as fc says it
    px4 = mavlink.MAVLink_heartbeat_message(
        mavlink.MAV_TYPE_QUADROTOR,
        mavlink.MAV_AUTOPILOT_PX4,
        mavlink.MAV_MODE_FLAG_SAFETY_ARMED,
        4 << 16 | 4 << 24,
        4,
        3,
    )
    for m in _parsed(px4, mavlink.MAVLink_mission_current_message(2, 6, mavlink.MISSION_STATE_ACTIVE)):
        w.take(m)
    assert "item 3 of 6, flying" in _screen(w)
