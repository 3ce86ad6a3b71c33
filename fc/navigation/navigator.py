"""The navigator: holds, go-to, return-to-launch and missions, as one ``Target`` per tick.

Tasks, each what the anchors' flight modes do with a place:

- ``hold``: hold the point where a brake at the loop's acceleration stops the vehicle
  (ArduCopter's LOITER, POSHOLD and BRAKE without sticks, PX4's Hold and POSCTL);
- ``go_to``: fly to a position and altitude at a speed, then hold there (GUIDED's position
  target, DO_REPOSITION, a MISSION_ITEM with current = 2);
- ``follow``: a ground station's own target (velocity, acceleration, position), flown as sent;
- ``return_to_launch``: climb to the RTL altitude (unless higher), fly home, descend, land
  (ArduCopter's RTL, PX4's AUTO.RTL);
- ``fly_mission``: the items of ``fc.navigation.mission`` in order, from a current one;
- ``orbit``: fly to the nearest point of a circle, then around it at a speed, facing its centre
  or as told, for ever or for an angle (PX4's Orbit, MAV_CMD_DO_ORBIT; ArduCopter's CIRCLE).

No I/O: ``step`` takes the time and the estimate and gives the target, and what happened goes to
``events`` (sentences) and ``reached`` (mission items), which the autopilot sends on.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import NamedTuple

from pymavlink.dialects.v20 import common as mavlink

from fc.navigation.mission import (
    CHANGE_SPEED,
    JUMP,
    NAV_COMMANDS,
    MissionItem,
    said_number,
)
from fc.navigation.targets import Target

ARRIVED_SPEED_MPS = 0.5
"""Slower than this over the target (horizontally) is there: a return lands, a stop is held."""
ALTITUDE_REACHED_M = 0.3
"""A climb within this of its altitude is complete (a takeoff item, RTL's climb)."""
HOME_REACHED_M = 0.5
"""RTL descends once within this of home."""

YAW_KEEP, YAW_NEXT_WP, YAW_NEXT_WP_EXCEPT_RTL, YAW_LOOK_AHEAD = range(4)
"""ArduCopter's WP_YAW_BEHAVIOR: keep the heading; face the next waypoint; the same except in RTL
(its default); face the direction of travel."""
YAW_DIST_MIN_M = 2.0
"""Facing a waypoint stops this close to it (ArduCopter's WPNAV_YAW_DIST_MIN, 200 cm), so that the
last metres, and GPS noise over the point, do not spin the vehicle: it keeps the heading it had."""
YAW_LOOK_AHEAD_MIN_SPEED_MPS = 1.0
"""Facing the direction of travel needs at least this speed (ArduCopter's YAW_LOOK_AHEAD_MIN_SPEED)."""
ORBIT_ON_CIRCLE_M = 1.0
"""Closer than this to an orbit's centre, no heading faces it."""
ORBIT_JOINED_M = 0.25
"""An orbit's approach ends, and its turn begins, this close to the circle (and stopped there)."""
ORBIT_FACE_CENTRE, ORBIT_INITIAL_HEADING, ORBIT_UNCONTROLLED, ORBIT_TANGENT, ORBIT_RC = range(5)
"""MAVLink's ORBIT_YAW_BEHAVIOUR: face the centre (PX4's default), keep the heading the orbit began
with, leave it (kept here too), face along the circle, or the pilot's (no sticks here: the centre)."""
ORBIT_RADIUS_M = 10.0
"""An orbit's radius when DO_ORBIT gives none, and CIRCLE's (ArduCopter's CIRCLE_RADIUS default, 10 m)."""
ORBIT_SPEED_MPS = 1.0
"""An orbit's speed when DO_ORBIT gives none (PX4's Orbit: "a slow (1 m/s) clockwise orbit")."""
ORBIT_TURN_RATE_MAX = 0.4
"""The fastest an orbit goes round (rad/s, 23 deg/s; ArduCopter's CIRCLE_RATE is 20 deg/s by default):
measured, fc's position loop then holds the circle within 2-3 % of its radius (a 5 m circle at
2 m/s 0.11 m outside it); a 2 m circle at 2 m/s (1 rad/s) was flown 0.9 m wide of it."""
AUTO_YAW_SLEW_RADPS = math.radians(60.0)
"""The heading turns to what WP_YAW_BEHAVIOR gives at most this fast (ArduCopter's AUTO_YAW_SLEW_RATE,
60 deg/s): a waypoint behind the vehicle is a half turn, not a 180 deg step for the law."""


@dataclass(frozen=True)
class Limits:
    """The navigator's speeds and radius (ArduCopter's WPNAV_*, RTL_ALT; fc keeps them in m)."""

    speed: float = 10.0  # WPNAV_SPEED (m/s)
    accel: float = 2.5  # WPNAV_ACCEL (m/s^2)
    radius: float = 2.0  # WPNAV_RADIUS (m)
    rtl_altitude: float = 15.0  # RTL_ALT (m)
    yaw_behaviour: int = YAW_KEEP  # WP_YAW_BEHAVIOR (YAW_*)
    speed_max: float = 12.0  # MPC_XY_VEL_MAX (m/s): the position loop flies no faster
    rally_home: bool = True  # RALLY_INCL_HOME: RTL goes home when it is nearer than every rally point
    rally_limit: float = 300.0  # RALLY_LIMIT_KM (m): RTL goes home when every rally point is farther (0: none)


class Orbit(NamedTuple):
    """A circle to fly: its centre (NE, m), radius (m; positive clockwise seen from above, negative
    counter-clockwise), speed (m/s), altitude (m up), ORBIT_YAW_BEHAVIOUR and the angle to fly
    (rad; inf: for ever)."""

    centre: tuple[float, float] = (0.0, 0.0)
    radius: float = 1.0
    speed: float = 0.0
    altitude: float = 0.0
    yaw_behaviour: int = ORBIT_FACE_CENTRE
    angle: float = math.inf

    @property
    def direction(self) -> float:
        """1 clockwise (from north toward east), -1 counter-clockwise."""
        return 1.0 if self.radius > 0 else -1.0

    @property
    def way(self) -> str:
        return "clockwise" if self.radius > 0 else "counter-clockwise"


def loiter_radius(item: MissionItem) -> float:
    """A LOITER_TURNS item's radius as it is flown (m; negative counter-clockwise): param3, or
    ORBIT_RADIUS_M for 0 or NaN."""
    return item.param3 if item.param3 and not math.isnan(item.param3) else ORBIT_RADIUS_M


def orbit_speed(speed: float, radius: float, accel: float) -> float:
    """``speed`` (m/s) round a circle of ``radius`` (m, either sign), no faster than its centripetal
    v^2 / R within ``accel`` (m/s^2) and v / R within ORBIT_TURN_RATE_MAX allow."""
    return min(speed, math.sqrt(accel * abs(radius)), ORBIT_TURN_RATE_MAX * abs(radius))


def turn_toward(heading: float, toward: float, most: float) -> float:
    """``heading`` turned toward ``toward`` (rad) the short way, by at most ``most`` (rad)."""
    turn = math.remainder(toward - heading, 2.0 * math.pi)
    if abs(turn) <= most:
        return toward
    return math.remainder(heading + math.copysign(most, turn), 2.0 * math.pi)


class Navigator:
    """One vehicle's navigation state (see the module docstring)."""

    def __init__(self, limits: Limits) -> None:
        self.limits = limits
        self.task = ""
        self.target: Target | None = None
        self.speed = limits.speed  # DO_CHANGE_SPEED changes it
        self.ceiling = math.inf  # the altitude fence (m, up), which RTL stays under
        self.events: list[str] = []
        self.reached: list[int] = []
        self.home = (0.0, 0.0)
        self.rally_points: Callable[[], list[tuple[float, float]]] = list
        """The rally points (NE, m) as they are now (the owner's; none by default): RTL returns to
        the nearest (or home), so a rally plan uploaded in flight counts from the next RTL."""
        self.rtl_to, self.rtl_name = (0.0, 0.0), "home"  # where RTL returns, and what it is called
        self.plan: list[MissionItem] = []
        self.index = 0  # the current mission item
        self.first = 0  # the plan's first item after home: the texts number items from it
        self.phase = ""
        self.phase_t = 0.0
        self.stopping_point = lambda position, _velocity: tuple(position)
        """Where the vehicle stops from a position and velocity (the position loop's, set by its owner)."""
        self.leg: tuple[tuple[float, float] | None, tuple[float, float] | None] = (None, None)
        """Where the present leg began and where it goes (WP_YAW_BEHAVIOR faces along it)."""
        self.orbit_spec = Orbit()  # the circle an orbit flies
        self.turned = 0.0  # how far an orbit has gone round (rad)
        self._orbit_bearing = 0.0  # where an orbit's point is on its circle (rad from north)
        self._orbit_pace = 0.0  # how fast it goes round now (m/s), up to the orbit's speed
        self._jumps: dict[int, int] = {}  # a mission's DO_JUMP items: the jumps each has made
        self.heading: float | None = None
        """WP_YAW_BEHAVIOR's heading this tick (rad) for a target that names none; None: keep it.
        The owner turns to it at AUTO_YAW_SLEW_RADPS (``turn_toward``)."""
        self.heading_rate: float | None = None
        """How fast that heading turns (rad/s), fed forward to the law (an orbit's); None: not known."""

    # -- what the autopilot asks for ---------------------------------------------------------

    def clear(self) -> None:
        self.task, self.target, self.phase = "", None, ""

    def hold(self, altitude: float, yaw: float | None, t: float) -> None:
        """Brake, then hold where the vehicle stops, at ``altitude``."""
        self.task, self.phase = "hold", "brake"
        self.target = Target(None, altitude=altitude, yaw=yaw, t=t)

    def go_to(
        self,
        north_east: tuple[float, float],
        altitude: float,
        t: float,
        speed: float | None = None,
        yaw: float | None = None,
    ) -> None:
        self.task, self.phase = "goto", ""
        self.target = Target(tuple(north_east), altitude=altitude, yaw=yaw, t=t,
                             speed=self.speed if speed is None else speed)  # fmt: skip

    def follow(self, target: Target) -> None:
        self.task, self.phase, self.target = "follow", "", target

    def return_to_launch(self, here: tuple[float, float, float], t: float) -> None:
        """Climb to RTL_ALT (or stay higher, below ``ceiling``), then home, then land."""
        self.task = "rtl"
        self._rtl_start(here, t)

    def fly_mission(
        self, plan: list[MissionItem], index: int, here: tuple[float, float, float], t: float, first: int = 0
    ) -> None:
        """Fly ``plan`` from its item ``index``; ``first``: its first item after home (1 when home is
        item 0), from which the vehicle's texts number the items (``said_number``)."""
        self.task, self.plan, self.index, self.first = "mission", plan, index, first
        self._jumps = {}
        self._start_item(here, t)

    def orbit(self, orbit: Orbit, t: float) -> None:
        """Fly to ``orbit``'s circle, then round it for its angle, then hold there."""
        self.task = "orbit"
        self._start_orbit(orbit, t)

    def _start_orbit(self, orbit: Orbit, t: float) -> None:
        """The approach to ``orbit``'s circle (DO_ORBIT's, or a mission's LOITER_TURNS)."""
        self.phase, self.phase_t = "approach", t
        self.orbit_spec = orbit
        self.turned = 0.0
        self.target = Target(orbit.centre, altitude=orbit.altitude, speed=self.speed, t=t)

    def shift(self, north: float, east: float) -> None:
        """The position estimate jumped by (north, east): the target (and home) jump with it."""
        self.home = (self.home[0] + north, self.home[1] + east)
        self.rtl_to = (self.rtl_to[0] + north, self.rtl_to[1] + east)
        if self.orbiting:  # the circle moves with the estimate, as the target does
            cn, ce = self.orbit_spec.centre
            self.orbit_spec = self.orbit_spec._replace(centre=(cn + north, ce + east))
        if self.target is not None and self.target.position is not None:
            n, e = self.target.position
            self.target = replace(self.target, position=(n + north, e + east))

    def set_speed(self, speed: float) -> None:
        """DO_CHANGE_SPEED: the cruise speed from now on (and of the target being flown)."""
        self.speed = speed
        if self.target is not None and self.target.position is not None and self.task != "follow":
            self.target = replace(self.target, speed=speed)

    # -- each tick ---------------------------------------------------------------------------

    def step(
        self, t: float, position: tuple[float, float, float], velocity: tuple[float, float, float]
    ) -> Target | None:
        """The target this tick, for the vehicle at ``position`` (north, east, altitude up) and
        ``velocity`` (NE, climb)."""
        if self.task == "hold" and self.phase == "brake":  # hold where a brake at the loop's limit stops
            self.phase = "hold"
            self.target = replace(self.target, position=self.stopping_point(position[0:2], velocity[0:2]))
        elif self.task == "rtl":
            self._rtl_step(t, position, velocity)
        elif self.task == "mission":
            self._mission_step(t, position, velocity)
        elif self.task == "orbit":
            self._orbit_step(t, position, velocity)
        target = self.target
        names_heading = target is None or target.yaw is not None or target.yaw_rate is not None
        self.heading = None if names_heading else self._auto_yaw(position, velocity)
        circling = self.orbiting and self.phase == "circle" and self.heading is not None
        # on the circle either heading turns with the point: its rate, fed forward to the law
        self.heading_rate = self._orbit_pace / self.orbit_spec.radius if circling else None
        return target

    def _auto_yaw(self, position: tuple[float, float, float], velocity: tuple[float, float, float]) -> float | None:
        """The heading WP_YAW_BEHAVIOR gives a target that names none, on the way to a place
        (a go-to, a position target, a mission's leg, RTL's return), or None: keep the heading."""
        if self.orbiting:
            return self._orbit_heading(position)
        behaviour, target = self.limits.yaw_behaviour, self.target
        returning = self.phase == "return"  # RTL's, or a mission's RTL item
        travelling = self.task in ("goto", "follow") or (self.task == "mission" and self.phase == "go") or returning
        if behaviour == YAW_KEEP or not travelling or target.position is None or target.land:
            return None
        if behaviour == YAW_LOOK_AHEAD:
            if math.hypot(velocity[0], velocity[1]) < YAW_LOOK_AHEAD_MIN_SPEED_MPS:
                return None
            return math.atan2(velocity[1], velocity[0])
        if behaviour == YAW_NEXT_WP_EXCEPT_RTL and returning:
            return None
        if target.position != self.leg[1]:  # a new place: the leg starts where the vehicle is
            self.leg = ((position[0], position[1]), target.position)
        (n0, e0), (n1, e1) = self.leg
        # the leg's bearing, as ArduCopter's track: the vehicle's own bearing to the place swings
        # with every metre it is off the line
        left = math.hypot(n1 - position[0], e1 - position[1])
        if math.hypot(n1 - n0, e1 - e0) <= YAW_DIST_MIN_M or left <= YAW_DIST_MIN_M:
            return None
        return math.atan2(e1 - e0, n1 - n0)

    # -- orbit -------------------------------------------------------------------------------

    @property
    def orbiting(self) -> bool:
        """Whether a circle is flown (an orbit, or a mission's LOITER_TURNS on its way there or round)."""
        if self.task == "orbit":
            return True
        return (
            self.task == "mission"
            and self.phase in ("approach", "circle")
            and self.plan[self.index].command == mavlink.MAV_CMD_NAV_LOITER_TURNS
        )

    def _orbit_step(self, t: float, p: tuple[float, float, float], v: tuple[float, float, float]) -> None:
        """One tick of an orbit. The approach flies to the circle's nearest point. On the circle the
        target is a point that goes round at the orbit's speed, with that speed tangentially fed
        forward: a vehicle that drags behind the point is pulled on by the position loop, so it goes
        round at the speed asked (fed forward alone, the drag left it at 1.84 m/s of 2)."""
        o = self.orbit_spec
        (cn, ce), r = o.centre, abs(o.radius)
        if self.phase == "approach":
            dn, de = p[0] - cn, p[1] - ce
            distance = math.hypot(dn, de)
            un, ue = (dn / distance, de / distance) if distance > 1e-6 else (1.0, 0.0)
            self.target = replace(self.target, position=(cn + r * un, ce + r * ue), speed=self.speed)
            # on the circle and stopped there: arriving at a waypoint's pace (a mission's LOITER_TURNS
            # after a waypoint on its edge) the vehicle carried on its way, 2.5 m out of the circle
            stopped = math.hypot(v[0], v[1]) <= ARRIVED_SPEED_MPS
            if abs(distance - r) <= ORBIT_JOINED_M and stopped:
                self.phase, self.phase_t = "circle", t
                self._orbit_bearing = math.atan2(ue, un)  # where the point starts round
                self._orbit_pace = 0.0
                self.events.append(f"orbit: on the circle, {o.way}")
            return
        # the point sets off at the navigator's acceleration: off at once at the orbit's speed, it
        # left the vehicle behind, which cut across and swung out, 2.5 m off a 5 m circle
        dt = max(t - self.phase_t, 0.0)
        pace = self._orbit_pace = min(o.speed, self._orbit_pace + self.limits.accel * dt)
        step = pace / r * dt
        self.phase_t = t
        self.turned += step
        if self.turned >= o.angle:
            if self.task == "mission":  # LOITER_TURNS: its turns are flown, and the mission goes on
                turns = o.angle / (2 * math.pi)
                self.events.append(f"mission: item {self._number(self.plan[self.index].seq)}: {turns:g} turns flown")
                self._next_item(p, t, reached=True)
                return
            self.events.append(f"orbit: {math.degrees(self.turned):.0f} deg flown, holding")
            self.hold(o.altitude, None, t)
            return
        bearing = self._orbit_bearing = self._orbit_bearing + o.direction * step
        un, ue = math.cos(bearing), math.sin(bearing)
        tn, te = -ue * o.direction, un * o.direction
        # the point's trajectory: its centripetal v^2 / R toward the centre, and the speeding up along
        centripetal = pace * pace / r
        along = self.limits.accel if pace < o.speed else 0.0
        self.target = Target((cn + r * un, ce + r * ue), (pace * tn, pace * te),
                             (-centripetal * un + along * tn, -centripetal * ue + along * te), altitude=o.altitude,
                             t=self.target.t)  # fmt: skip

    def _orbit_heading(self, p: tuple[float, float, float]) -> float | None:
        """The heading an orbit's ORBIT_YAW_BEHAVIOUR gives, or None: keep it."""
        o = self.orbit_spec
        dn, de = p[0] - o.centre[0], p[1] - o.centre[1]
        if math.hypot(dn, de) < ORBIT_ON_CIRCLE_M:  # at the centre no direction is the centre's
            return None
        if o.yaw_behaviour in (ORBIT_FACE_CENTRE, ORBIT_RC):
            return math.atan2(-de, -dn)
        if o.yaw_behaviour == ORBIT_TANGENT:
            return math.atan2(dn * o.direction, -de * o.direction)
        return None

    # -- return to launch --------------------------------------------------------------------

    def _rtl_start(self, here: tuple[float, float, float], t: float) -> None:
        # as ArduCopter's RTL: at least RTL_ALT, and a metre under the altitude fence (a breach returns lower)
        altitude = min(max(self.limits.rtl_altitude, here[2]), self.ceiling - 1.0)
        self.phase, self.phase_t = "climb", t
        self.target = Target((here[0], here[1]), altitude=altitude, t=t)
        self.rtl_to, self.rtl_name, why = self._rtl_destination(here)
        verb = "climbing" if altitude >= here[2] else "descending"
        self.events.append(f"RTL: {verb} to {altitude:.1f} m, then {self.rtl_name}{why}")

    def _rtl_destination(self, here: tuple[float, float, float]) -> tuple[tuple[float, float], str, str]:
        """The nearest rally point, or home when there are none, when (RALLY_INCL_HOME) home is
        nearer, or when the nearest is beyond RALLY_LIMIT_KM (a rally point left from another
        field), as ArduCopter's RTL chooses (AP_Rally); how it is called, and why not the rally
        point in the last case."""

        def away(point: tuple[float, float]) -> float:
            return math.hypot(point[0] - here[0], point[1] - here[1])

        rally = self.rally_points()
        if not rally:
            return self.home, "home", ""
        i, nearest = min(enumerate(rally), key=lambda numbered: away(numbered[1]))
        limit = self.limits.rally_limit
        if limit > 0.0 and away(nearest) > limit:
            far = f"{away(nearest) / 1000.0:.2f} km"
            return self.home, "home", f" (rally point {i + 1}, the nearest, is {far} away: beyond RALLY_LIMIT_KM)"
        if self.limits.rally_home and away(self.home) < away(nearest):
            return self.home, "home", ""
        return nearest, f"rally point {i + 1}", ""

    def _rtl_step(self, t: float, p: tuple[float, float, float], v: tuple[float, float, float]) -> None:
        """One tick of RTL: climb, return, then land (the autopilot disarms on the ground)."""
        target = self.target
        if self.phase == "climb" and abs(p[2] - target.altitude) <= ALTITUDE_REACHED_M:
            self.phase = "return"
            self.target = replace(target, position=self.rtl_to, speed=self.speed)
        elif self.phase == "return":
            away = math.hypot(p[0] - self.rtl_to[0], p[1] - self.rtl_to[1])
            if away <= HOME_REACHED_M and math.hypot(v[0], v[1]) <= ARRIVED_SPEED_MPS:
                self.phase = "land"
                self.target = replace(target, land=True)
                self.events.append(f"RTL: {self.rtl_name}, landing")
                if self.task == "mission":  # a mission's RTL item is reached when it lands
                    self.reached.append(self.plan[self.index].seq)

    # -- missions ----------------------------------------------------------------------------

    def _start_item(self, here: tuple[float, float, float], t: float) -> None:
        """Begin item ``index``: its target; DO_ items are done (or skipped) at once."""
        jumps = 0
        while self.index < len(self.plan):
            item = self.plan[self.index]
            self.phase, self.phase_t = "go", t
            if item.command == JUMP:
                jumps += self._jump(item)
                if jumps > len(self.plan):  # round and round with no place on the way: never one to fly
                    self.events.append(f"mission: item {self._number(item.seq)}: jumps with no place between them")
                    break
                continue
            if item.command == CHANGE_SPEED:
                if item.param2 > 0:
                    speed = min(item.param2, self.limits.speed_max)
                    self.set_speed(speed)
                    capped = f" asked, {speed:g} flown (MPC_XY_VEL_MAX)" if speed < item.param2 else ""
                    self.events.append(f"mission: item {self._number(item.seq)}: speed {item.param2:g} m/s{capped}")
                self.reached.append(item.seq)
                self.index += 1
                continue
            if item.command not in NAV_COMMANDS:
                self.events.append(
                    f"mission: item {self._number(item.seq)} (command {item.command}) skipped: not flown here"
                )
                self.index += 1
                continue
            north, east, altitude = item.ned()
            if item.here:
                north, east = here[0], here[1]
            # said before what the item itself says it does
            self.events.append(f"mission: item {self._number(item.seq)} {item.name}")
            if item.command == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                self._rtl_start(here, t)
            elif item.command == mavlink.MAV_CMD_NAV_TAKEOFF:
                self.target = Target((here[0], here[1]), altitude=max(altitude, here[2]), t=t)
            elif item.command == mavlink.MAV_CMD_NAV_LOITER_TURNS:
                radius = loiter_radius(item)
                speed = orbit_speed(self.speed, radius, self.limits.accel)
                self._start_orbit(Orbit((north, east), radius, speed, altitude, angle=2 * math.pi * item.param1), t)
            else:
                if item.command == mavlink.MAV_CMD_NAV_LAND and item.here:
                    altitude = here[2]
                self.target = Target((north, east), altitude=altitude, speed=self.speed, t=t)
            return
        self._finish(here, t)

    def _number(self, seq: float) -> float:
        return said_number(seq, self.first)

    def _finish(self, here: tuple[float, float, float], t: float) -> None:
        self.events.append("mission complete: holding")
        position = (here[0], here[1]) if self.target is None else self.target.position
        altitude = here[2] if self.target is None or self.target.altitude is None else self.target.altitude
        self.task, self.phase = "hold", "hold"
        self.target = Target(position, altitude=altitude, t=t)

    def _jump(self, item: MissionItem) -> bool:
        """DO_JUMP: on at item param1 while it has jumps left (param2; -1 for ever), else past it;
        whether it jumped."""
        made = self._jumps.get(item.seq, 0)
        to = next((i for i, other in enumerate(self.plan) if other.seq == round(item.param1)), None)
        repeat = round(item.param2) if math.isfinite(item.param2) else 0
        if to is None:
            self.events.append(
                f"mission: item {self._number(item.seq)}: no item {self._number(item.param1):g} to jump to, going on"
            )
        elif repeat < 0 or made < repeat:
            self._jumps[item.seq] = made + 1
            left = "for ever" if repeat < 0 else f"{repeat - made - 1} left"
            self.events.append(
                f"mission: item {self._number(item.seq)}: jump to item {self._number(self.plan[to].seq)} ({left})"
            )
            self.index = to
            return True
        self.index += 1
        return False

    def _next_item(self, p: tuple[float, float, float], t: float, reached: bool = False) -> None:
        """Item ``index`` is done (``reached``: said so): the next begins."""
        if reached:
            self.reached.append(self.plan[self.index].seq)
        self.index += 1
        self._start_item(p, t)

    def _mission_step(self, t: float, p: tuple[float, float, float], v: tuple[float, float, float]) -> None:
        item = self.plan[self.index]
        target = self.target
        c = item.command
        done = False
        if self.orbiting:
            self._orbit_step(t, p, v)
            return
        if c == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._rtl_step(t, p, v)
            return  # ends with the landing
        if c == mavlink.MAV_CMD_NAV_TAKEOFF:
            done = p[2] >= target.altitude - ALTITUDE_REACHED_M
        elif self.phase == "go":
            waypoint = c == mavlink.MAV_CMD_NAV_WAYPOINT
            radius = item.param2 if waypoint and item.param2 > 0 else self.limits.radius  # NaN: the default
            if c == mavlink.MAV_CMD_NAV_LAND:
                radius = HOME_REACHED_M
            away = math.hypot(p[0] - target.position[0], p[1] - target.position[1])
            if away <= radius and abs(p[2] - target.altitude) <= 1.0:
                self.reached.append(item.seq)
                if c == mavlink.MAV_CMD_NAV_LAND:
                    self.phase = "land"
                    self.target = replace(target, land=True)
                    return
                self.phase, self.phase_t = "wait", t
        if self.phase == "wait":
            wait = item.param1 if c in (mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_TIME) else 0.0
            if c == mavlink.MAV_CMD_NAV_LOITER_UNLIM:
                wait = math.inf
            done = not t - self.phase_t < wait  # a NaN hold time (unused) holds nothing
        if done:
            self._next_item(p, t, reached=c == mavlink.MAV_CMD_NAV_TAKEOFF)
