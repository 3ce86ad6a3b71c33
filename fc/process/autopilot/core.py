"""The autopilot: modes, arming, setpoints, failsafes, parameters and telemetry. No sockets.

It takes decoded MAVLink messages and sensor frames, and gives back the messages to send and,
each tick, the rotor command of the one ``FlightController.tick`` that also flies in process.
Time is vehicle time in seconds since boot, given by the caller (the plant's clock in lockstep,
the wall clock in real time), so every timeout counts vehicle time.

Its parts are objects of their own, one module each, each with its own memory:

- ``self.commands``: COMMAND_LONG/INT and SET_MODE, each answered at once (no memory);
- ``self.setpoints``: the newest target of each setpoint stream, what commands the vertical axis;
- ``self.navigation``: the position loop, the navigator (its task, target and home), DO_ORBIT's circle;
- ``self.failsafes``: what fired and since when;
- ``self.streams``: each telemetry stream's interval and when it is next due;
- ``self.parameters``: when the last parameter list went out.

They read the vehicle through the autopilot's queries (``state``, ``here``, ``altitude``,
``position_known``) and act through its calls (``set_mode``, ``event``, ``arm``, ``disarm``,
``takeoff``, ``hold``, ``start_landing``, ``apply_params``) or each other's (a command's go-to
is ``navigation.go_to_command``). The autopilot keeps what the vehicle holds (mode, armed, the
held heading and altitude, a takeoff's climb, a landing) and builds each tick's setpoint.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from fc.control.controllers import make_controller
from fc.control.envelope import fence_violation
from fc.control.flight_controller import FlightController
from fc.control.gains import GainError
from fc.control.guard import Envelope, GuardedController, GuardState
from fc.estimation.estimator import POSITION_REGAINED, POSITION_RESET, Estimator, SensorFigures
from fc.model.frames import euler_to_quat, quat_to_euler, quat_to_rotation
from fc.model.signals import SETPOINT_SIZE
from fc.model.vehicle import VehicleParams
from fc.navigation.fence import outside
from fc.process.autopilot.base import (
    ACCEPTED,
    COMPONENT_ID,
    DENIED,
    PREARM_MAX_CLIMB_MPS,
    PREARM_MAX_TILT_DEG,
    SYSTEM_ID,
    TEMPORARILY_REJECTED,
    SensorInput,
)
from fc.process.autopilot.commands import Commands
from fc.process.autopilot.failsafes import Failsafes
from fc.process.autopilot.navigation import Navigation
from fc.process.autopilot.parameters import ParameterProtocol
from fc.process.autopilot.setpoints import Setpoints
from fc.process.autopilot.streams import Streams
from fc.process.dialects import DIALECTS, Dialect
from fc.process.loop_health import LoopHealth
from fc.process.missions import MESSAGES as MISSION_MESSAGES
from fc.process.missions import MissionStore
from fc.process.modes import ALT_HOLD, AUTO, CIRCLE, GUIDED, LAND, LOITER, MODE_NAMES, RTL, SETPOINT_MODES
from fc.process.params import CONTROLLER_BY_INDEX, PLANT_PARAMETERS, REARM_PARAMETER, ParamTable, gains_for
from fc.process.position import GPS_TIMEOUT_S, GpsFix
from fc.process.power import BATTERY_TIMEOUT_S, BatteryReading
from fc.process.profiles import Profile
from fc.process.refusals import Refusals


def guard_envelope(values: dict[str, float]) -> Envelope:
    """The guard's envelope of a parameter set (its defaults where fc flies no user law)."""
    d = Envelope()
    return Envelope(
        values.get("GRD_TILT_MAX", d.tilt_max_deg),
        values.get("GRD_RATE_MAX", d.rate_max_dps),
        values.get("GRD_ALT_ERR", d.altitude_error_max_m),
        values.get("GRD_ENV_TIME", d.hold_s),
    )


def plausible_state(x: np.ndarray) -> bool:
    """A state a vehicle can be in: finite, within 1000 km and 500 m/s of home, a unit quaternion
    (to 10 %), body rates within an IMU's 2000 deg/s."""
    if not np.all(np.isfinite(x)):
        return False
    return bool(
        np.all(np.abs(x[0:3]) <= 1e6)
        and np.all(np.abs(x[3:6]) <= 500.0)
        and abs(float(np.linalg.norm(x[6:10])) - 1.0) <= 0.1
        and np.all(np.abs(x[10:13]) <= 35.0)
    )


class Autopilot:
    def __init__(
        self,
        params: ParamTable,
        vehicle: VehicleParams,
        profile: Profile,
        log: Callable[[str], None] = print,
        system_id: int = SYSTEM_ID,
        dialect: Dialect = DIALECTS["ardupilot"],
    ) -> None:
        self.params = params
        self.system_id = system_id
        self.dialect = dialect  # the GCS link's; a message's own link's while it is handled
        self.gcs_dialect = dialect
        self.vehicle = vehicle
        self.profile = profile
        self.log = log
        self.mav = mavlink.MAVLink(None, srcSystem=system_id, srcComponent=COMPONENT_ID)
        self.armed = False
        self.mode = ALT_HOLD
        self.estimator = Estimator(vehicle.g, SensorFigures.of(profile), int(params["EST_TYPE"]))
        self.truth: np.ndarray | None = None
        self.gps_fix: GpsFix | None = None
        self.gps_fix_t = -math.inf
        self.battery: BatteryReading | None = None  # the plant's power module (fc.process.power)
        self.battery_t = -math.inf
        self.last_sensor_t: float | None = None
        self.gcs_heartbeat_t: float | None = None
        self.hold_label = False  # ALT_HOLD as a hold (PX4's AUTO.LOITER; fc.process.dialects)
        self.hold_altitude = 0.0
        self.hold_yaw = 0.0
        self.climb: tuple[float, float, float] | None = None  # (start h, target h, start t) of a takeoff
        self.land_start: tuple[float, float] | None = None  # (start h, start t)
        self.setpoint = np.zeros(SETPOINT_SIZE)
        self.command = np.zeros(4)
        self.health = LoopHealth(params["FC_RATE_HZ"])
        self.outbox: list = []  # to every link: events (STATUSTEXT), HOME_POSITION at arming
        self.replies: list = []  # to the link whose message is being handled: acks, parameters
        self._statustext_id = 0
        self.refusals = Refusals(say=lambda text: self.event(text, mavlink.MAV_SEVERITY_WARNING))
        self.guard = GuardState()  # a user's law's trips (fc.control.guard), across parameter changes
        self._link_counts: dict[int, tuple[int, int, int]] = {}  # each link's bad, unsigned, all datagrams
        self.gcs_datagrams = 0  # datagrams read on the ground-station links (NAMED_VALUE_INT GCS_RX)
        self.boot_wall = time.time()
        self.failsafes = Failsafes(self)
        self.streams = Streams(self)
        self.parameters = ParameterProtocol(self)
        self.setpoints = Setpoints(self)
        self.commands = Commands(self)
        self._part_handlers = {
            **self.parameters.handlers(),
            **self.setpoints.handlers(),
            **self.commands.handlers(),
        }
        self.fc = self._flight_controller(params.values)
        self.missions = MissionStore()
        self.navigation = Navigation(self)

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
        if int(self.params["EST_TYPE"]) != self.estimator.kind:  # disarmed only: it starts again
            self.estimator = Estimator(self.vehicle.g, SensorFigures.of(self.profile), int(self.params["EST_TYPE"]))
        self.health.period = 1.0 / self.rate_hz
        self.navigation.params_changed()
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
            if plausible_state(frame.truth):
                self.truth = frame.truth
            else:  # no field of the plant link may reach the law: the last good truth flies on
                self.refusals.refuse("RJ_SENSOR", "plant truth (ODOMETRY) not finite or absurd: ignored", t)
        if self.profile.truth_to_controller:
            return self._on_plant_extras(frame, t)
        position = None if frame.gps_fix is None else frame.gps_fix.ned()
        self.estimator.set_at_rest(not self.armed)  # disarmed: on the ground, motors stopped
        before = self.estimator.north_east
        self.estimator.update(
            frame.gyro, frame.accel, frame.mag, frame.baro_alt, frame.dt, frame.gps_velocity, position
        )
        for text, warning in self.estimator.drain_events():
            self.event(text, mavlink.MAV_SEVERITY_WARNING if warning else mavlink.MAV_SEVERITY_INFO)
        events = self.estimator.last_events
        if events & (POSITION_RESET | POSITION_REGAINED):
            (n1, e1), (n0, e0) = self.estimator.north_east, before
            self.navigation.position_reset((n1 - n0, e1 - e0), bool(events & POSITION_REGAINED))
        self._on_plant_extras(frame, t)

    def _on_plant_extras(self, frame: SensorInput, t: float) -> None:
        if frame.gps_fix is not None:
            self.gps_fix, self.gps_fix_t = frame.gps_fix, t
        if frame.battery is not None:
            self.battery, self.battery_t = frame.battery, t

    def gps_fix_now(self, t: float) -> GpsFix | None:
        """The plant's last GPS fix, unless it is older than GPS_TIMEOUT_S."""
        if self.gps_fix is None or t - self.gps_fix_t > GPS_TIMEOUT_S:
            return None
        return self.gps_fix

    def battery_now(self, t: float) -> BatteryReading | None:
        """The plant's last battery reading, unless it is older than BATTERY_TIMEOUT_S."""
        if self.battery is None or t - self.battery_t > BATTERY_TIMEOUT_S:
            return None
        return self.battery

    def plant_settings(self) -> list:
        """PARAM_SET of each of the plant's parameters (SIM_WIND_*), for the plant link."""
        return [
            mavlink.MAVLink_param_set_message(1, 51, name.encode(), self.params[name], mavlink.MAV_PARAM_TYPE_REAL32)
            for name in PLANT_PARAMETERS
        ]

    def plant_alive(self, t: float) -> bool:
        return self.last_sensor_t is not None and t - self.last_sensor_t <= self.params["FS_SENS_TIMEOUT"]

    def statustext(self, severity: int, text: str) -> None:
        """STATUSTEXT, in 50-character chunks (MAVLink 2 id/chunk_seq) when longer."""
        self._statustext_id = self._statustext_id % 65535 + 1
        chunks = [text[i : i + 50] for i in range(0, max(len(text), 1), 50)]
        for seq, chunk in enumerate(chunks):
            ident = self._statustext_id if len(chunks) > 1 else 0
            self.outbox.append(mavlink.MAVLink_statustext_message(severity, chunk.encode(), ident, seq))

    def event(self, text: str, severity: int = mavlink.MAV_SEVERITY_INFO) -> None:
        self.log(text)
        self.statustext(severity, text)

    def set_mode(
        self, mode: int, t: float, why: str = "", keep_setpoints: bool = False, hold_label: bool = False,
        say: bool = True,
    ) -> None:  # fmt: skip
        """Fly ``mode`` from here. ``keep_setpoints``: the setpoints streamed before the switch fly at
        once (PX4's OFFBOARD, which a script enters while it streams); otherwise they are dropped.
        ``hold_label``: ALT_HOLD was asked for as a hold, which PX4's heartbeat calls AUTO.LOITER.
        ``say``: the mode is said (arming starts the mode it is in again, unsaid)."""
        self.mode = mode
        self.hold_label = hold_label and mode == ALT_HOLD
        self.hold_altitude = self.altitude()
        x = self.state()
        self.hold_yaw = quat_to_euler(x[6:10])[2] if x is not None else 0.0
        self.climb = None
        self.setpoints.mode_changed(keep_setpoints)
        self.land_start = (self.hold_altitude, t) if mode == LAND else None
        self.failsafes.mode_changed()
        if say:
            self.event(
                f"mode {MODE_NAMES[mode]}" + (f": {why}" if why else ""),
                mavlink.MAV_SEVERITY_WARNING if why else mavlink.MAV_SEVERITY_INFO,
            )
        self.navigation.on_mode(mode, t)

    def arm(self, t: float, force: bool = False) -> tuple[int, str]:
        if self.armed:
            return ACCEPTED, "already armed"
        if self.mode in (RTL, CIRCLE):  # as ArduCopter: RTL and CIRCLE are not armable
            return DENIED, f"arm: {MODE_NAMES[self.mode]} is not an armable mode; choose another first"
        if not force:
            if not self.plant_alive(t):
                return TEMPORARILY_REJECTED, "pre-arm: no data from the plant"
            x = self.state()
            if x is None or not np.all(np.isfinite(x)):
                return TEMPORARILY_REJECTED, "pre-arm: attitude/altitude estimate not valid yet"
            if not self.profile.truth_to_controller:
                why = self.estimator.not_converged()
                if why:
                    return TEMPORARILY_REJECTED, f"pre-arm: {why}"
            tilt = math.degrees(math.acos(max(-1.0, min(1.0, quat_to_rotation(x[6:10])[2, 2]))))
            if tilt > PREARM_MAX_TILT_DEG or abs(x[5]) > PREARM_MAX_CLIMB_MPS:
                return TEMPORARILY_REJECTED, (
                    f"pre-arm: not on the ground or hovering (tilt {tilt:.0f} deg, climb {-x[5]:.1f} m/s)"
                )
            outside_fence = outside(self.missions.fence, float(x[0]), float(x[1])) if self.position_known() else None
            if outside_fence:  # as ArduPilot's "PreArm: Vehicle outside fence"
                return TEMPORARILY_REJECTED, f"pre-arm: the vehicle is {outside_fence}"
        self.fc.reset()
        self.guard.clock_s = 0.0
        self.armed = True
        self.navigation.home = self.here()[0:2]
        self.outbox.append(self.streams.build("HOME_POSITION", t))  # home is set at arming, as PX4 and ArduPilot say
        self.event("armed" + (" (forced)" if force else ""))
        self.set_mode(self.mode, t, say=False)  # from here: AUTO's mission starts now
        return ACCEPTED, ""

    def takeoff(self, altitude: float, t: float) -> tuple[int, str]:
        """Climb to ``altitude`` (m above home) at TKOFF_SPEED, then hold there: in GUIDED on
        ArduCopter's link, where setpoints fly at once; PX4's climbs, then holds (AUTO.LOITER)."""
        if not self.armed:
            return TEMPORARILY_REJECTED, "takeoff: arm first"
        outside = self.fence_refusal(altitude) if math.isfinite(altitude) else "altitude is not a finite number"
        if outside or altitude <= 0.0:
            return DENIED, f"takeoff refused: {outside or f'altitude {altitude:g} m is not above the ground'}"
        if self.dialect.name == "px4":  # no setpoints fly
            if self.position_known():
                self.set_mode(LOITER, t)
            else:
                self.set_mode(ALT_HOLD, t, hold_label=True)
        elif self.mode not in SETPOINT_MODES:  # ArduCopter's: GUIDED, which flies setpoints at once
            self.set_mode(GUIDED, t)
        self.climb = (self.altitude(), float(altitude), t)
        self.setpoints.drop_altitude()
        self.event(f"takeoff to {altitude:g} m")
        return ACCEPTED, ""

    def position_known(self) -> bool:
        """Whether the controller knows where the vehicle is horizontally: the truth (ideal
        profile), or an EKF aided by a GPS that is not glitching."""
        return self.profile.truth_to_controller or self.estimator.position_valid

    def here(self, x=None) -> tuple[float, float, float]:
        """North, east (m) and altitude (m, up) of what the controller flies on (of ``x``, when the
        caller has the state already: the tick does)."""
        x = self.state() if x is None else x
        return (0.0, 0.0, 0.0) if x is None else (float(x[0]), float(x[1]), float(-x[2]))

    def position_refusal(self, name: str) -> str | None:
        """Why ``name`` cannot fly now for want of a position, or None."""
        if self.position_known():
            return None
        why = "this profile has no GPS" if self.profile.gps_rate_hz <= 0 else "the estimate has no GPS position yet"
        return f"{name} needs a horizontal position estimate ({why})"

    def fence_refusal(self, altitude: float) -> str | None:
        """Why an altitude (m, up) is beyond the altitude fence (FENCE_ALT_MIN, FENCE_ALT_MAX), or None."""
        return fence_violation(altitude, self.params["FENCE_ALT_MIN"], self.params["FENCE_ALT_MAX"])

    def hold(self, yaw: float | None = None, altitude: float | None = None) -> None:
        """Hold this heading (rad) or altitude (m, up) from now: what a mode change starts from,
        and what the setpoint holds when nothing else asks."""
        if yaw is not None:
            self.hold_yaw = yaw
        if altitude is not None:
            self.hold_altitude = altitude

    def start_landing(self, altitude: float, t: float) -> None:
        """Descend at LAND_SPEED from ``altitude`` (m, up) from ``t``, unless already descending;
        on the ground the vehicle disarms (``failsafes.touchdown``)."""
        if self.land_start is None:
            self.land_start = (altitude, t)

    def stop_takeoff(self) -> None:
        """A takeoff's climb ends where it is: a streamed altitude takes over."""
        self.climb = None

    def _build_setpoint(self, t: float, x: np.ndarray) -> tuple[np.ndarray, float | None]:
        """The setpoint of this tick: the held heading and altitude, what the setpoint streams ask
        for in a setpoint mode, the navigator's, a takeoff's climb and a landing's descent; and a
        direct collective thrust (N) that a stream asks for, or None."""
        sp = np.zeros(SETPOINT_SIZE)
        sp[0:4] = euler_to_quat(0.0, 0.0, self.hold_yaw)
        sp[10] = self.hold_altitude
        thrust = self.setpoints.fly(sp, t, x) if self.mode in SETPOINT_MODES else None
        self.navigation.fly(sp, t, x)
        if self.climb is not None:
            start, target, t0 = self.climb
            speed = self.params["TKOFF_SPEED"]
            h = start + speed * (t - t0)
            if h >= target:
                self.climb = None
                self.hold_altitude = target
                self.navigation.climbed_to(target)
                self.event(f"takeoff complete at {target:g} m")
                sp[10] = target
            else:
                sp[10], sp[11] = h, speed
        if self.land_start is not None:
            start, t0 = self.land_start
            speed = self.params["LAND_SPEED"]
            sp[10] = max(start - speed * (t - t0), -1.0)
            sp[11] = -speed if sp[10] > -1.0 else 0.0
        return sp, thrust

    def disarm(self, t: float, force: bool = False, why: str = "") -> tuple[int, str]:
        if not self.armed:
            return ACCEPTED, "already disarmed"
        if not force and self.altitude() > 0.3 and not why:
            return DENIED, "refusing to disarm in the air (force with param2 = 21196)"
        self.armed = False
        self.command = np.zeros(4)
        self.event("disarmed" + (f": {why}" if why else ""))
        return ACCEPTED, ""

    def tick(self, t: float) -> np.ndarray:
        """One control period: failsafes, the setpoint of the mode, the controller; rotor speeds."""
        self.failsafes.check(t)
        self.refusals.flush(t)
        if self.missions.upload is not None:
            self.outbox.extend(self.missions.service(t))
            self.mission_events(t)
        x = self.state()
        if not self.armed or x is None:
            self.command = np.zeros(4)
            return self.command
        self.setpoint, thrust = self._build_setpoint(t, x)
        self.command = self.fc.tick(x, self.setpoint, t, thrust)
        while self.guard.pending:
            text = self.guard.pending.pop(0)
            self.log(text)
            self.statustext(mavlink.MAV_SEVERITY_CRITICAL, text)
        if self.land_start is not None:  # LAND, or the landing of RTL and of a mission
            self.failsafes.touchdown(t)
        return self.command

    def handle(self, msg, t: float, dialect: Dialect | None = None) -> None:
        """A decoded message from a ground station, read in its link's ``dialect`` (default the
        GCS link's); answers go to ``replies`` (for that link), events to ``outbox``."""
        kind = msg.get_type()
        handler = self._part_handlers.get(kind) or getattr(self, f"_on_{kind.lower()}", None)
        if kind in MISSION_MESSAGES:
            handler = self._on_mission_message
        if handler is None:
            return
        self.dialect = dialect or self.gcs_dialect
        try:
            handler(msg, t)
        except Exception as exc:  # no packet may stop the flight controller; each is counted
            self.refusals.refuse("RJ_ERROR", f"{kind} ignored: {exc.__class__.__name__}: {exc}", t)
        finally:
            self.dialect = self.gcs_dialect

    def _on_mission_message(self, msg, t: float) -> None:
        """The mission protocol (``fc.process.missions``); a MISSION_ITEM with current = 2 is
        ArduPilot's guided go-to (DroneKit's simple_goto), 3 a change of altitude."""
        if not self.for_us(msg):
            return
        kind = msg.get_type()
        if kind in ("MISSION_ITEM", "MISSION_ITEM_INT") and msg.current in (2, 3):
            self.setpoints.guided_item(msg, t)
            return
        self.replies.extend(self.missions.handle(msg, t, self.dialect.name == "ardupilot"))
        if kind == "MISSION_SET_CURRENT" and self.missions.changed:
            self.current_item_changed(t)
        else:
            self.mission_events(t)

    def current_item_changed(self, t: float) -> None:
        """The mission's current item changed: AUTO flies from it, and MISSION_CURRENT says it."""
        if self.mode == AUTO:
            self.navigation.on_mode(AUTO, t)
        self.mission_events(t)

    def mission_events(self, t: float = 0.0) -> None:
        """What the mission store has to say: its events, its refusals (counted), and
        MISSION_CURRENT when the plan or its current item changed."""
        for text in self.missions.events:
            self.event(text)
        for text in self.missions.refused:
            self.refusals.refuse("RJ_MISSION", text, t)
        self.missions.events, self.missions.refused = [], []
        if self.missions.changed:
            self.missions.changed = False
            self.outbox.append(self.streams.build("MISSION_CURRENT", 0.0))

    def for_us(self, msg) -> bool:
        """Whether ``msg`` is addressed to this vehicle (or to every one)."""
        return getattr(msg, "target_system", self.system_id) in (0, self.system_id) and getattr(
            msg, "target_component", COMPONENT_ID
        ) in (0, COMPONENT_ID)

    def link_errors(self, link, t: float) -> None:
        """A link's malformed and unsigned datagrams so far (``fc.process.link.UdpLink`` counts them),
        as refusals: counted, and said at a bounded rate."""
        last_bad, last_unsigned, last_datagrams = self._link_counts.get(id(link), (0, 0, 0))
        bad = link.bad_packets - last_bad
        unsigned = link.unsigned_rejected - last_unsigned
        if bad:
            self.refusals.refuse("RJ_FRAME", "ignoring malformed MAVLink on the GCS link", t, bad)
        if unsigned:
            host, port = link.last_unsigned_from or ("?", 0)
            text = f"ignoring MAVLink from {host}:{port}: not signed with our key (--signing-key)"
            self.refusals.refuse("RJ_SIGN", text, t, unsigned)
        self.gcs_datagrams += link.datagrams - last_datagrams
        self._link_counts[id(link)] = (link.bad_packets, link.unsigned_rejected, link.datagrams)

    def _on_heartbeat(self, msg, t: float) -> None:
        if msg.type == mavlink.MAV_TYPE_GCS or msg.autopilot == mavlink.MAV_AUTOPILOT_INVALID:
            if self.gcs_heartbeat_t is None:
                self.log("ground station connected")
            self.gcs_heartbeat_t = t

    def _on_timesync(self, msg, t: float) -> None:
        if msg.tc1 == 0:  # a request; a reply's tc1 must not be 0 (that would read as a request)
            self.replies.append(mavlink.MAVLink_timesync_message(max(int(t * 1e9), 1), msg.ts1))
