"""A scripted ground station for tests: real pymavlink on a real UDP port, and a real fc process.

With ``fc --lockstep --gcs-sync S`` the flight waits at every TIMESYNC barrier for this client, so
a script runs its actions at exact vehicle times and two runs of it are the same flight.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import pytest
from pymavlink import mavutil

mavlink = mavutil.mavlink
SYNC_S = 0.02


_PORTS_PER_WORKER = 400
_FIRST_PORT = 20000
_next_port = itertools.count()


def free_udp_port() -> int:
    """A UDP (and TCP) port free now that no other process of the suite will take before the test
    binds it. A port the kernel hands out (bind to 0) lies in its ephemeral range (32768-60999 on
    Linux), where any other process's next socket may be given it between our probe and the
    client's bind: that race once failed a CI run ("cannot open udpin:...: Address already in
    use"). So the ports come from below that range, each pytest-xdist worker counting through a
    slice of its own, and each is checked free before it is handed out."""
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw")
    base = _FIRST_PORT + (int(worker) if worker.isdigit() else 0) * _PORTS_PER_WORKER
    for _ in range(_PORTS_PER_WORKER):
        port = base + next(_next_port) % _PORTS_PER_WORKER
        try:
            for kind in (socket.SOCK_DGRAM, socket.SOCK_STREAM):
                with socket.socket(socket.AF_INET, kind) as s:
                    s.bind(("127.0.0.1", port))
        except OSError:
            continue
        return port
    raise RuntimeError(f"no free port in {base}-{base + _PORTS_PER_WORKER - 1}")


WALL_TOLERANCES = {"FS_SENS_TIMEOUT": (0.2, 5.0), "FS_GCS_TIMEOUT": (5.0, 600.0), "FS_SP_TIMEOUT": (1.0, 60.0)}
"""What a sped-up test vehicle tolerates, in wall time: the 1x defaults (parameter: default, its
maximum). fc counts a silent plant (FS_SENS_TIMEOUT 0.2 s), a silent ground station
(FS_GCS_TIMEOUT 5 s) and a silent setpoint stream (FS_SP_TIMEOUT 1 s) in vehicle time: at
``--speedup 4`` they are 50 ms, 1.25 s and 0.25 s of wall time, for which a busy test machine
starves a process, and fc then lands or holds ("failsafe: sensors silent", "failsafe: no GCS
heartbeat", "failsafe: setpoints silent") in the middle of a test about something else.
tests/test_faults.py flies the failsafes at their defaults (``tolerant=False``)."""
WALL_PACED = (
    "paced by the wall clock: a 2-core machine running three test processes starves its script or"
    " its vehicle now and then (a stall of 0.1 s is half a second of a 5x vehicle's time)"
)
"""Why a test may have one more try (``@pytest.mark.flaky(reruns=1, reason=WALL_PACED)``): it
measures timing or a flight against the wall clock, and it fails alone only when starved."""


def wall_paced(test):
    """Mark TEST as one whose numbers depend on the wall clock (WALL_PACED): it has one more try,
    and the README's test command runs it in a second, serial pass (``-m wall_paced``), after the
    parallel pass has left the machine idle. On a 2-core CI machine running two other test
    processes, a real-time vehicle is starved often enough that its flight is no longer the flight
    under test (a flood moved it 0.37 m, a real-time roll step settled 8 % late, a 2 kHz loop read
    836 Hz), and a retry in the same crowd is starved alike."""
    return pytest.mark.wall_paced(pytest.mark.flaky(reruns=1, reason=WALL_PACED)(test))


FREE_LOCKSTEP_SPEEDUP = 10.0
"""How much faster than the wall clock a lockstep vehicle that does not wait for its ground
station (no ``--gcs-sync``) may fly: 4-27x on the CI machine (docs/benchmarks.md). Its plant
waits for it, so only the ground station's two timeouts are stretched."""


def _stall_tolerant(args: tuple[str, ...], params: str | None) -> tuple[str | None, str | None]:
    """(params file to pass, temporary file to remove) with WALL_TOLERANCES scaled by the speedup
    when ARGS run fc sped up in real time, or in a lockstep that does not wait for the ground
    station, for what the test has not set itself."""
    tolerances = WALL_TOLERANCES
    if "--lockstep" in args:
        if "--gcs-sync" in args:
            return params, None
        speedup = FREE_LOCKSTEP_SPEEDUP
        tolerances = {name: WALL_TOLERANCES[name] for name in ("FS_GCS_TIMEOUT", "FS_SP_TIMEOUT")}
    elif "--speedup" in args:
        speedup = float(args[args.index("--speedup") + 1])
    else:
        return params, None
    if speedup <= 1.0:
        return params, None
    file = Path(params) if params is not None else None
    text = file.read_text() if file is not None and file.exists() else ""
    lines = "".join(
        f"{name} {min(default * speedup, most):g}\n" for name, (default, most) in tolerances.items() if name not in text
    )
    if file is not None:
        file.write_text(text + ("" if not text or text.endswith("\n") else "\n") + lines)
        return params, None
    fd, path = tempfile.mkstemp(suffix=".parm", prefix="fc-")
    with os.fdopen(fd, "w") as f:
        f.write(lines)
    return path, path


@contextlib.contextmanager
def fc_process(*args: str, port: int | None = None, params: str | None = None, tolerant: bool = True):
    """``fc --udp PORT ARGS`` in its own session; always stopped, children included. Its offboard
    API link goes to a free port of its own (``proc.api_port``) unless ARGS say where. Sped up and
    ``tolerant``, it tolerates the host's stalls as at 1x (WALL_TOLERANCES)."""
    port = port or free_udp_port()
    params, scratch = _stall_tolerant(args, params) if tolerant else (params, None)
    cmd = [sys.executable, "-m", "fc.cli", "--udp", str(port), *args]
    api_port = None
    if not {"--api", "--no-api", "--instance"} & set(args):
        api_port = free_udp_port()
        cmd += ["--api", str(api_port)]
    if params:
        cmd += ["--params", params]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)
    proc.api_port = api_port
    failed = False
    try:
        yield proc, port
    except BaseException:
        failed = True
        raise
    finally:
        if proc.poll() is None:
            proc.terminate()
            with contextlib.suppress(subprocess.TimeoutExpired):
                proc.wait(timeout=5)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # anything left in the session, sitl included
        proc.wait(timeout=5)
        if proc.stdout:
            proc.output = proc.stdout.read()
            proc.stdout.close()
            if failed:  # pytest shows a failed test's stderr: what the vehicle said is half the story
                sys.stderr.write(f"--- fc said (last 4000 characters) ---\n{proc.output[-4000:]}\n")
        if scratch is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(scratch)


RECEIVE_BUFFER_BYTES = 4 * 1024 * 1024


class ScriptedGcs:
    """Connects on ``udpin:127.0.0.1:PORT``; records every message; drives a synced lockstep flight."""

    def __init__(self, port: int) -> None:
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
        # room for a few seconds of sped-up telemetry: a test process that a busy machine (or the
        # other test worker) starves for a moment must not lose the one STATUSTEXT it waits for
        with contextlib.suppress(OSError):
            self.conn.port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
        self.t = 0.0
        self.log: list = []  # (vehicle time, message)
        self.statustexts: list[str] = []
        self._last_heartbeat = -math.inf  # vehicle time (fly)
        self._wall_heartbeat = -math.inf  # wall time (wait_for)
        self.heartbeats = True

    @property
    def mav(self):
        return self.conn.mav

    def _record(self, msg) -> None:
        self.log.append((self.t, msg))
        if msg.get_type() == "STATUSTEXT":
            if msg.id and msg.chunk_seq > 0 and self.statustexts:  # a MAVLink 2 chunk: one text again
                self.statustexts[-1] += msg.text
            else:
                self.statustexts.append(msg.text)

    def wait_for(self, kind: str, timeout: float = 10.0, condition: Callable | None = None, heartbeat: bool = False):
        """Next message of ``kind`` (wall-clock timeout, for the non-synced parts); ``heartbeat``:
        send a ground station's heartbeat twice a second meanwhile, as QGroundControl does."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if heartbeat and time.monotonic() - self._wall_heartbeat >= 0.5:
                self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                self._wall_heartbeat = time.monotonic()
            msg = self.conn.recv_match(blocking=True, timeout=0.1 if heartbeat else 0.2)
            if msg is None:
                continue
            self._record(msg)
            if msg.get_type() == kind and (condition is None or condition(msg)):
                return msg
        raise AssertionError(f"no {kind} within {timeout} s")

    def fly(
        self, until: float | Callable[[], bool], step: Callable[[ScriptedGcs, float], None], timeout: float = 60.0
    ) -> None:
        """Answer barriers until vehicle time ``until`` (or until ``until()`` is true), calling
        ``step(self, t)`` at each one."""
        end = time.monotonic() + timeout
        done = until if callable(until) else (lambda: self.t >= until)
        while not done():
            if time.monotonic() > end:
                raise AssertionError(f"flight did not reach {until} within {timeout} s wall (at t = {self.t})")
            msg = self.conn.recv_match(blocking=True, timeout=1.0)
            if msg is None:
                continue
            if msg.get_type() == "TIMESYNC" and msg.tc1 == 0:
                self.t = msg.ts1 * 1e-9
                if self.heartbeats and self.t - self._last_heartbeat >= 1.0:
                    self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                    self._last_heartbeat = self.t
                step(self, self.t)
                self.mav.timesync_send(1, msg.ts1)
            else:
                self._record(msg)

    # ---- conveniences -----------------------------------------------------------------------
    def command(self, command: int, *params: float) -> None:
        p = [*params, 0, 0, 0, 0, 0, 0, 0][:7]
        self.mav.command_long_send(1, 1, command, 0, *p)

    def acks(self, command: int) -> list:
        return [m for _, m in self.log if m.get_type() == "COMMAND_ACK" and m.command == command]

    def last(self, kind: str):
        for _, m in reversed(self.log):
            if m.get_type() == kind:
                return m
        return None

    def series(self, kind: str, field: str) -> list[tuple[float, float]]:
        return [
            (m.time_boot_ms / 1000.0 if hasattr(m, "time_boot_ms") else t, getattr(m, field))
            for t, m in self.log
            if m.get_type() == kind
        ]

    def attitude_target(self, roll_deg: float) -> None:
        half = math.radians(roll_deg) / 2
        self.mav.set_attitude_target_send(0, 1, 1, 0b111, [math.cos(half), math.sin(half), 0, 0], 0, 0, 0, 0.5)

    def close(self) -> None:
        self.conn.close()


class LiveGcs(ScriptedGcs):
    """A ground station on the wall clock, for a real-time fc: ``run`` reads everything, sends
    heartbeats at ``heartbeat_hz`` (wall) while ``heartbeats`` is true, and calls ``step(self, t)``
    with the vehicle's time (its newest ATTITUDE) after every message."""

    def run(
        self,
        until: Callable[[LiveGcs], bool],
        step: Callable[[LiveGcs, float], None] | None = None,
        timeout: float = 60.0,
        heartbeat_hz: float = 5.0,
    ) -> None:
        end = time.monotonic() + timeout
        next_beat = 0.0
        while not until(self):
            now = time.monotonic()
            if now > end:
                raise AssertionError(f"condition not met within {timeout} s wall (vehicle time {self.t:.2f} s)")
            if self.heartbeats and now >= next_beat:
                # catch up with the vehicle first: the heartbeat is stamped with the vehicle's time
                # now, not with that of a backlog a busy machine left in the socket
                while (queued := self.conn.recv_match(blocking=False)) is not None:
                    self._take(queued, step)
                self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                self.last_heartbeat_t = self.t
                next_beat = now + 1.0 / heartbeat_hz
            msg = self.conn.recv_match(blocking=True, timeout=0.05)
            if msg is not None:
                self._take(msg, step)

    def _take(self, msg, step: Callable[[LiveGcs, float], None] | None) -> None:
        if msg.get_type() == "ATTITUDE":
            self.t = msg.time_boot_ms / 1000.0
        self._record(msg)
        if step is not None:
            step(self, self.t)

    def texts_with(self, fragment: str) -> list[tuple[float, str]]:
        """(vehicle time, text) of every STATUSTEXT containing ``fragment``."""
        return [(t, m.text) for t, m in self.log if m.get_type() == "STATUSTEXT" and fragment in m.text]

    def altitude(self) -> float | None:
        pos = self.last("LOCAL_POSITION_NED")
        return None if pos is None else -pos.z

    def take_off(self, altitude: float = 2.0, timeout: float = 60.0) -> None:
        """Arm (retrying while the pre-arm checks wait for the estimator) and climb to ``altitude``."""
        state = {"arm_t": -1.0, "armed": False, "takeoff": False}

        def step(g, t):
            if not state["armed"]:
                state["armed"] = any(a.result == mavlink.MAV_RESULT_ACCEPTED for a in g.acks(400))
                if not state["armed"] and time.monotonic() - state["arm_t"] > 0.3:
                    g.command(400, 1)
                    state["arm_t"] = time.monotonic()
            elif not state["takeoff"]:
                g.command(22, 0, 0, 0, 0, 0, 0, altitude)
                state["takeoff"] = True

        self.run(lambda g: bool(g.texts_with("takeoff complete")), step, timeout=timeout)
