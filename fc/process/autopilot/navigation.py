"""The autopilot's navigation: the position loop and the navigator (``fc.navigation``) on the
estimate, the modes that fly them, and the commands that name a place (DO_REPOSITION, RTL,
DO_CHANGE_SPEED, CONDITION_YAW, a MISSION_ITEM with current = 2).

The state lives in its own objects: ``PositionController`` (the loop's integrals), ``Navigator``
(the task and its target) and ``MissionStore`` (the plans, ``fc.process.missions``). This part
asks them and writes the attitude and altitude of the setpoint the law below flies.
"""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from fc.control.envelope import fence_violation
from fc.model.frames import GPS_ORIGIN, euler_to_quat, geodetic_to_ned, quat_product, wrap_angle
from fc.navigation.navigator import AUTO_YAW_SLEW_RADPS, YAW_KEEP, Limits, Navigator, Orbit, turn_toward
from fc.navigation.position_control import PositionController, PositionGains, heading_of
from fc.navigation.targets import GLOBAL_AMSL, POSITION_LIMIT_M
from fc.process.autopilot.base import ACCEPTED, DENIED, TEMPORARILY_REJECTED, whole_number
from fc.process.modes import AUTO, CIRCLE, GUIDED, HOLD_MODES, LAND, LOITER, POSITION_MODES, RTL

NAV_FLOWN = (*POSITION_MODES, GUIDED, LAND)
"""The modes in which the position loop flies (when the position is known)."""
ORBIT_RADIUS_M = 10.0
"""An orbit's radius when DO_ORBIT gives none, and CIRCLE's (ArduCopter's CIRCLE_RADIUS default, 10 m)."""
ORBIT_SPEED_MPS = 1.0
"""An orbit's speed when DO_ORBIT gives none (PX4's Orbit: "a slow (1 m/s) clockwise orbit")."""
ORBIT_TURN_RATE_MAX = 0.4
"""The fastest an orbit goes round (rad/s, 23 deg/s; ArduCopter's CIRCLE_RATE is 20 deg/s by default):
measured, fc's position loop then holds the circle within 2-3 % of its radius (a 5 m circle at
2 m/s 0.11 m outside it); a 2 m circle at 2 m/s (1 rad/s) was flown 0.9 m wide of it."""
ORBIT_RADIUS_MIN_M, ORBIT_RADIUS_MAX_M = 1.0, 1000.0
"""The radii an orbit takes (PX4's Orbit: 1 m, and MC_ORBIT_RAD_MAX's default)."""


def navigator_limits(values: dict[str, float], dialect: str) -> Limits:
    """The navigator's limits of a parameter set (ArduCopter's centimetres to metres). The heading
    on the way follows WP_YAW_BEHAVIOR on the ArduCopter link; the PX4 link keeps it."""
    return Limits(
        values["WPNAV_SPEED"] / 100.0,
        values["WPNAV_ACCEL"] / 100.0,
        values["WPNAV_RADIUS"] / 100.0,
        values["RTL_ALT"] / 100.0,
        int(values["WP_YAW_BEHAVIOR"]) if dialect == "ardupilot" else YAW_KEEP,
    )


class Navigation:
    """A part of ``Autopilot`` (fc.process.autopilot.core)."""

    def _navigation_init(self) -> None:
        self.position_loop = PositionController(PositionGains.of(self.params.values), self.vehicle.g)
        self.nav = Navigator(navigator_limits(self.params.values, self.gcs_dialect.name))
        self.nav.stopping_point = self.position_loop.stopping_point
        self._orbit_asked: Orbit | None = None  # DO_ORBIT's circle, for CIRCLE to fly when it starts

    def _navigation_params(self) -> None:
        """Parameters changed: the loop's gains and the navigator's limits, keeping their state."""
        self.position_loop.gains = PositionGains.of(self.params.values)
        limits = navigator_limits(self.params.values, self.gcs_dialect.name)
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

    def _nav_on_mode(self, mode: int, t: float, keep_setpoints: bool) -> None:
        """A mode starts: the navigator's task for it."""
        x = self.state()
        self.position_loop.reset((0.0, 0.0) if x is None else (float(x[3]), float(x[4])))
        self.nav.ceiling = self.params["FENCE_ALT_MAX"]
        if mode == RTL:
            self.nav.return_to_launch(self.here(), t)
        elif mode == AUTO:
            plan, first = self.missions.flight_plan()
            self.missions.complete = False
            self.nav.fly_mission(plan, max(self.missions.current, first), self.here(), t)
        elif mode == CIRCLE:
            self.nav.orbit(self._orbit_asked or self._circle_ahead(), t)
            self._orbit_asked = None
        elif mode in (*HOLD_MODES, GUIDED, LAND):
            self.nav.hold(self.hold_altitude, None, t)
        else:
            self.nav.clear()

    def flying_position(self) -> bool:
        """Whether the position loop flies now (a mode that flies it, a position, and in GUIDED no
        attitude target newer than the position's)."""
        if self.mode not in NAV_FLOWN or not self.position_known() or self.nav.target is None:
            return False
        return self.mode != GUIDED or self.setpoints.horizontal_source() != "attitude"

    def _position_reset(self, jump: tuple[float, float], regained: bool) -> None:
        """The estimate's position jumped by ``jump`` (NE, m), an EKF reset to GPS: home and the
        target move with it, as PX4 and ArduPilot move their setpoints by a reset, so that the
        vehicle is not flown across the jump. When the position comes back after a GPS loss
        (``regained``), a hold holds where the vehicle now stops: it drifted meanwhile, level."""
        north, east = jump
        self.nav.shift(north, east)
        if regained and not self.armed:  # as ArduPilot: home is where the vehicle is at the first fix
            self.home = self.here()[0:2]
        self.setpoints.shift(north, east)
        if regained and self.nav.task == "hold" and self.nav.target is not None:
            self.nav.hold(self.nav.target.altitude, self.nav.target.yaw, 0.0)
        x = self.state()
        if x is not None:
            self.position_loop.reset((float(x[3]), float(x[4])))

    def _nav_setpoint(self, sp, t: float, x) -> None:
        """The position loop's attitude and altitude in ``sp``, in the modes that fly it."""
        if self.mode not in NAV_FLOWN or not self.position_known():
            return
        if self.mode == GUIDED:
            source = self.setpoints.horizontal_source()
            if source == "attitude":
                return
            if source == "target" and self.nav.target is not self.setpoints.horizontal:
                self.nav.follow(self.setpoints.horizontal)
        target = self.nav.step(t, self.here(x), (float(x[3]), float(x[4]), float(-x[5])))
        self._nav_events(t)
        if target is None:
            return
        dt = 1.0 / self.rate_hz
        if target.moving and t - target.t > target.expires_s:  # ArduCopter's GUID_TIMEOUT: a silent velocity stops
            self.event(f"GUIDED: no new velocity target for {target.expires_s:g} s (GUID_TIMEOUT): stopping")
            self.setpoints.drop_horizontal()
            self.nav.hold(self.altitude(), None, t)
            target = self.nav.target
        if target.yaw is not None:
            self.hold_yaw = target.yaw
        elif self.nav.heading is not None:  # WP_YAW_BEHAVIOR's, turned to at ArduCopter's slew
            self.hold_yaw = turn_toward(self.hold_yaw, self.nav.heading, AUTO_YAW_SLEW_RADPS * dt)
            if self.nav.heading_rate is not None:  # an orbit's steady turn: the law leads it, not lags it
                sp[6] = self.nav.heading_rate
        if target.yaw_rate is not None:
            self.hold_yaw = float(wrap_angle(self.hold_yaw + target.yaw_rate * dt))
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
        sp[0:4] = quat_product(*euler_to_quat(0.0, 0.0, self.hold_yaw), *tilt)
        streamed_vertical = self.mode == GUIDED and self.setpoints.streamed_vertical
        if target.altitude is not None and self.climb is None and not streamed_vertical:
            sp[10], sp[11] = target.altitude, target.climb
            self.hold_altitude = target.altitude
        if target.land and self.land_start is None:
            self.land_start = (float(-x[2]), t)

    def _nav_events(self, t: float) -> None:
        for text in self.nav.events:
            self.event(text)
        self.nav.events = []
        for seq in self.nav.reached:
            self.outbox.append(mavlink.MAVLink_mission_item_reached_message(seq))
            self.missions.current = min(seq + 1, len(self.nav.plan) - 1) if self.nav.plan else 0
            self.missions.complete = self.mode == AUTO and seq == self.nav.plan[-1].seq
            self.missions.changed = True
        self.nav.reached = []
        if self.mode == AUTO and self.nav.task == "mission" and self.nav.index < len(self.nav.plan):
            self.missions.current = self.nav.plan[self.nav.index].seq
        self._mission_events(t)

    # -- commands that name a place -------------------------------------------------------------

    def place(self, lat: float, lon: float, alt: float, frame: int) -> tuple[float, float, float]:
        """A global position (deg, deg, m in ``frame``) as north, east, altitude above home; NaN
        keeps the vehicle's own coordinate (MAVSDK sends NaN for "unchanged"); a latitude or
        longitude that is no place (or only one of the two NaN) comes back infinite, refused."""
        north, east, altitude = self.here()
        if not (math.isnan(lat) and math.isnan(lon)):  # an infinity stays one, and is refused
            if not (abs(lat) <= 90.0 and abs(lon) <= 180.0):
                return math.nan if math.isnan(lat) else math.inf, math.inf, altitude
            north, east, _ = geodetic_to_ned(lat, lon, 0.0)
        if not math.isnan(alt):
            altitude = alt - GPS_ORIGIN[2] if frame in GLOBAL_AMSL else alt
        return north, east, altitude

    def place_refusal(self, north: float, east: float, altitude: float) -> str | None:
        """Why a place is no target (beyond the fences, or nowhere), or None."""
        if not all(math.isfinite(v) for v in (north, east, altitude)):
            return "the position is not finite"
        return self.radius_refusal(north, east) or self.fence_refusal(altitude)

    def fence_refusal(self, altitude: float) -> str | None:
        """Why an altitude (m, up) is beyond the altitude fence (FENCE_ALT_MIN, FENCE_ALT_MAX), or None."""
        return fence_violation(altitude, self.params["FENCE_ALT_MIN"], self.params["FENCE_ALT_MAX"])

    def radius_refusal(self, north: float, east: float, circle: float = 0.0) -> str | None:
        """Why a horizontal place, or a circle of radius ``circle`` about it, is beyond the fence's
        circle about home (FENCE_RADIUS), or None."""
        distance = math.hypot(north - self.home[0], east - self.home[1]) + circle
        if distance <= min(self.params["FENCE_RADIUS"], POSITION_LIMIT_M):
            return None
        fence = f"the fence (FENCE_RADIUS {self.params['FENCE_RADIUS']:g} m)"
        if circle:
            return f"the circle reaches {distance:.0f} m from home, beyond {fence}"
        return f"{distance:.0f} m from home is beyond {fence}"

    def go_to_command(self, north: float, east: float, altitude: float, t: float, speed: float, yaw_deg: float,
                      what: str) -> tuple[int, str]:  # fmt: skip
        """DO_REPOSITION and a guided MISSION_ITEM: fly there in GUIDED (ArduCopter) or Hold (PX4)."""
        if not self.armed:
            return TEMPORARILY_REJECTED, f"{what}: not armed"
        why = self.position_refusal(what) or self.place_refusal(north, east, altitude)
        if why:
            return DENIED, f"{what} refused: {why}"
        mode = LOITER if self.dialect.name == "px4" else GUIDED
        if self.mode != mode:
            self.set_mode(mode, t)
        self.setpoints.drop()
        self.climb = None  # a go-to during a takeoff's climb takes over its altitude too
        # ArduCopter's DO_REPOSITION ignores param4 (set_destination with use_yaw false): the
        # heading on the way is WP_YAW_BEHAVIOR's, and MAVProxy's `guided` sends 0 there
        yaw = math.radians(yaw_deg) if math.isfinite(yaw_deg) and self.dialect.name == "px4" else None
        speed = speed if math.isfinite(speed) and speed > 0 else None
        self.nav.go_to((north, east), altitude, t, speed, yaw)
        self.event(f"{what}: to {north:.1f} m N, {east:.1f} m E, {altitude:.1f} m up")
        return ACCEPTED, ""

    def orbit_command(self, p: tuple, frame: int, t: float) -> tuple[int, str]:
        """MAV_CMD_DO_ORBIT: radius (m, negative counter-clockwise; NaN ORBIT_RADIUS_M), tangential
        speed (m/s; NaN ORBIT_SPEED_MPS), ORBIT_YAW_BEHAVIOUR (NaN: face the centre), the angle to
        fly (rad; 0 or NaN: for ever), and the centre (NaN: where the vehicle is) and altitude (NaN:
        its own) in ``frame``. Flown in CIRCLE (PX4's Orbit), a speed no faster than the turn's
        acceleration (WPNAV_ACCEL) and ORBIT_TURN_RATE_MAX allow."""
        if not self.armed:
            return TEMPORARILY_REJECTED, "orbit: not armed"
        why = self.position_refusal("orbit")
        if why:
            return DENIED, f"orbit refused: {why}"
        radius = ORBIT_RADIUS_M if math.isnan(p[0]) else p[0]
        speed = ORBIT_SPEED_MPS if math.isnan(p[1]) else p[1]
        behaviour = 0 if math.isnan(p[2]) else whole_number(p[2])
        angle = math.inf if math.isnan(p[3]) or p[3] == 0.0 else p[3]
        if not ORBIT_RADIUS_MIN_M <= abs(radius) <= ORBIT_RADIUS_MAX_M:
            bounds = f"{ORBIT_RADIUS_MIN_M:g}-{ORBIT_RADIUS_MAX_M:g} m"
            return DENIED, f"orbit refused: radius {radius:g} m is not within {bounds}"
        if not 0.0 < speed <= self.params["MPC_XY_VEL_MAX"]:
            return DENIED, f"orbit refused: speed {speed:g} m/s is not within (0, MPC_XY_VEL_MAX]"
        if behaviour not in range(5) or not angle > 0.0:
            return DENIED, f"orbit refused: yaw behaviour {p[2]:g} (0-4) or angle {p[3]:g} rad (above 0) is none"
        if self.dialect.name == "px4":  # PX4's Orbit reads the altitude as AMSL whatever the frame says,
            frame = mavlink.MAV_FRAME_GLOBAL  # and MAVSDK's do_orbit sends AMSL in its default relative frame
        north, east, altitude = self.place(p[4], p[5], p[6], frame)
        why = self.place_refusal(north, east, altitude) or self.radius_refusal(north, east, abs(radius))
        if why:
            return DENIED, f"orbit refused: {why}"
        # v^2 / R within the navigator's acceleration, and v / R within what the position loop follows
        turning = min(math.sqrt(self.nav.limits.accel * abs(radius)), ORBIT_TURN_RATE_MAX * abs(radius))
        if speed > turning:
            self.event(f"orbit: {speed:g} m/s is faster than a {abs(radius):g} m turn allows: {turning:.1f} m/s")
            speed = turning
        self._orbit_asked = orbit = Orbit((north, east), radius, speed, altitude, behaviour, angle)
        self.event(
            f"orbit: {abs(radius):g} m about {north:.1f} m N, {east:.1f} m E at {speed:.1f} m/s,"
            f" {orbit.way}, {altitude:.1f} m up"
        )
        if self.mode == CIRCLE:  # a new circle while orbiting: flown from here
            self._nav_on_mode(CIRCLE, t, False)
        else:
            self.set_mode(CIRCLE, t)
        return ACCEPTED, ""

    def _circle_ahead(self) -> Orbit:
        """CIRCLE asked for as a mode (ArduCopter's): a circle of ORBIT_RADIUS_M whose centre is that
        far ahead of the vehicle (its heading, which ``set_mode`` holds), at ORBIT_SPEED_MPS, facing
        the centre, where it is."""
        north, east, altitude = self.here()
        c, s = math.cos(self.hold_yaw), math.sin(self.hold_yaw)
        return Orbit((north + ORBIT_RADIUS_M * c, east + ORBIT_RADIUS_M * s), ORBIT_RADIUS_M, ORBIT_SPEED_MPS, altitude)

    def return_command(self, t: float) -> tuple[int, str]:
        if not self.armed:
            return TEMPORARILY_REJECTED, "RTL: not armed"
        why = self.position_refusal("RTL")
        if why:
            return DENIED, f"RTL refused: {why}; use LAND"
        if self.mode != RTL:
            self.set_mode(RTL, t)
        return ACCEPTED, ""

    def change_speed_command(self, speed: float) -> tuple[int, str]:
        if not (math.isfinite(speed) and 0.0 < speed <= self.params["MPC_XY_VEL_MAX"]):
            return DENIED, f"change speed: {speed:g} m/s is not within (0, MPC_XY_VEL_MAX]"
        self.nav.set_speed(speed)
        self.event(f"speed {speed:g} m/s")
        return ACCEPTED, ""

    def condition_yaw_command(self, angle: float, rate: float, direction: float, relative: float) -> tuple[int, str]:
        """CONDITION_YAW: a heading (deg; relative: from the current one, ``direction`` -1 counter-clockwise)."""
        if not math.isfinite(angle) or abs(angle) > 360.0:
            return DENIED, f"condition yaw: angle {angle:g} deg is not within [-360, 360]"
        if relative:
            sign = -1.0 if direction < 0 else 1.0
            self.hold_yaw = float(wrap_angle(self.hold_yaw + sign * math.radians(angle)))
        else:
            self.hold_yaw = float(wrap_angle(math.radians(angle)))
        if self.nav.target is not None:
            self.nav.target.yaw = self.hold_yaw
        return ACCEPTED, ""
