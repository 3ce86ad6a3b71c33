"""The autopilot's navigation: the position loop and the navigator (``fc.navigation``) on the
estimate, the modes that fly them, and the commands that name a place (DO_REPOSITION, DO_ORBIT,
RTL, DO_CHANGE_SPEED, CONDITION_YAW; the setpoints' guided MISSION_ITEM goes to ``go_to_command``).

The state lives in its own objects: ``PositionController`` (the loop's integrals), ``Navigator``
(the task and its target) and ``MissionStore`` (the plans, ``fc.process.missions``). This part
asks them and writes the attitude and altitude of the setpoint the law below flies.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from fc.model.frames import GPS_ORIGIN, euler_to_quat, geodetic_to_ned, quat_product, wrap_angle
from fc.navigation.fence import circle_outside, outside
from fc.navigation.mission import LOCATED, ORBIT_RADIUS_MAX_M, ORBIT_RADIUS_MIN_M, said_number
from fc.navigation.navigator import (
    AUTO_YAW_SLEW_RADPS,
    ORBIT_RADIUS_M,
    ORBIT_SPEED_MPS,
    YAW_KEEP,
    Limits,
    Navigator,
    Orbit,
    loiter_radius,
    orbit_speed,
    turn_toward,
)
from fc.navigation.position_control import PositionController, PositionGains, heading_of
from fc.navigation.targets import GLOBAL_AMSL, POSITION_LIMIT_M
from fc.process.autopilot.base import ACCEPTED, DENIED, TEMPORARILY_REJECTED, whole_number
from fc.process.modes import AUTO, CIRCLE, GUIDED, HOLD_MODES, LAND, LOITER, POSITION_MODES, RTL

NAV_FLOWN = (*POSITION_MODES, GUIDED, LAND)
"""The modes in which the position loop flies (when the position is known)."""


def navigator_limits(values: dict[str, float], dialect: str) -> Limits:
    """The navigator's limits of a parameter set (ArduCopter's centimetres to metres). The heading
    on the way follows WP_YAW_BEHAVIOR on the ArduCopter link; the PX4 link keeps it."""
    return Limits(
        values["WPNAV_SPEED"] / 100.0,
        values["WPNAV_ACCEL"] / 100.0,
        values["WPNAV_RADIUS"] / 100.0,
        values["RTL_ALT"] / 100.0,
        int(values["WP_YAW_BEHAVIOR"]) if dialect == "ardupilot" else YAW_KEEP,
        values["MPC_XY_VEL_MAX"],
        values["RALLY_INCL_HOME"] != 0,
        values["RALLY_LIMIT_KM"] * 1000.0,
    )


if TYPE_CHECKING:
    from fc.process.autopilot.core import Autopilot


class Navigation:
    """A part of ``Autopilot`` (fc.process.autopilot.core) with its own memory: the position loop
    (its integrals), the navigator (its task, target and home) and the circle DO_ORBIT asked for.
    It reads the vehicle through the autopilot (``state``, ``here``, ``position_known``) and
    acts through its calls (``set_mode``, ``hold``, ``start_landing``, ``stop_takeoff``)."""

    def __init__(self, autopilot: Autopilot) -> None:
        self.ap = autopilot
        values = autopilot.params.values
        self.position_loop = PositionController(PositionGains.of(values), autopilot.vehicle.g)
        self.nav = Navigator(navigator_limits(values, autopilot.gcs_dialect.name))
        self.nav.stopping_point = self.position_loop.stopping_point
        self.nav.rally_points = lambda: autopilot.missions.rally
        self._orbit_asked: Orbit | None = None  # DO_ORBIT's circle, for CIRCLE to fly when it starts

    def climbed_to(self, altitude: float) -> None:
        """A takeoff reached ``altitude`` (m, up): the navigator's hold goes on up there."""
        if self.nav.target is not None and self.nav.target.altitude is not None:
            self.nav.target.altitude = altitude

    def params_changed(self) -> None:
        """Parameters changed: the loop's gains and the navigator's limits, keeping their state."""
        ap = self.ap
        self.position_loop.gains = PositionGains.of(ap.params.values)
        limits = navigator_limits(ap.params.values, ap.gcs_dialect.name)
        if limits.speed != self.nav.limits.speed:
            self.nav.speed = limits.speed
        self.nav.limits = limits

    @property
    def home(self) -> tuple[float, float]:
        """Home (NE, m): where the vehicle armed, the navigator's (RTL flies there)."""
        return self.nav.home

    @home.setter
    def home(self, north_east: tuple[float, float]) -> None:
        self.nav.home = (float(north_east[0]), float(north_east[1]))

    def on_mode(self, mode: int, t: float) -> None:
        """A mode starts: the navigator's task for it."""
        ap = self.ap
        x = ap.state()
        self.position_loop.reset((0.0, 0.0) if x is None else (float(x[3]), float(x[4])))
        self.nav.ceiling = ap.params["FENCE_ALT_MAX"]
        if mode == RTL:
            self.nav.return_to_launch(ap.here(), t)
        elif mode == AUTO and not ap.armed:
            self.nav.clear()  # the mission starts at arming (which starts the mode again), said once
        elif mode == AUTO:
            plan, first = ap.missions.flight_plan()
            # a mission flown to its end starts again from its first item, as ArduPilot's
            # AP_Mission::resume and PX4's navigator do; one broken off resumes where it was
            start = first if ap.missions.complete else max(ap.missions.current, first)
            ap.missions.restart()
            ap.missions.make_current(start)
            self.nav.fly_mission(plan, start, ap.here(), t, first)
        elif mode == CIRCLE:
            self.nav.orbit(self._orbit_asked or self._circle_ahead(), t)
            self._orbit_asked = None
        elif mode in (*HOLD_MODES, GUIDED, LAND):
            self.nav.hold(ap.hold_altitude, None, t)
        else:
            self.nav.clear()

    def flying(self) -> bool:
        """Whether the position loop flies now (a mode that flies it, a position, and in GUIDED no
        attitude target newer than the position's)."""
        ap = self.ap
        if ap.mode not in NAV_FLOWN or not ap.position_known() or self.nav.target is None:
            return False
        return ap.mode != GUIDED or ap.setpoints.horizontal_source() != "attitude"

    def position_reset(self, jump: tuple[float, float], regained: bool) -> None:
        """The estimate's position jumped by ``jump`` (NE, m), an EKF reset to GPS: home and the
        target move with it, as PX4 and ArduPilot move their setpoints by a reset, so that the
        vehicle is not flown across the jump. When the position comes back after a GPS loss
        (``regained``), a hold holds where the vehicle now stops: it drifted meanwhile, level."""
        ap = self.ap
        north, east = jump
        self.nav.shift(north, east)
        if regained and not ap.armed:  # as ArduPilot: home is where the vehicle is at the first fix
            self.home = ap.here()[0:2]
        ap.setpoints.shift(north, east)
        if regained and self.nav.task == "hold" and self.nav.target is not None:
            self.nav.hold(self.nav.target.altitude, self.nav.target.yaw, 0.0)
        x = ap.state()
        if x is not None:
            self.position_loop.reset((float(x[3]), float(x[4])))

    def fly(self, sp: np.ndarray, t: float, x: np.ndarray) -> None:
        """The position loop's attitude and altitude in ``sp``, in the modes that fly it."""
        ap = self.ap
        if ap.mode not in NAV_FLOWN or not ap.position_known():
            return
        if ap.mode == GUIDED:
            source = ap.setpoints.horizontal_source()
            if source == "attitude":
                return
            if source == "target" and self.nav.target is not ap.setpoints.horizontal:
                self.nav.follow(ap.setpoints.horizontal)
        target = self.nav.step(t, ap.here(x), (float(x[3]), float(x[4]), float(-x[5])))
        self._events(t)
        if target is None:
            return
        dt = 1.0 / ap.rate_hz
        if target.moving and t - target.t > target.expires_s:  # ArduCopter's GUID_TIMEOUT: a silent velocity stops
            ap.event(f"GUIDED: no new velocity target for {target.expires_s:g} s (GUID_TIMEOUT): stopping")
            ap.setpoints.drop_horizontal()
            self.nav.hold(ap.altitude(), None, t)
            target = self.nav.target
        if target.yaw is not None:
            ap.hold(yaw=target.yaw)
        elif self.nav.heading is not None:  # WP_YAW_BEHAVIOR's, turned to at ArduCopter's slew
            ap.hold(yaw=turn_toward(ap.hold_yaw, self.nav.heading, AUTO_YAW_SLEW_RADPS * dt))
            if self.nav.heading_rate is not None:  # an orbit's steady turn: the law leads it, not lags it
                sp[6] = self.nav.heading_rate
        if target.yaw_rate is not None:
            ap.hold(yaw=float(wrap_angle(ap.hold_yaw + target.yaw_rate * dt)))
            sp[6] = target.yaw_rate
        tilt = self.position_loop.update(
            (float(x[0]), float(x[1])),
            (float(x[3]), float(x[4])),
            heading_of(float(x[6]), float(x[7]), float(x[8]), float(x[9])),
            target.position,
            target.velocity,
            target.accel,
            target.speed,
            self.nav.limits.accel if self.nav.task in ("goto", "rtl", "mission", "orbit") else None,
            dt,
        )
        sp[0:4] = quat_product(*euler_to_quat(0.0, 0.0, ap.hold_yaw), *tilt)
        streamed_vertical = ap.mode == GUIDED and ap.setpoints.streamed_vertical
        if target.altitude is not None and ap.climb is None and not streamed_vertical:
            sp[10], sp[11] = target.altitude, target.climb
            ap.hold(altitude=target.altitude)
        if target.land:
            ap.start_landing(float(-x[2]), t)

    def _events(self, t: float) -> None:
        ap = self.ap
        for text in self.nav.events:
            ap.event(text)
        self.nav.events = []
        for seq in self.nav.reached:
            ap.outbox.append(mavlink.MAVLink_mission_item_reached_message(seq))
            following = min(seq + 1, len(self.nav.plan) - 1) if self.nav.plan else 0
            ap.missions.reached(following, ap.mode == AUTO and seq == self.nav.plan[-1].seq)
        self.nav.reached = []
        if ap.mode == AUTO and self.nav.task == "mission" and self.nav.index < len(self.nav.plan):
            ap.missions.make_current(self.nav.plan[self.nav.index].seq, say=False)
        ap.mission_events(t)

    # -- commands that name a place -------------------------------------------------------------

    def place(self, lat: float, lon: float, alt: float, frame: int) -> tuple[float, float, float]:
        """A global position (deg, deg, m in ``frame``) as north, east, altitude above home; NaN
        keeps the vehicle's own coordinate (MAVSDK sends NaN for "unchanged"); a latitude or
        longitude that is no place (or only one of the two NaN) comes back infinite, refused."""
        ap = self.ap
        north, east, altitude = ap.here()
        if not (math.isnan(lat) and math.isnan(lon)):  # an infinity stays one, and is refused
            if not (abs(lat) <= 90.0 and abs(lon) <= 180.0):
                return math.nan if math.isnan(lat) else math.inf, math.inf, altitude
            north, east, _ = geodetic_to_ned(lat, lon, 0.0)
        if not math.isnan(alt):
            altitude = alt - GPS_ORIGIN[2] if frame in GLOBAL_AMSL else alt
        return north, east, altitude

    def place_refusal(self, north: float, east: float, altitude: float) -> str | None:
        """Why a place is no target (beyond the fences, or nowhere), or None."""
        ap = self.ap
        if not all(math.isfinite(v) for v in (north, east, altitude)):
            return "the position is not finite"
        return self.beyond_fence(north, east) or ap.fence_refusal(altitude)

    def beyond_fence(self, north: float, east: float, circle: float = 0.0) -> str | None:
        """Why a horizontal place, or a circle of radius ``circle`` about it, is beyond the fence's
        circle about home (FENCE_RADIUS) or outside an uploaded fence's zones, or None."""
        ap = self.ap
        distance = math.hypot(north - self.home[0], east - self.home[1]) + circle
        if distance <= min(ap.params["FENCE_RADIUS"], POSITION_LIMIT_M):
            zones = ap.missions.fence
            why = circle_outside(zones, north, east, circle) if circle else outside(zones, north, east)
            return None if why is None else ("the circle is " if circle else "the place is ") + why
        fence = f"the fence (FENCE_RADIUS {ap.params['FENCE_RADIUS']:g} m)"
        if circle:
            return f"the circle reaches {distance:.0f} m from home, beyond {fence}"
        return f"{distance:.0f} m from home is beyond {fence}"

    def mission_beyond_fence(self) -> str | None:
        """Which of the mission's places (a LOITER_TURNS's circle too) is beyond the fence, and how,
        or None: AUTO does not start a mission that would breach it on the way (PX4's geofence
        check of a mission; ArduPilot flies it and breaches)."""
        plan, first = self.ap.missions.flight_plan()
        for item in plan[first:]:
            if item.command not in LOCATED:
                continue
            north, east, altitude = item.ned()
            circle = abs(loiter_radius(item)) if item.command == mavlink.MAV_CMD_NAV_LOITER_TURNS else 0.0
            why = self.ap.fence_refusal(altitude) if item.command != mavlink.MAV_CMD_NAV_LAND else None
            if not item.here:
                why = why or self.beyond_fence(north, east, circle)
            if why:
                return f"mission item {said_number(item.seq, first)} ({item.name}): {why}"
        return None

    def _unflyable(self, what: str, advice: str = "") -> tuple[int, str] | None:
        """A command that flies the position loop, refused: not armed, or no position; or None."""
        if not self.ap.armed:
            return TEMPORARILY_REJECTED, f"{what}: not armed"
        return self._denied(what, self.ap.position_refusal(what), advice)

    @staticmethod
    def _denied(what: str, why: str | None, advice: str = "") -> tuple[int, str] | None:
        return (DENIED, f"{what} refused: {why}{advice}") if why else None

    def go_to_command(self, north: float, east: float, altitude: float, t: float, speed: float, yaw_deg: float,
                      what: str) -> tuple[int, str]:  # fmt: skip
        """DO_REPOSITION and a guided MISSION_ITEM: fly there in GUIDED (ArduCopter) or Hold (PX4)."""
        ap = self.ap
        refused = self._unflyable(what) or self._denied(what, self.place_refusal(north, east, altitude))
        if refused:
            return refused
        mode = LOITER if ap.dialect.name == "px4" else GUIDED
        if ap.mode != mode:
            ap.set_mode(mode, t)
        ap.setpoints.drop()
        ap.stop_takeoff()  # a go-to during a takeoff's climb takes over its altitude too
        # ArduCopter's DO_REPOSITION ignores param4 (set_destination with use_yaw false): the
        # heading on the way is WP_YAW_BEHAVIOR's, and MAVProxy's `guided` sends 0 there
        yaw = math.radians(yaw_deg) if math.isfinite(yaw_deg) and ap.dialect.name == "px4" else None
        speed = speed if math.isfinite(speed) and speed > 0 else None
        self.nav.go_to((north, east), altitude, t, speed, yaw)
        ap.event(f"{what}: to {north:.1f} m N, {east:.1f} m E, {altitude:.1f} m up")
        return ACCEPTED, ""

    def orbit_command(self, p: tuple, frame: int, t: float) -> tuple[int, str]:
        """MAV_CMD_DO_ORBIT: radius (m, negative counter-clockwise; NaN ORBIT_RADIUS_M), tangential
        speed (m/s; NaN ORBIT_SPEED_MPS), ORBIT_YAW_BEHAVIOUR (NaN: face the centre), the angle to
        fly (rad; 0 or NaN: for ever), and the centre (NaN: where the vehicle is) and altitude (NaN:
        its own) in ``frame``. Flown in CIRCLE (PX4's Orbit), a speed no faster than the turn's
        acceleration (WPNAV_ACCEL) and ORBIT_TURN_RATE_MAX allow."""
        ap = self.ap
        refused = self._unflyable("orbit")
        if refused:
            return refused
        radius = ORBIT_RADIUS_M if math.isnan(p[0]) else p[0]
        speed = ORBIT_SPEED_MPS if math.isnan(p[1]) else p[1]
        behaviour = 0 if math.isnan(p[2]) else whole_number(p[2])
        angle = math.inf if math.isnan(p[3]) or p[3] == 0.0 else p[3]
        if not ORBIT_RADIUS_MIN_M <= abs(radius) <= ORBIT_RADIUS_MAX_M:
            bounds = f"{ORBIT_RADIUS_MIN_M:g}-{ORBIT_RADIUS_MAX_M:g} m"
            return DENIED, f"orbit refused: radius {radius:g} m is not within {bounds}"
        if not 0.0 < speed <= ap.params["MPC_XY_VEL_MAX"]:
            return DENIED, f"orbit refused: speed {speed:g} m/s is not within (0, MPC_XY_VEL_MAX]"
        if behaviour not in range(5) or not angle > 0.0:
            return DENIED, f"orbit refused: yaw behaviour {p[2]:g} (0-4) or angle {p[3]:g} rad (above 0) is none"
        if ap.dialect.name == "px4":  # PX4's Orbit reads the altitude as AMSL whatever the frame says,
            frame = mavlink.MAV_FRAME_GLOBAL  # and MAVSDK's do_orbit sends AMSL in its default relative frame
        north, east, altitude = self.place(p[4], p[5], p[6], frame)
        refused = self._denied(
            "orbit", self.place_refusal(north, east, altitude) or self.beyond_fence(north, east, abs(radius))
        )
        if refused:
            return refused
        turning = orbit_speed(speed, radius, self.nav.limits.accel)
        if speed > turning:
            ap.event(f"orbit: {speed:g} m/s is faster than a {abs(radius):g} m turn allows: {turning:.1f} m/s")
            speed = turning
        self._orbit_asked = orbit = Orbit((north, east), radius, speed, altitude, behaviour, angle)
        ap.event(
            f"orbit: {abs(radius):g} m about {north:.1f} m N, {east:.1f} m E at {speed:.1f} m/s,"
            f" {orbit.way}, {altitude:.1f} m up"
        )
        if ap.mode == CIRCLE:  # a new circle while orbiting: flown from here
            self.on_mode(CIRCLE, t)
        else:
            ap.set_mode(CIRCLE, t)
        return ACCEPTED, ""

    def _circle_ahead(self) -> Orbit:
        """CIRCLE asked for as a mode (ArduCopter's): a circle of ORBIT_RADIUS_M whose centre is that
        far ahead of the vehicle (its heading, which ``set_mode`` holds), at ORBIT_SPEED_MPS, facing
        the centre, where it is."""
        ap = self.ap
        north, east, altitude = ap.here()
        c, s = math.cos(ap.hold_yaw), math.sin(ap.hold_yaw)
        return Orbit((north + ORBIT_RADIUS_M * c, east + ORBIT_RADIUS_M * s), ORBIT_RADIUS_M, ORBIT_SPEED_MPS, altitude)

    def return_command(self, t: float) -> tuple[int, str]:
        ap = self.ap
        refused = self._unflyable("RTL", "; use LAND")
        if refused:
            return refused
        if ap.mode != RTL:
            ap.set_mode(RTL, t)
        return ACCEPTED, ""

    def change_speed_command(self, speed: float) -> tuple[int, str]:
        ap = self.ap
        if not (math.isfinite(speed) and 0.0 < speed <= ap.params["MPC_XY_VEL_MAX"]):
            return DENIED, f"change speed: {speed:g} m/s is not within (0, MPC_XY_VEL_MAX]"
        self.nav.set_speed(speed)
        ap.event(f"speed {speed:g} m/s")
        return ACCEPTED, ""

    def condition_yaw_command(self, angle: float, rate: float, direction: float, relative: float) -> tuple[int, str]:
        """CONDITION_YAW: a heading (deg; relative: from the current one, ``direction`` -1 counter-clockwise)."""
        ap = self.ap
        if not math.isfinite(angle) or abs(angle) > 360.0:
            return DENIED, f"condition yaw: angle {angle:g} deg is not within [-360, 360]"
        if relative:
            sign = -1.0 if direction < 0 else 1.0
            yaw = float(wrap_angle(ap.hold_yaw + sign * math.radians(angle)))
        else:
            yaw = float(wrap_angle(math.radians(angle)))
        ap.hold(yaw=yaw)
        if self.nav.target is not None:
            self.nav.target.yaw = yaw
        return ACCEPTED, ""
