"""gcs status --watch in a real pseudo-terminal against a real fc: it draws the live view,
refreshes it, and Ctrl-C leaves it cleanly (exit 0, no traceback)."""

import contextlib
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
