"""The autopilot: modes, arming, setpoints, failsafes, parameters and telemetry. No sockets.

It takes decoded MAVLink messages and sensor frames, and gives back the messages to send and,
each tick, the rotor command of the one ``FlightController.tick`` that also flies in process.
Time is vehicle time in seconds since boot, given by the caller (the plant's clock in lockstep,
the wall clock in real time), so every timeout counts vehicle time.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from fc.control.controllers import make_controller
from fc.control.envelope import BODY_RATE_MAX_RADPS, VERTICAL_ACCEL_MAX_MPS2, fence_violation
from fc.control.estimator import Estimator
from fc.control.flight_controller import FlightController
from fc.control.gains import GainError
from fc.control.guard import Envelope, GuardedController, GuardState
from fc.model.frames import GPS_ORIGIN, attitude_angle, euler_to_quat, quat_to_euler, quat_to_rotation
from fc.model.signals import SETPOINT_SIZE
from fc.model.vehicle import VehicleParams
from fc.process.loop_health import LoopHealth
from fc.process.missions import MESSAGES as MISSION_MESSAGES
from fc.process.missions import mission_reply
from fc.process.modes import ALT_HOLD, GUIDED, LAND, MODE_NAMES, SETPOINT_MODES
from fc.process.params import CONTROLLER_BY_INDEX, REARM_PARAMETER, ParamTable, gains_for
from fc.process.position import GPS_TIMEOUT_S, GpsFix, global_position_int, gps_raw_int
from fc.process.profiles import Profile
from fc.process.refusals import Refusals
from fc.process.telemetry import STREAM_RATES_HZ

SYSTEM_ID = 1
COMPONENT_ID = 1
FORCE_MAGIC = 21196
FTP_ERR_FILE_NOT_FOUND = 10
PARAM_LIST_HOLDOFF_S = 1.0
"""A second PARAM_REQUEST_LIST this soon after one is ignored (single reads still answer)."""
ON_GROUND_ALTITUDE_M = 0.15
TOUCHDOWN_S = 1.0
PREARM_MAX_TILT_DEG = 15.0
PREARM_MAX_CLIMB_MPS = 0.5

ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE = 1, 2, 4
ATT_IGNORE_THRUST, ATT_IGNORE_ATTITUDE = 64, 128
POS_IGNORE_Z, POS_IGNORE_VZ, POS_IGNORE_AZ = 4, 32, 256
POS_VERTICAL_ONLY = 1 | 2 | 8 | 16 | 64 | 128 | 1024 | 2048
"""SET/POSITION_TARGET_LOCAL_NED type_mask that leaves only z, vz and afz: no horizontal loop here."""

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
DENIED = mavlink.MAV_RESULT_DENIED
TEMPORARILY_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED


def whole_number(value: float) -> int | None:
    """A COMMAND_LONG parameter read as an integer (a mode, a message id), or None when it is not
    a finite number in range: MAVSDK sends NaN in every parameter it does not use."""
    if not abs(value) < 2.0**31:  # NaN and inf fail this too
        return None
    return round(value)


def guard_envelope(values: dict[str, float]) -> Envelope:
    """The guard's envelope of a parameter set (its defaults where fc flies no user law)."""
    d = Envelope()
    return Envelope(
        values.get("GRD_TILT_MAX", d.tilt_max_deg),
        values.get("GRD_RATE_MAX", d.rate_max_dps),
        values.get("GRD_ALT_ERR", d.altitude_error_max_m),
        values.get("GRD_ENV_TIME", d.hold_s),
    )


def _default_interval(name: str) -> float:
    rate = STREAM_RATES_HZ[name]
    return 1.0 / rate if rate > 0 else math.inf


@dataclass
class SensorInput:
    """One frame from the plant: raw sensors and, when the plant sends it, the truth (13)."""

    gyro: np.ndarray
    accel: np.ndarray
    mag: np.ndarray
    baro_alt: float | None
    truth: np.ndarray | None
    dt: float
    gps_velocity: np.ndarray | None = None  # NED, m/s, on the frames with a new GPS sample
    gps_fix: GpsFix | None = None  # the whole fix of those frames (fc.process.position)


@dataclass
class AttitudeTarget:
    q: np.ndarray
    rates: np.ndarray
    mask: int
    t: float


@dataclass
class AltitudeTarget:
    h: float | None
    dh: float
    ddh: float
    t: float


class Autopilot:
    def __init__(
        self, params: ParamTable, vehicle: VehicleParams, profile: Profile, log: Callable[[str], None] = print
    ) -> None:
        self.params = params
        self.vehicle = vehicle
        self.profile = profile
        self.log = log
        self.mav = mavlink.MAVLink(None, srcSystem=SYSTEM_ID, srcComponent=COMPONENT_ID)
        self.armed = False
        self.mode = ALT_HOLD
        self.estimator = Estimator(vehicle.g)
        self.estimator.set_baro_period(1.0 / profile.baro_rate_hz)
        self.truth: np.ndarray | None = None
        self.gps_fix: GpsFix | None = None
        self.gps_fix_t = -math.inf
        self.last_sensor_t: float | None = None
        self.sensors_silent_from: float | None = None  # the last frame before a silence that fired
        self.gcs_heartbeat_t: float | None = None
        self.attitude_target: AttitudeTarget | None = None
        self.altitude_target: AltitudeTarget | None = None
        self.setpoint_stream_seen = False
        self.hold_altitude = 0.0
        self.hold_yaw = 0.0
        self.climb: tuple[float, float, float] | None = None  # (start h, target h, start t) of a takeoff
        self.land_start: tuple[float, float] | None = None  # (start h, start t)
        self.touchdown_since: float | None = None
        self.setpoint = np.zeros(SETPOINT_SIZE)
        self.command = np.zeros(4)
        self.health = LoopHealth(params["FC_RATE_HZ"])
        self.intervals = {name: _default_interval(name) for name in STREAM_RATES_HZ}
        self.next_due = dict.fromkeys(STREAM_RATES_HZ, 0.0)
        self.outbox: list = []
        self._statustext_id = 0
        self.refusals = Refusals(say=lambda text: self._event(text, mavlink.MAV_SEVERITY_WARNING))
        self.guard = GuardState()  # a user's law's trips (fc.control.guard), across parameter changes
        self._link_counts = (0, 0)  # the GCS link's bad and unsigned datagrams, as last counted
        self.gcs_datagrams = 0  # datagrams read on the GCS link (NAMED_VALUE_INT GCS_RX)
        self.param_list_t = -math.inf  # when the last full parameter list went out
        self.boot_wall = time.time()
        self.fc = self._flight_controller(params.values)

    # ---- the controller --------------------------------------------------------------------
    def _flight_controller(self, values: dict[str, float]) -> FlightController:
        """FC_CTRL's law at FC_RATE_HZ; a user's law (``fc --controller FILE``) under the guard of
        GRD_FALLBACK's built-in (``fc.control.guard``), whose trips outlive this object."""
        rate = values["FC_RATE_HZ"]
        index = int(values["FC_CTRL"])
        if index < len(CONTROLLER_BY_INDEX):
            name = CONTROLLER_BY_INDEX[index]
            controller = make_controller(name, self.vehicle, rate, **gains_for(values, name))
        else:
            law = self.params.law
            fallback = CONTROLLER_BY_INDEX[int(values["GRD_FALLBACK"])]
            controller = GuardedController(
                make_controller(law, self.vehicle, rate, **gains_for(values, law)),
                make_controller(fallback, self.vehicle, rate, **gains_for(values, fallback)),
                guard_envelope(values),
                values["GRD_BUDGET_MS"] / 1000.0,
                rate,
                self.guard,
            )
        return FlightController(controller, self.vehicle, rate, climb_rate_max=values["ALT_VEL_MAX"])

    @property
    def guarded(self) -> GuardedController | None:
        c = self.fc.controller
        return c if isinstance(c, GuardedController) else None

    def apply_params(self) -> None:
        """Fly with the current parameter values: a new controller at the current rate. A law that
        flies on (a gain changed, not the law) keeps its memory and the last rotor command, so a
        gain set in flight does not empty an integrator."""
        old = self.fc
        self.fc = self._flight_controller(self.params.values)
        self.health.period = 1.0 / self.rate_hz
        if old.rate_hz == self.fc.rate_hz:
            pairs = [(old.controller, self.fc.controller)]
            if isinstance(old.controller, GuardedController) and isinstance(self.fc.controller, GuardedController):
                pairs = [
                    (old.controller.user, self.fc.controller.user),
                    (old.controller.trusted, self.fc.controller.trusted),
                ]
            for before, after in pairs:
                if getattr(before, "law", None) is not None and before.law is getattr(after, "law", None):
                    after.memory[:] = before.memory
            self.fc.last_command = old.last_command.copy()

    def validate(self, values: dict[str, float]) -> str | None:
        """Why a parameter set cannot fly (a gain/rate pair outside its bound), or None."""
        if values["FENCE_ALT_MIN"] >= values["FENCE_ALT_MAX"]:
            lo, hi = values["FENCE_ALT_MIN"], values["FENCE_ALT_MAX"]
            return f"FENCE_ALT_MIN ({lo:g} m) must be below FENCE_ALT_MAX ({hi:g} m)"
        switching = values["FC_CTRL"] != self.params["FC_CTRL"] or values.get(REARM_PARAMETER, 0.0) == 1.0
        if self.armed and switching:
            x = self.state()
            outside = None if x is None else guard_envelope(values).violation(x, self.setpoint)
            if x is None or outside:
                return f"the controller changes in flight only inside the guard's envelope ({outside or 'no state'})"
        try:
            self._flight_controller(values)
        except (GainError, ValueError) as exc:
            return str(exc)
        return None

    @property
    def rate_hz(self) -> float:
        return self.params["FC_RATE_HZ"]

    # ---- state -----------------------------------------------------------------------------
    def state(self) -> np.ndarray | None:
        """What the controller flies on: the truth (ideal profile) or the estimate."""
        if self.profile.truth_to_controller:
            return self.truth
        return self.estimator.state() if self.estimator.started else None

    def altitude(self) -> float:
        x = self.state()
        return 0.0 if x is None else float(-x[2])

    def climb_rate(self) -> float:
        x = self.state()
        return 0.0 if x is None else float(-x[5])

    def on_sensor(self, frame: SensorInput, t: float) -> None:
        if self.last_sensor_t is None:
            self.log("plant connected")
            self.statustext(mavlink.MAV_SEVERITY_INFO, "plant connected")
        self.last_sensor_t = t
        if frame.truth is not None:
            self.truth = frame.truth
        self.estimator.update(frame.gyro, frame.accel, frame.mag, frame.baro_alt, frame.dt, frame.gps_velocity)
        if frame.gps_fix is not None:
            self.gps_fix, self.gps_fix_t = frame.gps_fix, t

    def gps_fix_now(self, t: float) -> GpsFix | None:
        """The plant's last GPS fix, unless it is older than GPS_TIMEOUT_S."""
        if self.gps_fix is None or t - self.gps_fix_t > GPS_TIMEOUT_S:
            return None
        return self.gps_fix

    def plant_alive(self, t: float) -> bool:
        return self.last_sensor_t is not None and t - self.last_sensor_t <= self.params["FS_SENS_TIMEOUT"]

    # ---- events ----------------------------------------------------------------------------
    def statustext(self, severity: int, text: str) -> None:
        """STATUSTEXT, in 50-character chunks (MAVLink 2 id/chunk_seq) when longer."""
        self._statustext_id = self._statustext_id % 65535 + 1
        chunks = [text[i : i + 50] for i in range(0, max(len(text), 1), 50)]
        for seq, chunk in enumerate(chunks):
            ident = self._statustext_id if len(chunks) > 1 else 0
            self.outbox.append(mavlink.MAVLink_statustext_message(severity, chunk.encode(), ident, seq))

    def _event(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        self.log(text)
        self.statustext(severity, text)

    def _set_mode(self, mode: int, t: float, why: str = "") -> None:
        self.mode = mode
        self.hold_altitude = self.altitude()
        x = self.state()
        self.hold_yaw = quat_to_euler(x[6:10])[2] if x is not None else 0.0
        self.climb = None
        self.attitude_target = None
        self.altitude_target = None
        self.setpoint_stream_seen = False
        self.land_start = (self.hold_altitude, t) if mode == LAND else None
        self.touchdown_since = None
        self._event(
            f"mode {MODE_NAMES[mode]}" + (f": {why}" if why else ""),
            mavlink.MAV_SEVERITY_WARNING if why else mavlink.MAV_SEVERITY_INFO,
        )

    def arm(self, t: float, force: bool = False) -> tuple[int, str]:
        if self.armed:
            return ACCEPTED, "already armed"
        if not force:
            if not self.plant_alive(t):
                return TEMPORARILY_REJECTED, "pre-arm: no data from the plant"
            x = self.state()
            if (
                x is None
                or not np.all(np.isfinite(x))
                or (not self.profile.truth_to_controller and not self.estimator.valid)
            ):
                return TEMPORARILY_REJECTED, "pre-arm: attitude/altitude estimate not valid yet"
            tilt = math.degrees(math.acos(max(-1.0, min(1.0, quat_to_rotation(x[6:10])[2, 2]))))
            if tilt > PREARM_MAX_TILT_DEG or abs(x[5]) > PREARM_MAX_CLIMB_MPS:
                return TEMPORARILY_REJECTED, (
                    f"pre-arm: not on the ground or hovering (tilt {tilt:.0f} deg, climb {-x[5]:.1f} m/s)"
                )
        self.fc.reset()
        self.guard.clock_s = 0.0
        self.armed = True
        self.outbox.append(self._build("HOME_POSITION", t))  # home is set at arming, as PX4 and ArduPilot say
        self._set_mode(self.mode, t)
        self._event("armed" + (" (forced)" if force else ""))
        return ACCEPTED, ""

    def disarm(self, t: float, force: bool = False, why: str = "") -> tuple[int, str]:
        if not self.armed:
            return ACCEPTED, "already disarmed"
        if not force and self.altitude() > 0.3 and not why:
            return DENIED, "refusing to disarm in the air (force with param2 = 21196)"
        self.armed = False
        self.command = np.zeros(4)
        self._event("disarmed" + (f": {why}" if why else ""))
        return ACCEPTED, ""

    # ---- the tick --------------------------------------------------------------------------
    def tick(self, t: float) -> np.ndarray:
        """One control period: failsafes, the setpoint of the mode, the controller; rotor speeds."""
        self._failsafes(t)
        self.refusals.flush(t)
        x = self.state()
        if not self.armed or x is None:
            self.command = np.zeros(4)
            return self.command
        self.setpoint = self._build_setpoint(t, x)
        self.command = self.fc.tick(x, self.setpoint, t)
        while self.guard.pending:
            text = self.guard.pending.pop(0)
            self.log(text)
            self.statustext(mavlink.MAV_SEVERITY_CRITICAL, text)
        if self.mode == LAND:
            self._touchdown(t)
        return self.command

    def _failsafes(self, t: float) -> None:
        self._sensor_failsafe(t)
        if self.armed and self.mode in SETPOINT_MODES and self.setpoint_stream_seen:
            last = max(s.t for s in (self.attitude_target, self.altitude_target) if s is not None)
            if t - last > self.params["FS_SP_TIMEOUT"]:
                self._set_mode(ALT_HOLD, t, f"failsafe: setpoints silent for {self.params['FS_SP_TIMEOUT']:g} s")
        if (
            self.armed
            and self.mode != LAND
            and self.gcs_heartbeat_t is not None
            and t - self.gcs_heartbeat_t > self.params["FS_GCS_TIMEOUT"]
        ):
            self._set_mode(LAND, t, f"failsafe: no GCS heartbeat for {self.params['FS_GCS_TIMEOUT']:g} s")

    def _sensor_failsafe(self, t: float) -> None:
        """Sensor frames silent for FS_SENS_TIMEOUT: CRITICAL, and LAND if armed (on the last
        estimate, which is all there is); said again when frames return. Vehicle time: in
        lockstep a silent plant stops the clock, so this fires only in real time."""
        if self.last_sensor_t is None:
            return
        silent = t - self.last_sensor_t > self.params["FS_SENS_TIMEOUT"]
        if silent and self.sensors_silent_from is None:
            self.sensors_silent_from = self.last_sensor_t
            timeout = self.params["FS_SENS_TIMEOUT"]
            self._event(f"no sensor data for {timeout:g} s", mavlink.MAV_SEVERITY_CRITICAL)
            if self.armed and self.mode != LAND:
                self._set_mode(LAND, t, f"failsafe: sensors silent for {timeout:g} s")
        elif not silent and self.sensors_silent_from is not None:
            self._event(f"sensor data back after {self.last_sensor_t - self.sensors_silent_from:.2f} s of silence")
            self.sensors_silent_from = None

    def _build_setpoint(self, t: float, x: np.ndarray) -> np.ndarray:
        sp = np.zeros(SETPOINT_SIZE)
        sp[0:4] = euler_to_quat(0.0, 0.0, self.hold_yaw)
        sp[10] = self.hold_altitude
        att = self.attitude_target
        if self.mode in SETPOINT_MODES and att is not None:
            if not att.mask & ATT_IGNORE_ATTITUDE:
                sp[0:4] = att.q
            for i, bit in enumerate((ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE)):
                if not att.mask & bit:
                    sp[4 + i] = att.rates[i]
        alt = self.altitude_target
        if self.mode in SETPOINT_MODES and alt is not None:
            if alt.h is not None:
                sp[10] = alt.h
            sp[11], sp[12] = alt.dh, alt.ddh
        if self.climb is not None:
            start, target, t0 = self.climb
            speed = self.params["TKOFF_SPEED"]
            h = start + speed * (t - t0)
            if h >= target:
                self.climb = None
                self.hold_altitude = target
                self._event(f"takeoff complete at {target:g} m")
                sp[10] = target
            else:
                sp[10], sp[11] = h, speed
        if self.land_start is not None:
            start, t0 = self.land_start
            speed = self.params["LAND_SPEED"]
            sp[10] = max(start - speed * (t - t0), -1.0)
            sp[11] = -speed if sp[10] > -1.0 else 0.0
        return sp

    def _touchdown(self, t: float) -> None:
        if self.altitude() < ON_GROUND_ALTITUDE_M and abs(self.climb_rate()) < 0.2:
            if self.touchdown_since is None:
                self.touchdown_since = t
            elif t - self.touchdown_since >= TOUCHDOWN_S:
                self.disarm(t, why="landed")
        else:
            self.touchdown_since = None

    # ---- messages in -----------------------------------------------------------------------
    def handle(self, msg, t: float) -> None:
        """A decoded message from a ground station; answers go to ``outbox``."""
        kind = msg.get_type()
        if kind in MISSION_MESSAGES:  # no mission here: answered at once (fc.process.missions)
            if self._for_us(msg):
                self.outbox.append(mission_reply(msg))
            return
        handler = getattr(self, f"_on_{kind.lower()}", None)
        if handler is None:
            return
        try:
            handler(msg, t)
        except Exception as exc:  # no packet may stop the flight controller; each is counted
            self.refusals.refuse("RJ_ERROR", f"{kind} ignored: {exc.__class__.__name__}: {exc}", t)

    def _for_us(self, msg) -> bool:
        return getattr(msg, "target_system", SYSTEM_ID) in (0, SYSTEM_ID) and getattr(
            msg, "target_component", COMPONENT_ID
        ) in (0, COMPONENT_ID)

    def link_errors(self, link, t: float) -> None:
        """The GCS link's malformed and unsigned datagrams so far (``fc.process.link.UdpLink`` counts them),
        as refusals: counted, and said at a bounded rate."""
        bad = link.bad_packets - self._link_counts[0]
        unsigned = link.unsigned_rejected - self._link_counts[1]
        if bad:
            self.refusals.refuse("RJ_FRAME", "ignoring malformed MAVLink on the GCS link", t, bad)
        if unsigned:
            host, port = link.last_unsigned_from or ("?", 0)
            text = f"ignoring MAVLink from {host}:{port}: not signed with our key (--signing-key)"
            self.refusals.refuse("RJ_SIGN", text, t, unsigned)
        self._link_counts = (link.bad_packets, link.unsigned_rejected)
        self.gcs_datagrams = link.datagrams

    def _on_heartbeat(self, msg, t: float) -> None:
        if msg.type == mavlink.MAV_TYPE_GCS or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
            if self.gcs_heartbeat_t is None:
                self.log("ground station connected")
            self.gcs_heartbeat_t = t

    def _ack(self, command: int, result: int, text: str = "", t: float = 0.0) -> None:
        """Every COMMAND_LONG gets its COMMAND_ACK; a refusal's reason is counted and said at a
        bounded rate (``fc.process.refusals``)."""
        self.outbox.append(mavlink.MAVLink_command_ack_message(command, result, 0, 0, 0, 0))
        if text and result == ACCEPTED:
            self.statustext(mavlink.MAV_SEVERITY_INFO, text)
        elif result not in (ACCEPTED, UNSUPPORTED):
            reason = "RJ_TKOFF" if command == mavlink.MAV_CMD_NAV_TAKEOFF else "RJ_CMD"
            self.refusals.refuse(reason, text or f"command {command} refused", t)

    def _on_command_int(self, msg, t: float) -> None:
        if self._for_us(msg):
            self._ack(msg.command, UNSUPPORTED)

    def _on_command_long(self, msg, t: float) -> None:
        if not self._for_us(msg):
            return
        c = msg.command
        if c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            arm = whole_number(msg.param1)
            if arm not in (0, 1):
                self._ack(c, DENIED, f"arm/disarm: param1 {msg.param1:g} must be 1 (arm) or 0 (disarm)", t)
                return
            force = whole_number(msg.param2) == FORCE_MAGIC  # NaN (MAVSDK's "unused") is no force
            result, text = self.arm(t, force) if arm else self.disarm(t, force)
            self._ack(c, result, text if result != ACCEPTED else "", t)
        elif c == mavlink.MAV_CMD_DO_SET_MODE:
            mode = whole_number(msg.param2)
            if mode is None:
                self._ack(c, DENIED, f"set mode: param2 {msg.param2:g} is not a mode number", t)
            else:
                self._ack(c, *self._request_mode(mode, t), t)
        elif c == mavlink.MAV_CMD_NAV_TAKEOFF:
            self._ack(c, *self._takeoff(msg.param7, t), t)
        elif c == mavlink.MAV_CMD_NAV_LAND:
            if not self.armed:
                self._ack(c, TEMPORARILY_REJECTED, "land: not armed", t)
            else:
                if self.mode != LAND:
                    self._set_mode(LAND, t)
                self._ack(c, ACCEPTED)
        elif c == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            msgid = whole_number(msg.param1)
            if msgid is None or not math.isfinite(msg.param2):
                self._ack(c, DENIED, "set_message_interval: param1 and param2 must be numbers", t)
            else:
                self._ack(c, *self._set_interval(msgid, msg.param2), t)
        elif c == mavlink.MAV_CMD_REQUEST_MESSAGE:
            msgid = whole_number(msg.param1)
            built = None if msgid is None else self._build(self._name_of(msgid), t)
            if built is None:
                self._ack(c, DENIED, f"request_message: cannot send message {msg.param1:g}", t)
            else:
                self._ack(c, ACCEPTED)
                self.outbox.extend(built if isinstance(built, list) else [built])
        elif c == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._ack(c, ACCEPTED)
            self.outbox.append(self._build("AUTOPILOT_VERSION", t))
        else:
            self._ack(c, UNSUPPORTED)

    def _on_set_mode(self, msg, t: float) -> None:
        if msg.target_system in (0, SYSTEM_ID):
            _result, text = self._request_mode(int(msg.custom_mode), t)
            if text:
                self.refusals.refuse("RJ_CMD", f"SET_MODE refused: {text}", t)

    def _request_mode(self, mode: int, t: float) -> tuple[int, str]:
        if mode not in MODE_NAMES:
            return DENIED, f"unknown mode {mode}; modes: " + ", ".join(f"{n} {k}" for k, n in MODE_NAMES.items())
        if mode == LAND and not self.armed:
            return TEMPORARILY_REJECTED, "LAND: not armed"
        if mode != self.mode:
            self._set_mode(mode, t)
        return ACCEPTED, ""

    def _fence(self, altitude: float) -> str | None:
        return fence_violation(altitude, self.params["FENCE_ALT_MIN"], self.params["FENCE_ALT_MAX"])

    def _takeoff(self, altitude: float, t: float) -> tuple[int, str]:
        if not self.armed:
            return TEMPORARILY_REJECTED, "takeoff: arm first"
        outside = self._fence(altitude) if math.isfinite(altitude) else "altitude is not a finite number"
        if outside or altitude <= 0.0:
            return DENIED, f"takeoff refused: {outside or f'altitude {altitude:g} m is not above the ground'}"
        if self.mode not in SETPOINT_MODES:
            self._set_mode(GUIDED, t)
        self.climb = (self.altitude(), float(altitude), t)
        self.altitude_target = None
        self._event(f"takeoff to {altitude:g} m")
        return ACCEPTED, ""

    def _name_of(self, msgid: int) -> str | None:
        cls = mavlink.mavlink_map.get(msgid)
        return None if cls is None else cls.msgname

    def _set_interval(self, msgid: int, interval_us: float) -> tuple[int, str]:
        name = self._name_of(msgid)
        if name not in STREAM_RATES_HZ:
            return DENIED, f"set_message_interval: message {msgid} is not a stream of this vehicle"
        if interval_us < 0:
            self.intervals[name] = math.inf
        elif interval_us == 0:
            self.intervals[name] = _default_interval(name)
        else:
            self.intervals[name] = max(interval_us * 1e-6, 1.0 / self.rate_hz)
        return ACCEPTED, ""

    def _setpoint_mode(self, kind: str, t: float) -> bool:
        if self.mode in SETPOINT_MODES:
            return True
        self.refusals.refuse("RJ_MODE", f"{kind} ignored: mode {MODE_NAMES[self.mode]}, setpoints need GUIDED", t)
        return False

    def _on_set_attitude_target(self, msg, t: float) -> None:
        if not self._for_us(msg) or not self._setpoint_mode("SET_ATTITUDE_TARGET", t):
            return
        mask = int(msg.type_mask)
        q = np.array(msg.q, dtype=float)
        rates = np.array([msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate], dtype=float)
        if not mask & ATT_IGNORE_ATTITUDE:
            n = math.sqrt(sum(v * v for v in msg.q))  # inf or NaN when a component is
            if not abs(n - 1.0) <= 1e-3:  # written so that NaN is refused too
                text = f"SET_ATTITUDE_TARGET ignored: |q| = {n:.4g}, not a unit quaternion"
                self.refusals.refuse("RJ_ATT_Q", text, t)
                return
            q /= n
        used = [not mask & bit for bit in (ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE)]
        if any(u and not abs(w) <= BODY_RATE_MAX_RADPS for u, w in zip(used, rates, strict=True)):
            text = f"SET_ATTITUDE_TARGET ignored: body rates must be finite, within {BODY_RATE_MAX_RADPS:g} rad/s"
            self.refusals.refuse("RJ_ATT_W", text, t)
            return
        self.attitude_target = AttitudeTarget(q, rates, mask, t)
        self.setpoint_stream_seen = True

    def _on_set_position_target_local_ned(self, msg, t: float) -> None:
        if not self._for_us(msg) or not self._setpoint_mode("SET_POSITION_TARGET_LOCAL_NED", t):
            return
        m = int(msg.type_mask)
        used = [not m & POS_IGNORE_Z, not m & POS_IGNORE_VZ, not m & POS_IGNORE_AZ]
        bounds = (math.inf, self.params["ALT_VEL_MAX"], VERTICAL_ACCEL_MAX_MPS2)
        if any(u and not abs(v) <= b for u, v, b in zip(used, (msg.z, msg.vz, msg.afz), bounds, strict=True)):
            self.refusals.refuse(
                "RJ_ALT",
                "SET_POSITION_TARGET_LOCAL_NED ignored: z, vz, afz must be finite, |vz| <= ALT_VEL_MAX"
                f" ({bounds[1]:g} m/s), |afz| <= {bounds[2]:g} m/s^2",
                t,
            )
            return
        outside = self._fence(-msg.z) if used[0] else None
        if outside:
            self.refusals.refuse("RJ_FENCE", f"altitude setpoint refused: {outside}", t)
            return
        h = -msg.z if used[0] else (self.altitude_target.h if self.altitude_target else self.hold_altitude)
        self.climb = None
        self.altitude_target = AltitudeTarget(h, -msg.vz if used[1] else 0.0, -msg.afz if used[2] else 0.0, t)
        self.setpoint_stream_seen = True

    def _param_value(self, name: str):
        names = self.params.names()
        return mavlink.MAVLink_param_value_message(
            name.encode(), self.params[name], mavlink.MAV_PARAM_TYPE_REAL32, len(names), names.index(name)
        )

    def _on_param_request_list(self, msg, t: float) -> None:
        if not self._for_us(msg):
            return
        if t - self.param_list_t < PARAM_LIST_HOLDOFF_S:  # one request must not buy 30 answers at any rate
            self.refusals.refuse(
                "RJ_PLIST", f"PARAM_REQUEST_LIST ignored: a list went out {t - self.param_list_t:.2f} s ago", t
            )
            return
        self.param_list_t = t
        self.outbox.extend(self._param_value(n) for n in self.params.names())

    def _on_param_request_read(self, msg, t: float) -> None:
        if not self._for_us(msg):
            return
        names = self.params.names()
        name = (
            msg.param_id.rstrip("\x00")
            if msg.param_index < 0
            else (names[msg.param_index] if msg.param_index < len(names) else "")
        )
        if name in names:
            self.outbox.append(self._param_value(name))

    def _on_param_set(self, msg, t: float) -> None:
        if not self._for_us(msg):
            return
        name = msg.param_id.rstrip("\x00")
        if name not in self.params.names():
            self.refusals.refuse("RJ_PARAM", f"PARAM_SET: unknown parameter {name!r}", t)
            return
        reason = self.params.set(name, float(msg.param_value), self.armed, self.validate)
        if reason:
            self.refusals.refuse("RJ_PARAM", f"{name} refused: {reason}", t)
        else:
            rearm = name == REARM_PARAMETER and self.params[name] == 1.0
            if rearm:
                self.params.values[name] = 0.0  # a command, not a setting: it reads 0 again
            self.apply_params()
            if rearm and self.guard.tripped and self.guarded is not None:
                self.guarded.rearm()  # the user's memory restarts from zero
                self._event(f"guard: {self.params.law.name} re-armed, its memory restarted")
            self.log(f"parameter {name} = {self.params[name]:g}")
        self.outbox.append(self._param_value(name))

    def _on_timesync(self, msg, t: float) -> None:
        if msg.tc1 == 0:  # a request; a reply's tc1 must not be 0 (that would read as a request)
            self.outbox.append(mavlink.MAVLink_timesync_message(max(int(t * 1e9), 1), msg.ts1))

    def _on_file_transfer_protocol(self, msg, t: float) -> None:
        """FTP is not offered: NAK every request, so MAVProxy falls back to the parameter protocol."""
        request = bytes(msg.payload)
        seq = (int.from_bytes(request[0:2], "little") + 1) % 65536
        nak = bytearray(251)
        nak[0:2] = seq.to_bytes(2, "little")
        nak[2] = request[2]  # session
        nak[3] = 129  # NAK
        nak[4] = 1  # size of data: one error code
        nak[5] = request[3]  # the opcode that failed
        nak[12] = FTP_ERR_FILE_NOT_FOUND  # as ArduPilot's GCS_FTP: MAVProxy then asks for the parameters
        self.outbox.append(
            mavlink.MAVLink_file_transfer_protocol_message(0, msg.get_srcSystem(), msg.get_srcComponent(), nak)
        )

    # ---- messages out ----------------------------------------------------------------------
    def telemetry(self, t: float) -> list:
        """Every stream that is due at vehicle time ``t``."""
        out = []
        for name, interval in self.intervals.items():
            if t >= self.next_due[name]:
                self.next_due[name] = max(self.next_due[name] + interval, t) if interval != math.inf else math.inf
                built = self._build(name, t)
                if built is not None:
                    out.extend(built if isinstance(built, list) else [built])
        return out

    def _build(self, name: str | None, t: float):
        ms = int(t * 1000) & 0xFFFFFFFF
        x = self.state()
        if name == "HEARTBEAT":
            base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if self.armed else 0)
            # BOOT until the plant is heard: a ground station should wait, not try to arm
            status = (
                mavlink.MAV_STATE_ACTIVE
                if self.armed
                else (mavlink.MAV_STATE_STANDBY if self.last_sensor_t is not None else mavlink.MAV_STATE_BOOT)
            )
            return mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_GENERIC, base, self.mode, status, 3
            )
        if name == "SYS_STATUS":
            sensors = (
                mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
                | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
                | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            )
            healthy = sensors if self.plant_alive(t) else 0
            # the altitude fence is a sensor in MAVLink's sense: MAVProxy says "fence breach" unless healthy
            sensors |= mavlink.MAV_SYS_STATUS_GEOFENCE
            if self.altitude() <= self.params["FENCE_ALT_MAX"]:
                healthy |= mavlink.MAV_SYS_STATUS_GEOFENCE
            if self.profile.gps_rate_hz > 0:  # MAVSDK's "global position ok" reads this bit
                sensors |= mavlink.MAV_SYS_STATUS_SENSOR_GPS
                if self.gps_fix_now(t) is not None:
                    healthy |= mavlink.MAV_SYS_STATUS_SENSOR_GPS
            load = min(1000, int(self.health.load() * 1000))
            comm = min(self.refusals.total("RJ_FRAME") + self.refusals.total("RJ_SIGN"), 65535)
            refused = min(self.refusals.total(), 65535)
            overruns = min(self.health.overruns, 65535)
            # voltage UINT16_MAX and current/remaining -1: "no battery" (a simulated vehicle has none);
            # errors_comm: datagrams that were not MAVLink for us; errors_count1: every refused input;
            # errors_count2: loop overruns
            return mavlink.MAVLink_sys_status_message(
                sensors, sensors, healthy, load, 65535, -1, -1, 0, comm, refused, overruns, 0, 0, 0, 0, 0
            )
        if name == "NAMED_VALUE_INT":
            counts = {"GCS_RX": self.gcs_datagrams, **self.refusals.counters()}
            if self.params.law is not None:
                counts["GRD_TRIPS"] = self.guard.trips
            return [
                mavlink.MAVLink_named_value_int_message(ms, name.encode(), min(n, 2**31 - 1))
                for name, n in counts.items()
            ]
        if name == "SYSTEM_TIME":
            return mavlink.MAVLink_system_time_message(int((self.boot_wall + t) * 1e6), ms)
        if name == "NAMED_VALUE_FLOAT":
            h = self.health
            out = [
                mavlink.MAVLink_named_value_float_message(ms, b"LOOP_HZ", h.achieved_rate_hz()),
                mavlink.MAVLink_named_value_float_message(ms, b"JITTER_P99", h.jitter_p99_ms()),
                mavlink.MAVLink_named_value_float_message(ms, b"OVERRUNS", float(h.overruns)),
            ]
            if self.truth is not None and not self.profile.truth_to_controller and self.estimator.started:
                # only a simulator can say how wrong the estimate is: worth showing
                x = self.estimator.state()
                error = math.degrees(attitude_angle(x[6:10], self.truth[6:10]))
                out.append(mavlink.MAVLink_named_value_float_message(ms, b"EST_ATT", error))
                out.append(mavlink.MAVLink_named_value_float_message(ms, b"EST_ALT", float(self.truth[2] - x[2])))
            return out
        if name in ("GPS_RAW_INT", "GLOBAL_POSITION_INT"):  # none without a fresh fix (fc.process.position)
            fix = self.gps_fix_now(t)
            if fix is None:
                return None
            if name == "GPS_RAW_INT":
                return gps_raw_int(fix, int(t * 1e6))
            yaw = 0.0 if x is None else quat_to_euler(x[6:10])[2]
            return global_position_int(fix, self.altitude(), yaw, ms)
        if name == "AUTOPILOT_VERSION":
            caps = (
                mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                # the mission protocol's INT messages are answered (fc.process.missions: an empty
                # mission); without the bit MAVSDK refuses its mission calls before it asks
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
            )
            return mavlink.MAVLink_autopilot_version_message(
                caps, 0x00010000, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0, [0] * 18
            )
        if name == "HOME_POSITION":  # asked for by MAVSDK and QGC; home is the local origin
            lat, lon, alt = GPS_ORIGIN
            return mavlink.MAVLink_home_position_message(
                round(lat * 1e7), round(lon * 1e7), round(alt * 1000), 0, 0, 0, [1.0, 0, 0, 0], 0, 0, 0, 0
            )
        if name == "EXTENDED_SYS_STATE":  # the landed state, which MAVSDK and QGC show
            landed = (
                mavlink.MAV_LANDED_STATE_IN_AIR
                if self.armed and self.altitude() > ON_GROUND_ALTITUDE_M
                else mavlink.MAV_LANDED_STATE_ON_GROUND
            )
            return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED, landed)
        if name == "SERVO_OUTPUT_RAW":
            pwm = [int(1000 + 1000 * min(max(w / self.vehicle.rotor_max, 0.0), 1.0)) for w in self.command]
            return mavlink.MAVLink_servo_output_raw_message(int(t * 1e6) & 0xFFFFFFFF, 0, *pwm, *([0] * 12))
        if x is None:
            return None
        if name == "ATTITUDE":
            r, p, y = quat_to_euler(x[6:10])
            return mavlink.MAVLink_attitude_message(ms, r, p, y, x[10], x[11], x[12])
        if name == "ATTITUDE_QUATERNION":
            return mavlink.MAVLink_attitude_quaternion_message(ms, *x[6:10], x[10], x[11], x[12], [1.0, 0.0, 0.0, 0.0])
        if name == "ATTITUDE_TARGET":
            sp = self.setpoint
            thrust = float(self.fc.last_wrench[0]) / (4 * self.vehicle.kf * self.vehicle.rotor_max**2)
            return mavlink.MAVLink_attitude_target_message(
                ms, 0, [float(v) for v in sp[0:4]], sp[4], sp[5], sp[6], min(max(thrust, 0.0), 1.0)
            )
        if name == "LOCAL_POSITION_NED":
            return mavlink.MAVLink_local_position_ned_message(ms, x[0], x[1], x[2], x[3], x[4], x[5])
        if name == "POSITION_TARGET_LOCAL_NED":
            sp = self.setpoint
            return mavlink.MAVLink_position_target_local_ned_message(
                ms, mavlink.MAV_FRAME_LOCAL_NED, POS_VERTICAL_ONLY, 0, 0, -sp[10], 0, 0, -sp[11], 0, 0, -sp[12], 0, 0
            )
        return None
