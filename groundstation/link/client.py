"""The ground station's MAVLink side: one vehicle, found by its heartbeat, and the commands an
operator sends it. pymavlink does the wire; this module decides what to wait for and what an
answer means."""

from __future__ import annotations

import math
import os
import socket
import sys
import time

from pymavlink import mavutil

from fc.kernels.jit import BUILD_TIMEOUT_S
from fc.model.frames import euler_to_quat, ned_to_geodetic
from fc.navigation.targets import POSITION_LIMIT_M
from fc.process.dialects import px4_mode_name
from fc.process.modes import MODE_BY_NAME, MODE_NAMES

mavlink = mavutil.mavlink
DEFAULT_CONNECT = "udpin:0.0.0.0:14550"
BOOT_WAIT_S = BUILD_TIMEOUT_S + 60.0
"""How long a vehicle may say MAV_STATE_BOOT: fc's ahead-of-time build gives up after BUILD_TIMEOUT_S."""
BOOT_HEARTBEAT_GAP_S = 5.0
"""A booting fc heartbeats at 1 Hz: this long without one and it is not booting any more."""
RECEIVE_BUFFER_BYTES = 4 << 20
COMMAND_ATTEMPTS = 3
"""COMMAND_LONG is sent again (confirmation + 1) when its ACK does not come, as the MAVLink
command protocol says: on UDP either may be lost."""
PACED_S = 0.5
"""A vehicle that asked for TIMESYNC within this (wall time) is waiting for our answers (fc --gcs-sync
asks again every 0.5 s while it waits), so what we send is held for the next answer."""
ARRIVED_M, ARRIVED_ALT_M, ARRIVED_SPEED_MPS = 1.0, 0.5, 0.3
"""``gcs goto``: there, horizontally and in altitude (the GPS wanders by about a metre), and stopped."""
CLIMBING_MPS = 0.2
"""``gcs goto`` without --altitude flies at the altitude a vehicle climbing (or sinking) faster than this reaches."""
ARRIVAL_SPEED_MPS, ARRIVAL_MARGIN_S = 1.0, 30.0
"""How long ``gcs goto`` waits: the way at this speed (fc cruises faster) and a margin."""
RESULTS = {0: "accepted", 1: "temporarily rejected", 2: "denied", 3: "unsupported", 4: "failed", 5: "in progress"}


class VehicleError(RuntimeError):
    """The vehicle was not heard, or it refused; the message says which and why."""


class Vehicle:
    def __init__(
        self,
        connect: str = DEFAULT_CONNECT,
        timeout: float = 10.0,
        signing_key: bytes | None = None,
        system_id: int | None = None,
    ) -> None:
        """``system_id``: the vehicle to fly of several on one port (``fc --instance N`` is N + 1);
        None: the first heard. Either way, what other systems send is not ours and is dropped."""
        self.system_id = system_id
        # MAVLink 2 from the first packet: pymavlink otherwise starts in 1 and, on hearing a 2 packet,
        # swaps in a fresh parser, forgetting the signing set up on the old one
        os.environ["MAVLINK20"] = "1"
        try:
            self.conn = mavutil.mavlink_connection(
                connect, source_system=255, source_component=190, dialect=mavutil.current_dialect
            )
        except OSError as exc:
            reason = exc.strerror or exc
            raise VehicleError(f"cannot open {connect}: {reason} (is another ground station on it?)") from None
        sock = getattr(self.conn, "port", None)  # udpin/udpout: a socket
        if hasattr(sock, "setsockopt"):
            # A lockstep vehicle sends telemetry ten times faster than real time: room for a
            # second of it while we are busy (the kernel caps this at net.core.rmem_max).
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RECEIVE_BUFFER_BYTES)
        if signing_key is not None:  # sign what we send; take only what is signed with the same key
            self.conn.setup_signing(signing_key, sign_outgoing=True)
        self._start_session()
        self._write = self.conn.write
        self.conn.write = self._send_or_hold  # pymavlink writes every packet through it
        self.heartbeat = self._wait_heartbeat(connect, timeout)

    def _start_session(self) -> None:
        """What a session remembers of its vehicle, empty (``SimulatedVehicle`` starts one too)."""
        self.statustexts: list[str] = []
        self._warnings: set[int] = set()  # indices of the statustexts said at WARNING or worse
        self._timesync_requests: list[int] = []  # the vehicle's stamps, answered by answer_timesync
        self._held: list[bytes] = []  # what we sent while paced, out with the next answer
        self._paced_until = -math.inf  # wall time: till then the vehicle waits for our answers
        self._refusals: dict[int, str] = {}  # command -> the reason the vehicle last gave for refusing it
        self.recording: list | None = None  # (unix time, message) in and out, once record() is called
        self._last_heartbeat = 0.0
        self.vehicle_time: float | None = None  # the vehicle's clock: its newest ATTITUDE
        self.vehicle_heartbeat = None  # the vehicle's newest HEARTBEAT
        self._last_heartbeat_vehicle = -math.inf

    def record(self) -> list:
        """From now on keep every message received and sent (a tlog's worth) in ``recording``."""
        self.recording = []
        self.mav.set_send_callback(lambda msg, *args, **kwargs: self.recording.append((time.time(), msg)))
        return self.recording

    def _wait_heartbeat(self, connect: str, timeout: float):
        """The vehicle's first heartbeat that says it is ready. One that says MAV_STATE_BOOT (fc
        compiling its kernels, or waiting for its plant) makes us wait on, as long as it keeps
        saying so, up to BOOT_WAIT_S, with one line on stderr saying why."""
        end = time.monotonic() + timeout
        booting_since = None
        while time.monotonic() < end:
            self.answer_timesync()
            self.keepalive()
            m = self.receive(0.5)
            if m is None:
                continue
            self._take(m)  # a STATUSTEXT while the vehicle starts is kept, not lost
            if m.get_type() != "HEARTBEAT" or not is_vehicle_heartbeat(m):
                continue
            self.system_id = m.get_srcSystem()
            self.conn.target_system = m.get_srcSystem()
            self.conn.target_component = m.get_srcComponent()
            if m.system_status != mavlink.MAV_STATE_BOOT:
                return m
            if booting_since is None:
                booting_since = time.monotonic()
                print(
                    "gcs: vehicle starting: compiling its kernels (first start only) or waiting for its plant",
                    file=sys.stderr,
                    flush=True,
                )
            if time.monotonic() - booting_since > BOOT_WAIT_S:
                raise VehicleError(f"the vehicle on {connect} has been starting for {BOOT_WAIT_S:g} s; see its console")
            end = max(end, time.monotonic() + BOOT_HEARTBEAT_GAP_S)  # it is alive: keep waiting
        if booting_since is not None:
            raise VehicleError(f"the vehicle on {connect} was starting, then went silent")
        signing = self.conn.mav.signing
        if signing.secret_key is not None and (signing.badsig_count or signing.reject_count):
            raise VehicleError(f"a vehicle on {connect} is not signing with our --signing-key (or not signing)")
        which = "no vehicle" if self.system_id is None else f"no vehicle with system id {self.system_id}"
        raise VehicleError(f"{which} heard on {connect} within {timeout:g} s: is `fc --udp 14550` running?")

    @property
    def mav(self):
        return self.conn.mav

    def receive(self, timeout: float | None):
        """The next message from our vehicle, waiting up to ``timeout`` (None: only what is queued).
        Before the first heartbeat with no ``system_id``, anyone's: that heartbeat says whose."""
        end = time.monotonic() + (timeout or 0.0)
        while True:
            left = end - time.monotonic()
            m = self.conn.recv_match(blocking=timeout is not None, timeout=max(left, 0.0) if timeout else None)
            if m is None or self.system_id is None or m.get_srcSystem() == self.system_id:
                return m
            if timeout is not None and left <= 0:
                return None

    def keepalive(self, now: bool = False) -> None:
        """A GCS heartbeat every 0.5 s, of wall time and of the vehicle's time, whichever comes
        first: fc lands when they stop for FS_GCS_TIMEOUT of vehicle time, and a vehicle at
        ``--speedup N`` or in ``--lockstep`` runs its clock N or ~25 times faster than ours.

        Listening (udpin), there is nobody to send to until the vehicle has been heard; a heartbeat
        sent before that is lost, so it does not count."""
        if not getattr(self.conn, "clients", True):
            return
        vehicle_due = self.vehicle_time is not None and self.vehicle_time - self._last_heartbeat_vehicle >= 0.5
        if now or vehicle_due or time.monotonic() - self._last_heartbeat >= 0.5:
            self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self._last_heartbeat = time.monotonic()
            if self.vehicle_time is not None:
                self._last_heartbeat_vehicle = self.vehicle_time

    def answer_timesync(self) -> None:
        """Answer the vehicle's TIMESYNC requests (MAVLink's time synchronisation: our clock, its
        stamp), when we come back to read, not on reading one.

        A vehicle that asks (`fc --lockstep --gcs-sync S`) stops until it is answered and applies
        what came before the answer at the request's vehicle time. So while it asks, what we send
        is held and goes out just before the answer: every command and setpoint lands at a barrier,
        whatever the wall clock did, and the same script flies the same flight. When it has not
        asked for PACED_S, packets go out as they are sent again."""
        if not self._timesync_requests:
            if self._held and not self._paced():
                self._release()
            return
        self._release()
        for stamp in self._timesync_requests:
            self._write(self.mav.timesync_encode(time.time_ns(), stamp).pack(self.mav))
        self._timesync_requests.clear()

    def _paced(self) -> bool:
        """Whether the vehicle asked for TIMESYNC within PACED_S: it waits for our answers."""
        return time.monotonic() < self._paced_until

    def _send_or_hold(self, buf: bytes) -> None:
        if self._paced():
            self._held.append(buf)
            return
        self._release()
        self._write(buf)

    def _release(self) -> None:
        for buf in self._held:
            self._write(buf)
        self._held.clear()

    def pump(self, seconds: float, kind: str | tuple[str, ...] | None = None, condition=None):
        """Receive for up to ``seconds``; return the first ``kind`` message (of one of the kinds, a
        tuple) meeting ``condition``."""
        kinds = (kind,) if isinstance(kind, str) else kind or ()
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.answer_timesync()
            self.keepalive()
            m = self.receive(min(0.2, max(end - time.monotonic(), 0.01)))
            if m is None:
                continue
            self._take(m)
            if m.get_type() in kinds and (condition is None or condition(m)):
                return m
        return None

    def sleep(self, seconds: float) -> None:
        """Let ``seconds`` of the vehicle's time pass, reading all the while (ours, when its clock
        is not known yet): a lockstep vehicle lives ours ten times over."""
        if self.vehicle_time is None:
            self.pump(seconds)
            return
        until = self.vehicle_time + seconds
        self.pump(seconds + 5.0, "ATTITUDE", lambda m: m.time_boot_ms * 1e-3 >= until - 1e-9)

    def latest(self, kind: str, timeout: float = 2.0):
        """The newest ``kind`` message: the next one, then whatever is already queued behind it,
        so that a caller paced by the vehicle's clock does not fall behind it. A vehicle that waits
        for our TIMESYNC answers (``answer_timesync``) is read up to its next request, the end of
        the stretch it flies between two: what was queued would depend on the wall clock."""
        m = self.pump(timeout, kind)
        while m is not None:
            if self._paced():
                if self._timesync_requests:
                    break
                queued = self.receive(PACED_S)
            else:
                queued = self.receive(None)
            if queued is None:
                break
            self._take(queued)
            if queued.get_type() == kind:
                m = queued
        return m

    def _take(self, m) -> None:
        if self.recording is not None:
            self.recording.append((time.time(), m))
        kind = m.get_type()
        if kind == "ATTITUDE":
            self.vehicle_time = m.time_boot_ms * 1e-3
            self.keepalive()
        elif kind == "HEARTBEAT" and is_vehicle_heartbeat(m):
            self.vehicle_heartbeat = m
        elif kind == "TIMESYNC" and m.tc1 == 0:
            self._timesync_requests.append(m.ts1)
            self._paced_until = time.monotonic() + PACED_S
        elif kind == "STATUSTEXT":
            if statustext_continues(m) and self.statustexts:
                self.statustexts[-1] += m.text
            else:
                if m.severity <= mavlink.MAV_SEVERITY_WARNING:
                    self._warnings.add(len(self.statustexts))
                self.statustexts.append(m.text)

    def command(self, command: int, *params: float, timeout: float = 3.0) -> None:
        """COMMAND_LONG and its ACK, sent up to COMMAND_ATTEMPTS times within ``timeout``; a
        refusal raises with the vehicle's own reason."""
        p = [*params, 0, 0, 0, 0, 0, 0, 0][:7]

        def send(confirmation: int) -> None:
            self.mav.command_long_send(self.conn.target_system, self.conn.target_component, command, confirmation, *p)

        self._acknowledged(command, send, timeout)

    def command_int(
        self, command: int, frame: int, params: tuple[float, float, float, float], x: int, y: int, z: float,
        timeout: float = 3.0,
    ) -> None:  # fmt: skip
        """COMMAND_INT (a place in ``frame``: ``x`` and ``y`` latitude and longitude in 1e-7 deg in a
        global frame, ``z`` m) and its ACK, as ``command``. COMMAND_INT has no confirmation field:
        a resend is the same packet, as the protocol says."""

        def send(_: int) -> None:
            self.mav.command_int_send(
                self.conn.target_system, self.conn.target_component, frame, command, 0, 0, *params, x, y, z
            )

        self._acknowledged(command, send, timeout)

    def _acknowledged(self, command: int, send, timeout: float) -> None:
        before = len(self.statustexts)
        self.keepalive(now=True)  # the link is alive before arming: a fresh heartbeat first
        ack = None
        for confirmation in range(COMMAND_ATTEMPTS):
            send(confirmation)
            ack = self.pump(timeout / COMMAND_ATTEMPTS, "COMMAND_ACK", lambda m: m.command == command)
            if ack is not None:
                break
        if ack is None:
            raise VehicleError(f"no answer to command {command} within {timeout:g} s")
        if ack.result != mavlink.MAV_RESULT_ACCEPTED:
            self.pump(0.2)
            reasons = self.reasons_since(before)
            if reasons:
                self._refusals[command] = reasons
            elif command in self._refusals:
                # fc says a refusal's reason at most once a second (fc.process.refusals): a retry
                # within that second is refused for the reason it gave last time
                reasons = f"{self._refusals[command]} (the reason given last time; fc repeats it at most once a second)"
            else:
                reasons = "no reason given"
            raise VehicleError(f"{RESULTS.get(ack.result, ack.result)}: {reasons}")

    def orbit(self, north: float, east: float, radius: float, speed: float, altitude: float, turns: float) -> None:
        """Circle ``north``, ``east`` (m, as ``go_to``) at ``radius`` (m, negative counter-clockwise)
        and ``speed`` (m/s; NaN the vehicle's default) at ``altitude`` (m above home; NaN where it
        is), ``turns`` times round (0: for ever): DO_ORBIT as COMMAND_INT, as QGroundControl's Orbit
        and MAVSDK's do_orbit send it; yaw behaviour 0, facing the centre."""
        self._command_at(mavlink.MAV_CMD_DO_ORBIT, (radius, speed, 0.0, 2.0 * math.pi * turns), north, east, altitude)

    def _command_at(self, command: int, params: tuple, north: float, east: float, altitude: float) -> None:
        """``command`` as COMMAND_INT at a place (m about the origin, altitude above home), in
        MAV_FRAME_GLOBAL_RELATIVE_ALT_INT; a place no vehicle flies to is refused here."""
        if not math.hypot(north, east) <= POSITION_LIMIT_M:
            raise VehicleError(
                f"{north:g} m N, {east:g} m E is no place this vehicle flies to: farther than"
                f" {POSITION_LIMIT_M / 1000:g} km from the origin"
            )
        lat, lon, _ = ned_to_geodetic(north, east, 0.0)
        frame = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        self.command_int(command, frame, params, round(lat * 1e7), round(lon * 1e7), altitude)

    def reasons_since(self, before: int) -> str:
        """What the vehicle said since text ``before`` that reads as a reason: its warnings (fc
        says a refusal so), or everything when it warned of nothing. A takeoff's "complete"
        arriving meanwhile is no reason for a refusal."""
        said = range(before, len(self.statustexts))
        warned = [self.statustexts[i] for i in said if i in self._warnings]
        return "; ".join(warned or [self.statustexts[i] for i in said])

    def go_to(self, north: float, east: float, altitude: float) -> None:
        """Fly to ``north``, ``east`` (m, LOCAL_POSITION_NED's frame: about the origin, which is
        GPS_ORIGIN's place) at ``altitude`` (m above home): DO_REPOSITION as COMMAND_INT, as
        QGroundControl's "Go to location" and MAVProxy's ``guided`` send it. The vehicle takes GUIDED
        and holds the place when there."""
        # the default speed; param4 NaN: the heading as the vehicle flies it
        self._command_at(mavlink.MAV_CMD_DO_REPOSITION, (-1.0, 0.0, 0.0, math.nan), north, east, altitude)

    def state(self) -> dict:
        hb = self.pump(2.0, "HEARTBEAT", is_vehicle_heartbeat) or self.heartbeat
        att = self.pump(1.0, "ATTITUDE")
        pos = self.pump(1.0, "LOCAL_POSITION_NED")
        return {
            "mode": mode_name(hb),
            "armed": is_armed(hb),
            "roll_deg": None if att is None else math.degrees(att.roll),
            "pitch_deg": None if att is None else math.degrees(att.pitch),
            "yaw_deg": None if att is None else math.degrees(att.yaw),
            "altitude_m": None if pos is None else -pos.z,
            "north_m": None if pos is None else pos.x,
            "east_m": None if pos is None else pos.y,
            "climb_mps": None if pos is None else -pos.vz,
        }

    def set_mode(self, name: str) -> None:
        mode = mode_number(name)
        self.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode)

    def stream_attitude(
        self,
        roll: float,
        pitch: float,
        yaw: float,
        seconds: float,
        rate_hz: float = 50.0,
        altitude: float | None = None,
    ) -> None:
        """Stream SET_ATTITUDE_TARGET (and an altitude, if given) at ``rate_hz`` for ``seconds``."""
        q = [float(v) for v in euler_to_quat(math.radians(roll), math.radians(pitch), math.radians(yaw))]
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.mav.set_attitude_target_send(
                0, self.conn.target_system, self.conn.target_component, 0b111, q, 0, 0, 0, 0.5
            )
            if altitude is not None:
                self.send_altitude(altitude)
            self.pump(1.0 / rate_hz)

    def send_altitude(self, altitude: float) -> None:
        ignore_all_but_z = 0b110111111011
        self.mav.set_position_target_local_ned_send(
            0,
            self.conn.target_system,
            self.conn.target_component,
            mavlink.MAV_FRAME_LOCAL_NED,
            ignore_all_but_z,
            0,
            0,
            -altitude,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
        )

    def params(self) -> dict[str, float]:
        self.mav.param_request_list_send(self.conn.target_system, self.conn.target_component)
        values: dict[str, float] = {}
        count = None
        end = time.monotonic() + 5.0
        while time.monotonic() < end and (count is None or len(values) < count):
            m = self.pump(0.5, "PARAM_VALUE")
            if m is not None:
                values[m.param_id] = m.param_value
                count = m.param_count
        return values

    def set_param(self, name: str, value: float) -> float:
        before = len(self.statustexts)
        self.mav.param_set_send(
            self.conn.target_system, self.conn.target_component, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32
        )
        m = self.pump(3.0, "PARAM_VALUE", lambda m: m.param_id == name)
        if m is None:
            raise VehicleError(f"no answer for {name} (unknown parameter?) {self.reasons_since(before)}")
        if not math.isclose(m.param_value, value, rel_tol=1e-6, abs_tol=1e-9):
            self.pump(0.2)
            reasons = self.reasons_since(before) or "no reason given"
            raise VehicleError(f"{name} kept {m.param_value:g}: {reasons}")
        return m.param_value


def is_vehicle_heartbeat(m) -> bool:
    """A HEARTBEAT from the autopilot (component 1), not from a ground station."""
    return m.get_type() == "HEARTBEAT" and m.get_srcComponent() == 1 and m.type != mavlink.MAV_TYPE_GCS


def is_armed(heartbeat) -> bool:
    return bool(heartbeat.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)


def mode_name(heartbeat) -> str:
    """The mode a vehicle heartbeat names: ArduCopter's numbers, or PX4's (fc's offboard API link)."""
    if heartbeat.autopilot == mavlink.MAV_AUTOPILOT_PX4:
        mode = heartbeat.custom_mode
        return px4_mode_name((mode >> 16) & 0xFF, (mode >> 24) & 0xFF)
    return MODE_NAMES.get(heartbeat.custom_mode, str(heartbeat.custom_mode))


def statustext_continues(m) -> bool:
    """Whether STATUSTEXT ``m`` is the next 50 characters of the text before it (MAVLink 2's
    ``id`` and ``chunk_seq``: fc sends a longer text so), not a text of its own."""
    return bool(m.id) and m.chunk_seq > 0


def mode_number(name: str) -> int:
    if name.upper() in MODE_BY_NAME:
        return MODE_BY_NAME[name.upper()]
    if name.isdigit() and int(name) in MODE_NAMES:
        return int(name)
    raise VehicleError(f"unknown mode '{name}'; modes: {', '.join(MODE_BY_NAME)}")


def arm_when_ready(v: Vehicle, say=print, timeout: float = 15.0) -> None:
    """Arm, retrying while a pre-arm check still fails (the estimator settles after boot)."""
    end = time.monotonic() + timeout
    while True:
        try:
            v.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
            break
        except VehicleError as exc:
            if time.monotonic() > end:
                raise
            say(f"waiting: {exc}")
            v.sleep(0.5)
    say("armed")


def take_off(v: Vehicle, altitude: float, say=print) -> float:
    """NAV_TAKEOFF to ``altitude`` (m); returns the altitude reached, a second after reaching it."""
    v.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, altitude)
    say(f"taking off to {altitude:g} m")
    top = v.pump(60.0, "LOCAL_POSITION_NED", lambda m: -m.z > altitude - 0.05)
    if top is None:
        raise VehicleError(f"did not reach {altitude:g} m within 60 s")
    v.sleep(1.0)
    return -top.z


def fly_to(v: Vehicle, north: float, east: float, altitude: float | None, wait: bool, say=print) -> None:
    """``Vehicle.go_to`` at ``altitude`` (None: where the vehicle is, once it stops climbing); with
    ``wait``, until it is within ARRIVED_M of the place and ARRIVED_ALT_M of the altitude, and
    slower than ARRIVED_SPEED_MPS. A vehicle that is not there after the way at ARRIVAL_SPEED_MPS and
    ARRIVAL_MARGIN_S raises, saying where it is."""
    start = v.latest("LOCAL_POSITION_NED")
    if start is None:
        raise VehicleError("no LOCAL_POSITION_NED from the vehicle: where it is is not known")
    if altitude is None and abs(start.vz) > CLIMBING_MPS:  # a takeoff's climb: fly at the altitude it reaches
        say("waiting for the climb to end (or give --altitude)")
        start = v.pump(60.0, "LOCAL_POSITION_NED", lambda m: abs(m.vz) <= CLIMBING_MPS) or start
    altitude = -start.z if altitude is None else altitude
    v.go_to(north, east, altitude)
    say(f"flying to {north:.1f} m N, {east:.1f} m E, {altitude:.1f} m up")
    if not wait:
        return
    distance = math.hypot(north - start.x, east - start.y) + abs(altitude + start.z)
    timeout = ARRIVAL_MARGIN_S + distance / ARRIVAL_SPEED_MPS

    def there(m) -> bool:  # and stopped: a vehicle passing through at cruise speed is not there yet
        close = math.hypot(m.x - north, m.y - east) <= ARRIVED_M and abs(-m.z - altitude) <= ARRIVED_ALT_M
        return close and math.hypot(m.vx, m.vy) <= ARRIVED_SPEED_MPS

    arrived = v.pump(timeout, "LOCAL_POSITION_NED", there)
    if arrived is None:
        now = v.latest("LOCAL_POSITION_NED", 1.0)
        where = "" if now is None else f"; it is at {now.x:.1f} m N, {now.y:.1f} m E, {-now.z:.1f} m up"
        raise VehicleError(f"not there within {timeout:.0f} s{where}")
    say(f"there: {arrived.x:.1f} m N, {arrived.y:.1f} m E, {-arrived.z:.1f} m up")


def circle(v: Vehicle, north: float, east: float, radius: float, speed: float, altitude: float | None,
           turns: float, watch_s: float, say=print) -> None:  # fmt: skip
    """``Vehicle.orbit``, then once a second for ``watch_s`` (or until ``turns`` are flown) how far
    the vehicle is from the centre and how fast it goes round."""
    before = len(v.statustexts)
    v.orbit(north, east, radius, speed, math.nan if altitude is None else altitude, turns)
    way = "clockwise" if radius > 0 else "counter-clockwise"
    say(f"orbiting {north:g} m N, {east:g} m E at {abs(radius):g} m, {way}")
    end = time.monotonic() + watch_s
    while time.monotonic() < end:
        v.pump(1.0)
        m = v.latest("LOCAL_POSITION_NED", 1.0)
        if m is not None:
            say(f"{math.hypot(m.x - north, m.y - east):.1f} m from the centre at {math.hypot(m.vx, m.vy):.1f} m/s")
        done = [text for text in v.statustexts[before:] if "flown, holding" in text]
        if done:
            say(done[0])
            return


def land_and_wait(v: Vehicle, say=print, timeout: float = 120.0) -> None:
    v.command(mavlink.MAV_CMD_NAV_LAND)
    say("landing")
    landed = v.pump(timeout, "HEARTBEAT", lambda m: is_vehicle_heartbeat(m) and not is_armed(m))
    if landed is None:
        raise VehicleError(f"still armed {timeout:g} s after LAND")
    say("landed and disarmed")


def demo(v: Vehicle, altitude: float = 2.0, roll: float = 20.0, hold: float = 5.0, say=print) -> dict:
    """A first flight in one ground-station session: arm, take off, hold a roll, land."""
    arm_when_ready(v, say)
    reached = take_off(v, altitude, say)
    say(f"holding roll {roll:g} deg for {hold:g} s")
    v.stream_attitude(roll, 0.0, 0.0, hold)
    att = v.pump(1.0, "ATTITUDE")
    held = math.degrees(att.roll) if att else float("nan")
    land_and_wait(v, say)
    return {"altitude_m": reached, "roll_deg": held}
