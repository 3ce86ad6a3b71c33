"""The ``fc`` process: the fixed-rate loop, the plant link, the GCS link, and the plant child.

Two ways to keep time:
- real time (default): the loop ticks on its own monotonic timer at FC_RATE_HZ (times
  ``speedup``), samples the newest sensor frame, and services both sockets while it waits;
- lockstep: the plant's ``time_usec`` is the clock; each sensor frame is answered at once, and
  the loop ticks whenever the plant's time passes the next tick time.
"""

from __future__ import annotations

import gc
import math
import os
import select
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from fc.control.controllers import make_controller
from fc.control.law_loader import load_law
from fc.model.vehicle import VehicleParams
from fc.process.autopilot import Autopilot, SensorInput
from fc.process.dialects import DIALECTS
from fc.process.inputs import fault_arguments
from fc.process.link import LOCKSTEP_SPIN_S, UdpLink, gcs_bind_address, wait_readable
from fc.process.modes import ALT_HOLD
from fc.process.params import BY_NAME, CONTROLLER_BY_INDEX, PLANT_PARAMETERS, ParamTable
from fc.process.plant_link import actuator_controls, sensor_frames, sensor_input
from fc.process.profiles import load_profile

MAX_WALL_RATE_HZ = 2500.0
"""Real time: the most ticks (fc) or frames (sitl) per wall-clock second that the Python loops
hold; past it a loop falls behind for good and the pair cannot keep time (use --lockstep)."""
PLANT_POLL_S = 0.1
"""Lockstep: how long fc waits on its links before it looks at the plant process again."""
PLANT_WAIT_S = 10.0
"""How long fc waits for the first frame from the plant (or, with --gcs-sync, for a ground
station's answer) before it gives up."""
GCS_SYNC_RETRY_S = 0.5
"""--gcs-sync asks again this often (wall time) until a ground station answers."""
PLANT_SETTINGS_S = 2.0
"""The plant's parameters go out again this often (vehicle time) while any is set."""
PLANT_DEFAULTS = tuple(BY_NAME[name].default for name in PLANT_PARAMETERS)
GCS_DATAGRAMS_PER_WAIT = 4
SPIN_S = 5e-4
"""The real-time loop spins (no select) for the last 0.5 ms before a tick: select wakes up late."""
QUIET_S = 3e-4
"""Before the spin, no datagram is read either: parsing one costs up to ~0.3 ms of Python, and a
frame read just before the tick delays it. It waits for the next wait (the sample is a tick older)."""
GC_IDLE_S = 1.5e-3
GC_THRESHOLD = 2000


class FcError(RuntimeError):
    """A failure the user can fix (busy port, no plant): one line, no traceback."""


@dataclass
class FcOptions:
    udp: tuple[str, int] = ("127.0.0.1", 14550)
    out: list[tuple[str, int]] = field(default_factory=list)
    controller: str | None = None
    rate_hz: float | None = None
    profile: str = "realistic"
    lockstep: bool = False
    speedup: float = 1.0
    sim: bool = True
    plant_port: int = 0
    params: str | None = None
    tlog: str | None = None
    duration: float | None = None
    altitude: float = 0.0
    seed: int = 0
    gcs_sync: float | None = None  # lockstep only: vehicle seconds between TIMESYNC barriers
    priority: int = 0  # real time only: SCHED_FIFO priority of the loop (0: normal scheduling)
    signing_key: bytes | None = None  # MAVLink 2 signing on the GCS link
    listen: str | None = None  # the GCS socket's address; None: loopback unless a remote GCS is named
    faults: dict[str, float] = field(default_factory=dict)  # plant-link faults for the plant (fc.process.inputs)
    dialect: str = "ardupilot"  # the GCS link's (fc.process.dialects)
    api: tuple[str, int] | None = ("127.0.0.1", 14540)  # the offboard API link (PX4's dialect); None: none
    instance: int = 0  # several vehicles on one host: system id instance + 1
    battery_mah: float | None = None  # the simulated pack's capacity (None: fc.model.battery's)


class FlightControllerProcess:
    def __init__(self, options: FcOptions, log=None) -> None:
        self.options = options
        self.log = log or (lambda line: print(f"fc: {line}", flush=True))
        self.profile = load_profile(options.profile)
        self.vehicle = VehicleParams()
        # a user's law (a file, module:NAME, an installed name) is checked before anything opens:
        # fc refuses to start with a law it cannot fly rather than fly another
        builtin = options.controller is None or options.controller in CONTROLLER_BY_INDEX
        self.user_law = None if builtin else load_law(options.controller)
        self.params = ParamTable(options.params, self.user_law)
        self.child: subprocess.Popen | None = None
        self.stop = False
        self.vehicle_time = 0.0
        self.last_frame_usec: int | None = None
        self.last_reply = None
        self._plant_values = PLANT_DEFAULTS  # the plant starts in still air
        self._plant_sent_t = -math.inf
        self.tlog = open(options.tlog, "ab") if options.tlog else None  # noqa: SIM115 - closed in close()
        try:
            self.plant = UdpLink(("127.0.0.1", options.plant_port), learn_peers=True)
        except OSError as exc:
            raise FcError(f"cannot listen for the plant on 127.0.0.1:{options.plant_port}: {exc.strerror}") from None
        self.system_id = options.instance + 1
        self.gcs_dialect = DIALECTS[options.dialect]
        self.api: UdpLink | None = None
        ground_stations = [options.udp, *options.out]
        try:
            self.gcs = self._open_link("GCS", ground_stations, self.tlog)
            # PX4's SITL has a second link for the offboard API (MAVSDK, ROS): it speaks PX4's dialect
            if options.api is not None:
                self.api = self._open_link("offboard API", [options.api], None)
        except FcError:
            self.close()
            raise
        self.links = [(self.gcs, self.gcs_dialect)] + ([(self.api, DIALECTS["px4"])] if self.api else [])
        self.socks = [self.plant.sock, *(link.sock for link, _ in self.links)]
        # Say we are here, at 1 Hz, while the kernels compile (20 s on a fresh checkout), and let
        # the plant compile its own on the other core meanwhile.
        boot = BootHeartbeats(self.links)
        try:
            if self.user_law is not None:  # its tick compiled and tried at hover, while we heartbeat
                make_controller(self.user_law, self.vehicle, options.rate_hz or self.params["FC_RATE_HZ"])
            self._check_timing(options.rate_hz or self.params["FC_RATE_HZ"])
            if options.sim:
                self.start_plant()
            self.autopilot = Autopilot(
                self.params,
                self.vehicle,
                self.profile,
                log=self.log,
                system_id=self.system_id,
                dialect=self.gcs_dialect,
            )
            for name, value in (
                ("FC_CTRL", self._controller_index()),
                ("FC_RATE_HZ", options.rate_hz),
                ("BATT_CAPACITY", options.battery_mah),  # the plant's pack, as fc is told it
            ):
                if value is not None:
                    reason = self.params.set(name, float(value), armed=False, validate=self.autopilot.validate)
                    if reason:
                        raise FcError(reason)
            self.autopilot.apply_params()
        except BaseException:
            boot.stop()
            self.close()
            raise
        boot.stop()

    def _open_link(self, what: str, peers: list[tuple[str, int]], tlog) -> UdpLink:
        """A ground-station link from a port of its own to ``peers`` (loopback unless one is remote)."""
        bind, warning = gcs_bind_address(self.options.listen, peers)
        try:
            link = UdpLink((bind, 0), peers, system=self.system_id, tlog=tlog, signing_key=self.options.signing_key)
        except OSError as exc:
            raise FcError(f"cannot open the {what} link on {bind}: {exc.strerror}") from None
        if warning:
            self.log(warning + ("" if self.options.signing_key else " (no --signing-key)"))
        return link

    def _controller_index(self) -> int | None:
        """FC_CTRL for --controller: a built-in's index, or the user's law (the last value)."""
        if self.user_law is not None:
            return len(CONTROLLER_BY_INDEX)
        return CONTROLLER_BY_INDEX.index(self.options.controller) if self.options.controller else None

    def _check_timing(self, rate_hz: float) -> None:
        """Refuse, before anything starts, a rate and profile pair the plant link cannot serve."""
        if self.options.lockstep:
            return
        speedup = self.options.speedup
        for what, rate in (("control rate", rate_hz), ("IMU rate", self.profile.imu_rate_hz)):
            if rate * speedup > MAX_WALL_RATE_HZ:
                raise FcError(
                    f"{what} {rate:g} Hz x speedup {speedup:g} is {rate * speedup:g} per wall second; the real-time"
                    f" loops hold at most {MAX_WALL_RATE_HZ:g} (lower --speedup or --rate, or use --lockstep)"
                )

    # ---- the plant child -----------------------------------------------------------------
    def start_plant(self) -> None:
        o = self.options
        cmd = [
            sys.executable,
            "-m",
            "sitl.cli",
            "--fc",
            f"127.0.0.1:{self.plant.port}",
            "--profile",
            o.profile,
            "--speedup",
            repr(o.speedup),
            "--altitude",
            repr(o.altitude),
            "--seed",
            str(o.seed),
            "--child",
        ]
        if o.battery_mah is not None:
            cmd += ["--battery-mah", repr(o.battery_mah)]
        if o.lockstep:
            cmd.append("--lockstep")
        cmd += fault_arguments(o.faults)
        self.child = subprocess.Popen(cmd, preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None)

    def stop_plant(self) -> None:
        if self.child is None or self.child.poll() is not None:
            return
        self.child.terminate()
        try:
            self.child.wait(timeout=3)
        except subprocess.TimeoutExpired:
            self.child.kill()
            self.child.wait()

    # ---- frames from the plant -------------------------------------------------------------
    def _plant_messages(self) -> list:
        return sensor_frames(msg for msg, _ in self.plant.receive())

    def _sensor_input(self, msg, truth, gps, battery) -> SensorInput:
        return sensor_input(msg, truth, gps, self.profile, battery)

    def _actuators(self, time_usec: int):
        ap = self.autopilot
        return actuator_controls(ap.command, self.vehicle.rotor_max, ap.armed, time_usec, self.options.lockstep)

    # ---- ground station ------------------------------------------------------------------
    def _service_gcs(self, max_datagrams: int = 64, ready: list | None = None) -> None:
        """Every ground-station link's waiting messages (of those in ``ready``, if given), each read
        in its link's dialect and answered on that link."""
        for link, dialect in self.links:
            if ready is None or link.sock in ready:
                for msg in self._link_messages(link, max_datagrams):
                    self.autopilot.handle(msg, self.vehicle_time, dialect)
                self._reply(link)
        self._flush()

    def _link_messages(self, link: UdpLink, max_datagrams: int = 64) -> list:
        """A link's waiting messages; its malformed and unsigned datagrams are counted."""
        messages = [msg for msg, _ in link.receive(max_datagrams)]
        self.autopilot.link_errors(link, self.vehicle_time)
        return messages

    def _reply(self, link: UdpLink) -> None:
        """The answers to what ``link`` asked (acks, parameters) go back on it only."""
        ap = self.autopilot
        out, ap.replies = ap.replies, []
        for i in range(0, len(out), 8):
            link.send(*out[i : i + 8])

    def _flush(self) -> None:
        """Send the outbox (acknowledgements, STATUSTEXT events). After a tick it goes before the
        telemetry: a ground station that stops reading at the HEARTBEAT that shows a disarm must
        already have the "disarmed: landed" that says why (gcs fly's report once lacked it)."""
        ap = self.autopilot
        outbox = ap.outbox
        if not outbox:
            return
        ap.outbox = []
        for link, dialect in self.links:
            out = ap.streams.for_link(outbox, dialect)  # a mission's item numbers are the link's
            for i in range(0, len(out), 8):  # a few packets per datagram
                link.send(*out[i : i + 8])

    def _plant_settings(self) -> None:
        """The plant's parameters (SIM_WIND_*) to the plant when they change, and every
        PLANT_SETTINGS_S while any is not its default: a lost datagram is made good."""
        values = tuple(self.autopilot.params[name] for name in PLANT_PARAMETERS)
        due = values != self._plant_values or (
            values != PLANT_DEFAULTS and self.vehicle_time - self._plant_sent_t >= PLANT_SETTINGS_S
        )
        if due and self.autopilot.last_sensor_t is not None:
            self.plant.send(*self.autopilot.plant_settings())
            self._plant_values, self._plant_sent_t = values, self.vehicle_time

    def _telemetry(self) -> None:
        self._plant_settings()
        streams = self.autopilot.streams
        messages = streams.due(self.vehicle_time)
        if not messages:
            return
        for link, dialect in self.links:
            link.send(*streams.for_link(messages, dialect))  # the same streams, in the link's dialect

    # ---- loops -----------------------------------------------------------------------------
    def run(self) -> int:
        self.log(
            f"controller {self.params.controller_name()} at {self.params['FC_RATE_HZ']:g} Hz, profile"
            f" {self.profile.name}, {'lockstep' if self.options.lockstep else 'real time'}"
            + (f" x{self.options.speedup:g}" if self.options.speedup != 1 else "")
        )
        api = self.api
        self.log(
            f"ground stations: {', '.join(f'{h}:{p}' for h, p in self.gcs.peers)}"
            f" (from {self.gcs.sock.getsockname()[0]}:{self.gcs.port}), {self.gcs_dialect.name} dialect,"
            f" system id {self.system_id}; plant link on 127.0.0.1:{self.plant.port}"
        )
        if api is not None:
            self.log(f"offboard API (MAVSDK): {api.peers[0][0]}:{api.peers[0][1]} (from port {api.port}), px4 dialect")
        try:
            self._wait_for_plant()
            return self._run_lockstep() if self.options.lockstep else self._run_realtime()
        finally:
            gc.enable()
            self.close()

    def _wait_for_plant(self) -> None:
        deadline = time.monotonic() + PLANT_WAIT_S
        while not self.stop:
            self._telemetry()
            self._service_gcs()
            ready, _, _ = select.select([self.plant.sock], [], [], 0.05)
            if ready:
                return
            if self.child is not None and self.child.poll() is not None:
                raise FcError(f"the plant process exited with status {self.child.returncode} before sending data")
            if time.monotonic() > deadline:
                hint = "" if self.options.sim else f" (start it with: sitl --fc 127.0.0.1:{self.plant.port})"
                raise FcError(f"no plant: nothing received on 127.0.0.1:{self.plant.port} for {PLANT_WAIT_S:g} s{hint}")

    def _finished(self) -> bool:
        return self.stop or (self.options.duration is not None and self.vehicle_time >= self.options.duration)

    def _run_lockstep(self) -> int:
        ap = self.autopilot
        gc.freeze()
        gc.disable()  # collected every GC_LOCKSTEP_FRAMES frames instead, between two frames
        next_tick = 0.0
        next_sync = 0.0
        silent_since = time.monotonic()
        while not self._finished():
            ready = wait_readable(self.socks, PLANT_POLL_S, spin=LOCKSTEP_SPIN_S)
            if len(ready) > (self.plant.sock in ready):
                self._service_gcs(ready=ready)
            if self.plant.sock not in ready:
                self._check_plant_process()
                if time.monotonic() - silent_since > PLANT_WAIT_S:
                    raise FcError(f"the plant went silent for {PLANT_WAIT_S:g} s")
                continue
            silent_since = time.monotonic()
            for msg, truth, gps, battery in self._plant_messages():
                if msg.time_usec == self.last_frame_usec:  # a resent frame: our reply was lost
                    self.plant.send(self.last_reply)
                    continue
                if self.last_frame_usec is not None and msg.time_usec < self.last_frame_usec:
                    continue  # an old frame, duplicated or delayed on the way: already answered
                self.last_frame_usec = msg.time_usec
                self.vehicle_time = msg.time_usec * 1e-6
                if gc.get_count()[0] > GC_THRESHOLD:
                    gc.collect(0)
                ap.on_sensor(self._sensor_input(msg, truth, gps, battery), self.vehicle_time)
                while self.vehicle_time + 1e-9 >= next_tick:
                    start = time.perf_counter()
                    ap.tick(next_tick)
                    ap.health.record(next_tick, time.perf_counter() - start, 0.0)
                    next_tick += 1.0 / self.params["FC_RATE_HZ"]
                self.last_reply = self._actuators(msg.time_usec)
                if self.options.gcs_sync and self.vehicle_time + 1e-9 >= next_sync:
                    self._flush()
                    self._telemetry()
                    self._gcs_barrier()
                    next_sync += self.options.gcs_sync
                    self.plant.send(self.last_reply)
                else:  # the plant steps while we pack and send the telemetry
                    self.plant.send(self.last_reply)
                    self._flush()
                    self._telemetry()
        return 0

    def _gcs_barrier(self) -> None:
        """Lockstep with the ground station in the loop: send TIMESYNC(tc1=0, ts1=vehicle time in ns)
        and go no further until a ground station echoes it. Whatever it sends before the echo is
        applied at exactly this vehicle time, so the same script gives the same flight."""
        token = round(self.vehicle_time * 1e9)
        request = mavlink.MAVLink_timesync_message(0, token)
        self.gcs.send(request)
        asked = time.monotonic()
        deadline = asked + PLANT_WAIT_S
        while not self.stop:
            if not wait_readable([self.gcs.sock], 0.1, spin=LOCKSTEP_SPIN_S):
                now = time.monotonic()
                if now > deadline:
                    raise FcError(f"--gcs-sync: no ground station answered TIMESYNC for {PLANT_WAIT_S:g} s")
                if now - asked >= GCS_SYNC_RETRY_S:  # UDP: the request or its answer may be lost, or
                    self.gcs.send(request)  # nobody was listening yet
                    asked = now
                continue
            echoed = False
            for msg in self._link_messages(self.gcs):  # what came with the echo is applied now too, not lost
                if msg.get_type() == "TIMESYNC" and msg.tc1 != 0 and msg.ts1 == token:
                    echoed = True
                else:
                    self.autopilot.handle(msg, self.vehicle_time, self.gcs_dialect)
            self._reply(self.gcs)
            self._flush()
            if echoed:
                return

    def _run_realtime(self) -> int:
        ap = self.autopilot
        speedup = self.options.speedup
        # The cyclic garbage collector can stall for milliseconds: keep it out of the tick's way.
        # Everything built so far is frozen out of it, and young objects are collected only in idle time.
        gc.freeze()
        gc.disable()
        if self.options.priority:
            _real_time_priority(self.options.priority)
        t0 = time.monotonic()
        next_tick = t0
        silent_since = time.monotonic()
        while not self._finished():
            period = 1.0 / (self.params["FC_RATE_HZ"] * speedup)
            # wait for the tick, servicing both links; then QUIET_S + SPIN_S of spinning, for timing
            while True:
                now = time.monotonic()
                remaining = next_tick - now
                if remaining <= 0:
                    break
                if remaining > GC_IDLE_S and gc.get_count()[0] > GC_THRESHOLD:
                    gc.collect(0)
                    continue
                if remaining > SPIN_S + QUIET_S and self._service_links(remaining - SPIN_S - QUIET_S, t0):
                    silent_since = time.monotonic()
            start = time.monotonic()
            late = start - next_tick
            self.vehicle_time = (start - t0) * speedup
            ap.tick(self.vehicle_time)
            self.plant.send(self._actuators(int(self.vehicle_time * 1e6)))
            self._flush()
            self._telemetry()
            ap.health.record(start, time.monotonic() - start, late)
            # Right after the tick is the best time to read, and above ~1.2 kHz the only time: the
            # wait before a tick is then all spin and quiet, and reads nothing.
            if self._service_links(0.0, t0):
                silent_since = time.monotonic()
            next_tick += period
            if late > period:  # overrun: do not try to catch up with a burst of ticks
                next_tick = start + period
            if time.monotonic() - silent_since > PLANT_WAIT_S:
                raise FcError(f"the plant went silent for {PLANT_WAIT_S:g} s")
            self._check_plant_process()
        return 0

    def _check_plant_process(self) -> None:
        """A plant child that died ends the flight: the vehicle it simulated is gone. Say so to
        the ground stations (CRITICAL) before fc stops."""
        if self.child is None or self.child.poll() is None:
            return
        status = self.child.returncode
        how = f"killed by {signal.Signals(-status).name}" if status < 0 else f"exited with status {status}"
        text = f"plant process {how}; fc stops"
        self.autopilot.statustext(mavlink.MAV_SEVERITY_CRITICAL, text)
        self._flush()
        raise FcError(text)

    def _service_links(self, timeout: float, t0: float) -> bool:
        """Wait up to ``timeout`` for either link; take the plant's frames and a few GCS datagrams
        (then look at the clock again: a flood must not delay the tick). True if a frame came."""
        ready, _, _ = select.select(self.socks, [], [], timeout)
        frames = False
        if self.plant.sock in ready:
            for msg, truth, gps, battery in self._plant_messages():
                if self.last_frame_usec is not None and msg.time_usec <= self.last_frame_usec:
                    continue  # duplicated, or overtaken on the way: the newer sample is flying
                self.last_frame_usec = msg.time_usec
                t = (time.monotonic() - t0) * self.options.speedup
                self.autopilot.on_sensor(self._sensor_input(msg, truth, gps, battery), t)
                frames = True
        if len(ready) > (self.plant.sock in ready):
            self._service_gcs(max_datagrams=GCS_DATAGRAMS_PER_WAIT, ready=ready)
        return frames

    def close(self) -> None:
        self.stop_plant()
        self.plant.close()
        for link in (getattr(self, "gcs", None), getattr(self, "api", None)):
            if link is not None:
                link.close()
        if self.tlog is not None:
            self.tlog.close()


class BootHeartbeats:
    """HEARTBEAT with MAV_STATE_BOOT at 1 Hz from a thread, until ``stop()``: the process is up
    but not ready (its kernels compile), and a ground station should wait rather than give up.
    The main thread sends nothing on the link meanwhile."""

    def __init__(self, links: list) -> None:
        self._links = links
        self._done = threading.Event()
        self._beat()
        self._thread = threading.Thread(target=self._run, name="boot-heartbeats", daemon=True)
        self._thread.start()

    def _beat(self) -> None:
        for link, dialect in self._links:
            link.send(
                mavlink.MAVLink_heartbeat_message(
                    mavlink.MAV_TYPE_QUADROTOR,
                    dialect.autopilot,
                    mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
                    dialect.custom_mode(ALT_HOLD, False, False),
                    mavlink.MAV_STATE_BOOT,
                    3,
                )
            )

    def _run(self) -> None:
        while not self._done.wait(1.0):
            self._beat()

    def stop(self) -> None:
        self._done.set()
        self._thread.join()


def _real_time_priority(priority: int) -> None:
    """Run this process's loop under SCHED_FIFO: on a shared machine, normal scheduling lets other
    processes delay a tick by milliseconds (Linux still caps real-time tasks at 95 % of a core)."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, AttributeError, OSError) as exc:
        raise FcError(
            f"--priority {priority}: cannot switch to real-time scheduling ({exc});"
            " it needs root or CAP_SYS_NICE, or leave --priority out"
        ) from None


def _die_with_parent() -> None:
    """In the child: get SIGTERM when fc dies, however it dies (Linux prctl PR_SET_PDEATHSIG)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)
    except OSError:
        pass


def install_signal_handlers(process: FlightControllerProcess) -> None:
    def handler(signum, frame):
        process.stop = True

    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)
