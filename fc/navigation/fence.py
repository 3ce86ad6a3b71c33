"""Geofence zones: a fence plan (mission type 1) of MAVLink's NAV_FENCE_* items, as QGroundControl,
MAVProxy and MAVSDK upload it to ArduPilot and PX4.

- NAV_FENCE_POLYGON_VERTEX_INCLUSION / _EXCLUSION (5001 / 5002): one item per vertex, param1 the
  polygon's vertex count (at least 3), x, y its latitude and longitude;
- NAV_FENCE_CIRCLE_INCLUSION / _EXCLUSION (5003 / 5004): param1 the radius (m), x, y the centre;
- NAV_FENCE_RETURN_POINT (5000): kept, not flown to (a plane's).

The vehicle must be inside every inclusion zone and outside every exclusion zone: MAVLink's one
inclusion group (param2 0), ArduPilot's and PX4's default. Places are north and east (m) of the
local origin, as the position loop flies them; no I/O here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from fc.navigation.mission import MissionItem

RETURN_POINT = mavlink.MAV_CMD_NAV_FENCE_RETURN_POINT
VERTEX = {
    mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION: True,
    mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION: False,
}
"""A polygon's vertex items: whether it includes."""
CIRCLE = {mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION: True, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION: False}
"""A circle's items: whether it includes."""
SAMPLES_ON_A_CIRCLE = 16
"""Points of an orbit's circle checked against the zones (a zone smaller than the gaps between them
is missed: 4 m apart on a 10 m circle)."""


class FenceError(ValueError):
    """A fence plan that is no fence: ``seq`` the item, ``result`` the mission protocol's code."""

    def __init__(self, seq: int, result: int, why: str) -> None:
        super().__init__(f"fence item {seq}: {why}")
        self.seq, self.result = seq, result


@dataclass(frozen=True)
class Zone:
    """An inclusion or exclusion zone: a polygon (its vertices, NE m) or a circle (centre, radius m)."""

    inclusion: bool
    vertices: tuple[tuple[float, float], ...] = ()
    centre: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.0

    @property
    def name(self) -> str:
        kind = "inclusion" if self.inclusion else "exclusion"
        if self.vertices:
            return f"{kind} polygon of {len(self.vertices)} vertices"
        return f"{kind} circle of {self.radius:g} m about {self.centre[0]:.0f} m N, {self.centre[1]:.0f} m E"

    def depth(self, north: float, east: float) -> float:
        """How far (m) the place is inside the zone's edge; negative outside it."""
        if not self.vertices:
            return self.radius - math.hypot(north - self.centre[0], east - self.centre[1])
        n = len(self.vertices)
        edge = min(_to_segment(north, east, self.vertices[i], self.vertices[(i + 1) % n]) for i in range(n))
        return edge if self.contains(north, east) else -edge

    def contains(self, north: float, east: float) -> bool:
        """Whether the place is inside (a point on a polygon's edge may count either way)."""
        if not self.vertices:
            return math.hypot(north - self.centre[0], east - self.centre[1]) <= self.radius
        inside = False  # a ray east from the place crosses the edges an odd number of times
        n = len(self.vertices)
        for i in range(n):
            (n1, e1), (n2, e2) = self.vertices[i], self.vertices[(i + 1) % n]
            if (n1 > north) != (n2 > north) and east < e1 + (north - n1) * (e2 - e1) / (n2 - n1):
                inside = not inside
        return inside


def zones_of(items: list[MissionItem]) -> list[Zone]:
    """The zones of a fence plan; a malformed one raises FenceError with the item at fault."""
    zones: list[Zone] = []
    i = 0
    while i < len(items):
        item = items[i]
        c = item.command
        if c == RETURN_POINT:
            i += 1
        elif c in CIRCLE:
            if not (math.isfinite(item.param1) and item.param1 > 0):
                raise FenceError(item.seq, mavlink.MAV_MISSION_INVALID_PARAM1, f"radius {item.param1:g} m is no circle")
            zones.append(Zone(CIRCLE[c], centre=_place(item), radius=item.param1))
            i += 1
        elif c in VERTEX:
            count = item.param1
            if not (math.isfinite(count) and count == int(count) and count >= 3):
                raise FenceError(item.seq, mavlink.MAV_MISSION_INVALID_PARAM1, f"a polygon of {count:g} vertices")
            run = items[i : i + int(count)]
            if len(run) < count or any(v.command != c or v.param1 != count for v in run):
                raise FenceError(item.seq, mavlink.MAV_MISSION_INVALID_PARAM1,
                                 f"its polygon's {count:g} vertices do not follow it")  # fmt: skip
            zones.append(Zone(VERTEX[c], vertices=tuple(_place(v) for v in run)))
            i += len(run)
        else:
            raise FenceError(item.seq, mavlink.MAV_MISSION_UNSUPPORTED, f"command {c} is no fence item")
    return zones


def outside(zones: list[Zone], north: float, east: float, margin: float = 0.0) -> str | None:
    """How a place is outside the fence (outside an inclusion zone, inside an exclusion zone), or
    None; with ``margin`` (m), less than that far inside it counts as outside (a breach is over
    once the vehicle is back by FENCE_MARGIN, not at the edge it would cross again and again)."""
    for zone in zones:
        if margin > 0.0:  # the edges' distances only when they count: fc checks every tick
            depth = zone.depth(north, east)
            out = (depth < margin) if zone.inclusion else (depth > -margin)
        else:
            out = zone.contains(north, east) != zone.inclusion
        if out:
            return f"{'outside' if zone.inclusion else 'inside'} the fence's {zone.name}"
    return None


def circle_outside(zones: list[Zone], north: float, east: float, radius: float) -> str | None:
    """``outside`` for a circle about a place: its centre and SAMPLES_ON_A_CIRCLE points on it."""
    for k in range(SAMPLES_ON_A_CIRCLE + 1):
        a = 2.0 * math.pi * k / SAMPLES_ON_A_CIRCLE
        r = 0.0 if k == SAMPLES_ON_A_CIRCLE else abs(radius)
        why = outside(zones, north + r * math.cos(a), east + r * math.sin(a))
        if why:
            return why
    return None


def _to_segment(north: float, east: float, a: tuple[float, float], b: tuple[float, float]) -> float:
    dn, de = b[0] - a[0], b[1] - a[1]
    length2 = dn * dn + de * de
    s = 0.0 if length2 == 0.0 else min(1.0, max(0.0, ((north - a[0]) * dn + (east - a[1]) * de) / length2))
    return math.hypot(north - a[0] - s * dn, east - a[1] - s * de)


def _place(item: MissionItem) -> tuple[float, float]:
    north, east, _ = item.ned()
    return north, east
