"""A mission's items, as the MAVLink mission protocol carries them (MISSION_ITEM_INT), checked.

What fc flies (the rest of MAVLink's NAV_ commands are refused at upload with
MAV_MISSION_UNSUPPORTED; DO_ and CONDITION_ items, and a camera's, a gimbal's and a video's
(``PAYLOAD_COMMANDS``), are accepted and skipped in flight, said):

- NAV_TAKEOFF (22): climb to z over where the vehicle is;
- NAV_WAYPOINT (16): fly to x, y, z; param1 hold time (s), param2 acceptance radius (m; 0: WPNAV_RADIUS);
- NAV_LOITER_TIME (19): fly there, hold param1 seconds;
- NAV_LOITER_UNLIM (17): fly there, hold until the mission is moved on (MISSION_SET_CURRENT) or left;
- NAV_LOITER_TURNS (18): circle there param1 turns (a whole or a part), of radius param3 (m; negative
  counter-clockwise, as ArduCopter; 0 or NaN ORBIT_RADIUS_M), facing the centre, then go on;
- DO_JUMP (177): go on at item param1, param2 times (-1: for ever), as ArduCopter;
- NAV_LAND (21): fly there (0, 0: where the vehicle is), land, disarm;
- NAV_RETURN_TO_LAUNCH (20): as RTL;
- DO_CHANGE_SPEED (178): param2 the horizontal speed (m/s) from here on.

Coordinates: the global frames (latitude, longitude in 1e-7 deg; altitude AMSL or above home),
or LOCAL_NED (x, y in metres... as MISSION_ITEM_INT says: x, y times 1e4). Latitude and longitude
0, 0 mean "where the vehicle is", as ArduPilot reads them for takeoff, loiter and land.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from pymavlink.dialects.v20 import common as mavlink

from fc.model.frames import GPS_ORIGIN, geodetic_to_ned
from fc.navigation.targets import GLOBAL_AMSL, GLOBAL_FRAMES, POSITION_LIMIT_M

NAV_COMMANDS = {
    mavlink.MAV_CMD_NAV_WAYPOINT: "WAYPOINT",
    mavlink.MAV_CMD_NAV_LOITER_TIME: "LOITER_TIME",
    mavlink.MAV_CMD_NAV_LOITER_UNLIM: "LOITER_UNLIM",
    mavlink.MAV_CMD_NAV_LOITER_TURNS: "LOITER_TURNS",
    mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: "RETURN_TO_LAUNCH",
    mavlink.MAV_CMD_NAV_LAND: "LAND",
    mavlink.MAV_CMD_NAV_TAKEOFF: "TAKEOFF",
}
CHANGE_SPEED = mavlink.MAV_CMD_DO_CHANGE_SPEED
JUMP = mavlink.MAV_CMD_DO_JUMP
LOCATED = (
    mavlink.MAV_CMD_NAV_WAYPOINT,
    mavlink.MAV_CMD_NAV_LOITER_TIME,
    mavlink.MAV_CMD_NAV_LOITER_UNLIM,
    mavlink.MAV_CMD_NAV_LOITER_TURNS,
    mavlink.MAV_CMD_NAV_LAND,
    mavlink.MAV_CMD_NAV_TAKEOFF,
)
"""The items that name a place (checked for it at upload)."""
MISSION_FRAMES = (*GLOBAL_FRAMES, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_FRAME_MISSION)
ALTITUDE_LIMIT_M = 10000.0
LOITER_TURNS_MAX = 255.0
"""The most turns a LOITER_TURNS item flies (ArduCopter keeps them in a byte)."""
ORBIT_RADIUS_MIN_M, ORBIT_RADIUS_MAX_M = 1.0, 1000.0
"""The radii a circle takes (PX4's Orbit: 1 m, and MC_ORBIT_RAD_MAX's default)."""


@dataclass(frozen=True)
class MissionItem:
    """One item, in MISSION_ITEM_INT's fields (x, y: degrees times 1e7 in the global frames)."""

    seq: int
    frame: int
    command: int
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    autocontinue: int = 1
    mission_type: int = mavlink.MAV_MISSION_TYPE_MISSION

    @classmethod
    def of(cls, msg) -> MissionItem:
        """A MISSION_ITEM_INT, or a legacy MISSION_ITEM (float degrees or metres), as one item."""
        x, y = msg.x, msg.y
        if msg.get_type() == "MISSION_ITEM":
            x, y = int_xy(msg.frame, x, y)
        fields = (msg.param1, msg.param2, msg.param3, msg.param4)
        return cls(msg.seq, msg.frame, msg.command, *fields, x, y, msg.z, msg.autocontinue,
                   getattr(msg, "mission_type", 0))  # fmt: skip

    @property
    def name(self) -> str:
        return NAV_COMMANDS.get(self.command, str(self.command))

    @property
    def here(self) -> bool:
        """Latitude and longitude 0, 0: the vehicle's own position."""
        return self.x == 0 and self.y == 0

    def ned(self, home_altitude_amsl: float = GPS_ORIGIN[2]) -> tuple[float, float, float]:
        """North, east (m about the local origin) and altitude (m, up, about home)."""
        if self.frame == mavlink.MAV_FRAME_LOCAL_NED:
            return self.x * 1e-4, self.y * 1e-4, -self.z
        north, east, _ = geodetic_to_ned(self.x * 1e-7, self.y * 1e-7, 0.0)
        altitude = self.z - home_altitude_amsl if self.frame in GLOBAL_AMSL else self.z
        return north, east, altitude

    def message(self, target: tuple[int, int], current: bool = False) -> mavlink.MAVLink_mission_item_int_message:
        return mavlink.MAVLink_mission_item_int_message(
            *target, self.seq, self.frame, self.command, int(current), self.autocontinue,
            self.param1, self.param2, self.param3, self.param4, self.x, self.y, self.z, self.mission_type,
        )  # fmt: skip

    def legacy_message(self, target: tuple[int, int], current: bool = False) -> mavlink.MAVLink_mission_item_message:
        """The item as the legacy MISSION_ITEM (x, y floats: ``float_xy``), for a legacy MISSION_REQUEST."""
        x, y = float_xy(self.frame, self.x, self.y)
        return mavlink.MAVLink_mission_item_message(
            *target, self.seq, self.frame, self.command, int(current), self.autocontinue,
            self.param1, self.param2, self.param3, self.param4, x, y, self.z, self.mission_type,
        )  # fmt: skip


def renumbered(items: list[MissionItem], by: int) -> list[MissionItem]:
    """``items`` with their numbers moved ``by``, a DO_JUMP's target with them: a plan with
    ArduPilot's home as item 0 (``by`` +1) or without it (-1), as PX4 keeps one."""
    return [
        replace(item, seq=item.seq + by, param1=item.param1 + by if item.command == JUMP else item.param1)
        for item in items
    ]


def said_number(seq: float, first: int) -> float:
    """Item ``seq``'s number as an operator reads it, whichever link uploaded the plan: from 1 for
    the first item after home, as ArduCopter numbers items and as MAVProxy's and QGroundControl's
    plan lists show them (QGroundControl's for PX4 too); ``first`` is the plan's index of its first
    item (1 when home is item 0, as ArduCopter's link uploads it; 0 as PX4's does)."""
    return seq + 1 - first


def int_xy(frame: int, x: float, y: float) -> tuple[int, int]:
    """MISSION_ITEM's x, y (and a mission file's) as MISSION_ITEM_INT carries them: latitude and
    longitude in degrees times 1e7 in the global frames, metres times 1e4 in LOCAL_NED, and as
    they are (whole numbers) where they are an item's parameters 5 and 6."""
    scale = 1e7 if frame in GLOBAL_FRAMES else 1e4 if frame == mavlink.MAV_FRAME_LOCAL_NED else 1.0
    return _int32(x * scale), _int32(y * scale)


def float_xy(frame: int, x: int, y: int) -> tuple[float, float]:
    """MISSION_ITEM_INT's x, y as MISSION_ITEM (and a mission file) carries them (``int_xy``'s inverse)."""
    scale = 1e-7 if frame in GLOBAL_FRAMES else 1e-4 if frame == mavlink.MAV_FRAME_LOCAL_NED else 1.0
    return x * scale, y * scale


def _int32(value: float) -> int:
    if not math.isfinite(value) or abs(value) >= 2**31 - 1:
        return 2**31 - 1  # out of range: no place, refused by check()
    return round(value)


def check(item: MissionItem) -> int:
    """MAV_MISSION_ACCEPTED, or the protocol's error code for what is wrong with ``item``."""
    c = item.command
    # NaN is MAVLink's "unused" in a parameter (MAVSDK sends it so); an infinity is no value
    if any(math.isinf(v) for v in (item.param1, item.param2, item.param3, item.param4)):
        return mavlink.MAV_MISSION_INVALID
    if c in LOCATED and not math.isfinite(item.z):
        return mavlink.MAV_MISSION_INVALID_PARAM7
    if c not in NAV_COMMANDS and not _skippable(c):
        return mavlink.MAV_MISSION_UNSUPPORTED
    if item.frame not in MISSION_FRAMES:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    if c not in LOCATED:
        return mavlink.MAV_MISSION_ACCEPTED
    if item.frame == mavlink.MAV_FRAME_MISSION:
        return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
    if item.frame != mavlink.MAV_FRAME_LOCAL_NED:
        if abs(item.x) > 900_000_000:
            return mavlink.MAV_MISSION_INVALID_PARAM5_X
        if abs(item.y) > 1_800_000_000:
            return mavlink.MAV_MISSION_INVALID_PARAM6_Y
    north, east, altitude = item.ned()
    if not item.here and math.hypot(north, east) > POSITION_LIMIT_M:
        return mavlink.MAV_MISSION_INVALID_PARAM5_X
    if abs(altitude) > ALTITUDE_LIMIT_M:
        return mavlink.MAV_MISSION_INVALID_PARAM7
    if c == mavlink.MAV_CMD_NAV_WAYPOINT and (item.param1 < 0 or item.param2 < 0):  # NaN passes: unused
        return mavlink.MAV_MISSION_INVALID_PARAM1 if item.param1 < 0 else mavlink.MAV_MISSION_INVALID_PARAM2
    if c == mavlink.MAV_CMD_NAV_LOITER_TIME and item.param1 < 0:
        return mavlink.MAV_MISSION_INVALID_PARAM1
    if c == mavlink.MAV_CMD_NAV_LOITER_TURNS:
        if not 0.0 < item.param1 <= LOITER_TURNS_MAX:  # NaN fails: no turns is no item
            return mavlink.MAV_MISSION_INVALID_PARAM1
        radius = abs(item.param3)
        if (
            radius and not math.isnan(radius) and not ORBIT_RADIUS_MIN_M <= radius <= ORBIT_RADIUS_MAX_M
        ):  # NaN, 0: default
            return mavlink.MAV_MISSION_INVALID_PARAM3
    return mavlink.MAV_MISSION_ACCEPTED


PAYLOAD_COMMANDS = frozenset(
    (*range(530, 535), 1000, 1001, *range(2000, 2006), 2010, *range(2500, 2504))
)  # fmt: skip
"""Camera, gimbal and video commands (SET_CAMERA_MODE ... VIDEO_STOP_STREAMING) that a survey
from QGroundControl carries: this vehicle has no payload, so they are skipped, as DO_ items are."""


def _skippable(command: int) -> bool:
    """A DO_ or CONDITION_ command (MAVLink's numbers 112-159 and 176-252) or a payload's: accepted,
    skipped in flight."""
    return 112 <= command <= 159 or 176 <= command <= 252 or command in PAYLOAD_COMMANDS
