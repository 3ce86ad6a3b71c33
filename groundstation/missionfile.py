"""Mission files, read and written: QGC WPL 110 (the text MAVProxy's ``wp save``, Mission Planner
and QGroundControl's export write) and QGroundControl's ``.plan`` (JSON).

Both hold the items the mission protocol carries (``fc.navigation.mission.MissionItem``) with
item 0 home, as ArduPilot keeps a mission: a WPL file's first line is home, a ``.plan``'s
``plannedHomePosition`` is. Home is not flown; on ArduCopter's link it goes up as item 0, as
MAVProxy and QGroundControl send it, and on PX4's it is left out (``groundstation.link.mission``).

A file's mistakes are errors with the file's line or item, never a mission that flies
somewhere else: fields that are not numbers, items out of order, a frame or command the file
format has no room for.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from fc.model.frames import GPS_ORIGIN
from fc.navigation.fence import CIRCLE, VERTEX
from fc.navigation.mission import JUMP, LOCATED, MissionItem, float_xy, int_xy
from fc.navigation.targets import GLOBAL_AMSL, GLOBAL_FRAMES

WPL_HEADER = "QGC WPL 110"
WPL_FIELDS = "seq current frame command param1 param2 param3 param4 x y z autocontinue"
PLAN_SUFFIX = ".plan"
FENCE_VERTEX = {inclusion: command for command, inclusion in VERTEX.items()}
FENCE_CIRCLE = {inclusion: command for command, inclusion in CIRCLE.items()}
"""A geofence shape's command, by whether it includes (fc.navigation.fence's, inverted)."""
HOME_FRAME = mavlink.MAV_FRAME_GLOBAL
"""Home's frame in a file: its altitude is above mean sea level (MAVProxy writes it so)."""


class MissionFileError(ValueError):
    """A mission file that cannot be read (or written); the message says where and why."""


@dataclass
class MissionFile:
    """A mission as a file holds it: ``items[0]`` is home; a ``.plan``'s geofence and rally points
    as the fence and rally plans that go up beside it (mission types 1 and 2; empty ones too, as
    QGroundControl uploads a plan whole), None for a file that says nothing of them; ``notes``
    say what in the file the vehicle will not do."""

    items: list[MissionItem]
    fence: list[MissionItem] | None = None
    rally: list[MissionItem] | None = None
    notes: list[str] = field(default_factory=list)


def home(lat: float = GPS_ORIGIN[0], lon: float = GPS_ORIGIN[1], amsl: float = GPS_ORIGIN[2]) -> MissionItem:
    """Item 0: home, at ``lat``, ``lon`` (deg) and ``amsl`` (m); by default the local origin's."""
    x, y = int_xy(HOME_FRAME, lat, lon)
    return MissionItem(0, HOME_FRAME, mavlink.MAV_CMD_NAV_WAYPOINT, x=x, y=y, z=amsl)


def read_mission(path: str | Path) -> MissionFile:
    """The mission in ``path``: a ``.plan`` by its name, else QGC WPL 110 by its first line."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MissionFileError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise MissionFileError(f"{path}: cannot be read ({exc})") from None
    if path.suffix.lower() == PLAN_SUFFIX:
        return _read_plan(text, path)
    return MissionFile(_read_wpl(text, path))


def write_mission(
    path: str | Path, items: list[MissionItem], fence: list[MissionItem] = (), rally: list[MissionItem] = ()
) -> None:
    """Write ``items`` (item 0 home) to ``path``: a ``.plan`` by its name, with the ``fence`` and
    ``rally`` plans' items as its geoFence and rallyPoints; else QGC WPL 110, which holds a mission
    only."""
    path = Path(path)
    text = _plan_text(items, fence, rally) if path.suffix.lower() == PLAN_SUFFIX else _wpl_text(items)
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise MissionFileError(f"cannot write {path}: {exc.strerror}") from None


def describe(item: MissionItem) -> str:
    """One line for an operator: what the item does and where (m about the origin, up from home)."""
    if item.command in LOCATED:
        north, east, up = item.ned()
        where = "where it is" if item.here else f"{_m(north)} m N, {_m(east)} m E"
        if item.command == mavlink.MAV_CMD_NAV_TAKEOFF:
            return f"TAKEOFF to {_m(up)} m"
        text = f"{item.name} {where}, {_m(up)} m up"
        if item.command == mavlink.MAV_CMD_NAV_LOITER_TURNS:
            text += f", {item.param1:g} turns of {abs(item.param3):g} m"
        elif item.command == mavlink.MAV_CMD_NAV_LOITER_TIME or (
            item.command == mavlink.MAV_CMD_NAV_WAYPOINT and item.param1 > 0
        ):
            text += f", {item.param1:g} s there"
        return text
    if item.command == JUMP:
        times = "for ever" if item.param2 < 0 else f"{item.param2:g} times"
        return f"DO_JUMP to item {item.param1:g}, {times}"
    if item.command == mavlink.MAV_CMD_DO_CHANGE_SPEED:
        return f"DO_CHANGE_SPEED to {item.param2:g} m/s"
    return command_name(item.command)


def _m(metres: float) -> str:
    return f"{round(metres, 1) + 0.0:.1f}"  # -0.04 reads as 0.0, not -0.0


def command_name(command: int) -> str:
    """MAV_CMD's name of ``command`` without its prefix (its number when MAVLink has none)."""
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name.removeprefix("MAV_CMD_").removeprefix("NAV_") if entry else str(command)


# -- QGC WPL 110 ----------------------------------------------------------------------------------


def _read_wpl(text: str, path: Path) -> list[MissionItem]:
    lines = text.splitlines()
    if not lines or lines[0].strip() != WPL_HEADER:
        raise MissionFileError(
            f"{path}: not a mission file: a QGC WPL 110 file starts with the line '{WPL_HEADER}'"
            f" (a QGroundControl plan is read by its name, *{PLAN_SUFFIX})"
        )
    items = []
    for number, line in enumerate(lines[1:], start=2):
        fields = line.split()
        if not fields:
            continue
        where = f"{path} line {number}"
        if len(fields) != 12:
            raise MissionFileError(f"{where}: {len(fields)} fields, not 12 ({WPL_FIELDS})")
        try:
            seq, _, frame, command = (int(v) for v in fields[:4])
            p1, p2, p3, p4, x, y, z = (float(v) for v in fields[4:11])
            autocontinue = int(fields[11])
        except ValueError:
            raise MissionFileError(f"{where}: a field is not a number ({WPL_FIELDS})") from None
        if seq != len(items):
            raise MissionFileError(
                f"{where}: item {seq} where item {len(items)} was due (items are numbered from 0, home, in order)"
            )
        items.append(_item(seq, frame, command, (p1, p2, p3, p4), x, y, z, autocontinue, where))
    if not items:
        raise MissionFileError(f"{path}: no items (not even home, line 2)")
    return items


def _wpl_text(items: list[MissionItem]) -> str:
    lines = [WPL_HEADER]
    for item in items:
        x, y = float_xy(item.frame, item.x, item.y)
        params = (item.param1, item.param2, item.param3, item.param4, x, y, item.z)
        numbers = "\t".join(_number(v) for v in params)
        current = int(item.seq == 0)  # Mission Planner marks home so; readers ignore it
        lines.append(f"{item.seq}\t{current}\t{item.frame}\t{item.command}\t{numbers}\t{item.autocontinue}")
    return "\n".join(lines) + "\n"


def _number(value: float) -> str:
    """A parameter with eight decimals (1 mm of latitude: MAVProxy's six are 11 cm), NaN as
    ``nan``; both read back as they were."""
    return "nan" if math.isnan(value) else f"{value:.8f}"


# -- QGroundControl's .plan -----------------------------------------------------------------------


def _read_plan(text: str, path: Path) -> MissionFile:
    try:
        plan = json.loads(text)
    except json.JSONDecodeError as exc:
        raise MissionFileError(f"{path}: not JSON ({exc.msg} at line {exc.lineno})") from None
    if not isinstance(plan, dict) or plan.get("fileType") != "Plan" or not isinstance(plan.get("mission"), dict):
        raise MissionFileError(f"{path}: not a QGroundControl plan (fileType 'Plan' with a 'mission')")
    mission = plan["mission"]
    planned = mission.get("plannedHomePosition")
    if not (isinstance(planned, list) and len(planned) == 3 and all(_is_number(v) for v in planned)):
        raise MissionFileError(f"{path}: the mission's plannedHomePosition is not [latitude, longitude, altitude]")
    items = [home(*planned)]
    raw = mission.get("items", [])
    if not isinstance(raw, list):
        raise MissionFileError(f"{path}: the mission's items are not a list")
    jump_ids: dict[int, int] = {}
    for number, entry in enumerate(_simple_items(raw, path), start=1):
        where = f"{path} mission item {number}"
        params = entry.get("params")
        if not (isinstance(params, list) and len(params) == 7 and all(v is None or _is_number(v) for v in params)):
            raise MissionFileError(f"{where}: params is not a list of 7 numbers (null for none)")
        try:
            frame, command = int(entry["frame"]), int(entry["command"])
        except (KeyError, TypeError, ValueError):
            raise MissionFileError(f"{where}: no whole-number frame and command") from None
        p = [math.nan if v is None else float(v) for v in params]
        x, y = (0.0 if v is None else v for v in params[4:6])  # unused: 0, as MAVSDK's importer reads it
        seq = len(items)
        items.append(_item(seq, frame, command, p[:4], x, y, p[6], int(entry.get("autoContinue", True)), where))
        if isinstance(entry.get("doJumpId"), int):
            jump_ids[entry["doJumpId"]] = seq
    items = [_jump_by_seq(item, jump_ids, path) for item in items]
    fence = _fence_items(plan.get("geoFence") or {}, path)
    rally = _rally_items(plan.get("rallyPoints") or {}, path)
    return MissionFile(items, fence, rally)


def _fence_items(fence: dict, path: Path) -> list[MissionItem]:
    """A plan's geoFence (version 2: polygons and circles, inclusion or not) as a fence plan's items,
    as QGroundControl uploads it: one NAV_FENCE_POLYGON_VERTEX_* a vertex (param1 their count),
    one NAV_FENCE_CIRCLE_* a circle (param1 its radius)."""
    if fence.get("polygon"):  # version 1's one polygon
        raise MissionFileError(f"{path}: its geofence is QGroundControl's version 1; open and save it in a newer one")
    items: list[MissionItem] = []
    for number, shape in enumerate(fence.get("polygons", []), start=1):
        points = shape.get("polygon") if isinstance(shape, dict) else None
        if not (isinstance(points, list) and len(points) >= 3 and all(_is_point(p) for p in points)):
            raise MissionFileError(f"{path} geofence polygon {number}: not three or more [latitude, longitude]")
        command = FENCE_VERTEX[bool(shape.get("inclusion", True))]
        for lat, lon in points:
            items.append(_fence_item(len(items), command, float(len(points)), lat, lon))
    for number, shape in enumerate(fence.get("circles", []), start=1):
        circle = shape.get("circle") if isinstance(shape, dict) else None
        centre, radius = (circle.get("center"), circle.get("radius")) if isinstance(circle, dict) else (None, None)
        if not (_is_point(centre) and _is_number(radius) and radius > 0):
            raise MissionFileError(f"{path} geofence circle {number}: no center [latitude, longitude] and radius")
        command = FENCE_CIRCLE[bool(shape.get("inclusion", True))]
        items.append(_fence_item(len(items), command, float(radius), *centre))
    return items


def _rally_items(rally: dict, path: Path) -> list[MissionItem]:
    items = []
    for number, point in enumerate(rally.get("points", []), start=1):
        if not (isinstance(point, list) and len(point) == 3 and all(_is_number(v) for v in point)):
            raise MissionFileError(f"{path} rally point {number}: not [latitude, longitude, altitude]")
        x, y = int_xy(mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, point[0], point[1])
        items.append(MissionItem(len(items), mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_CMD_NAV_RALLY_POINT,
                                 x=x, y=y, z=float(point[2]), mission_type=mavlink.MAV_MISSION_TYPE_RALLY))  # fmt: skip
    return items


def _fence_item(seq: int, command: int, param1: float, lat: float, lon: float) -> MissionItem:
    x, y = int_xy(mavlink.MAV_FRAME_GLOBAL, lat, lon)
    return MissionItem(seq, mavlink.MAV_FRAME_GLOBAL, command, param1, x=x, y=y,
                       mission_type=mavlink.MAV_MISSION_TYPE_FENCE)  # fmt: skip


def _is_point(value) -> bool:
    return isinstance(value, list) and len(value) == 2 and all(_is_number(v) for v in value) and abs(value[0]) <= 90


def _simple_items(raw: list, path: Path) -> list[dict]:
    """A plan's items as the simple items QGroundControl uploads: a survey's or a corridor scan's
    (a TransectStyleComplexItem) are the ones it saved inside it, in order, as MAVSDK's importer
    reads them; a complex item without them is an error that says so."""
    simple = []
    for number, entry in enumerate(raw, start=1):
        if isinstance(entry, dict) and entry.get("type") == "SimpleItem":
            simple.append(entry)
            continue
        kind = entry.get("complexItemType", entry.get("type")) if isinstance(entry, dict) else entry
        inner = (entry.get("TransectStyleComplexItem") or {}).get("Items") if isinstance(entry, dict) else None
        if isinstance(inner, list) and all(isinstance(e, dict) and e.get("type") == "SimpleItem" for e in inner):
            simple.extend(inner)
            continue
        raise MissionFileError(
            f"{path} plan item {number}: a {kind!r} with no simple items saved in it: gcs reads simple items,"
            " and a survey's or a corridor scan's. Upload the plan from QGroundControl, then"
            " `gcs mission download FILE` keeps what it sent"
        )
    return simple


def _jump_by_seq(item: MissionItem, jump_ids: dict[int, int], path: Path) -> MissionItem:
    """A .plan's DO_JUMP names its target by doJumpId; the protocol names it by sequence number."""
    if item.command != JUMP:
        return item
    target = item.param1
    if not (math.isfinite(target) and target == int(target) and int(target) in jump_ids):
        raise MissionFileError(f"{path} mission item {item.seq}: DO_JUMP to doJumpId {target:g}, which no item has")
    return replace(item, param1=float(jump_ids[int(target)]))


def _plan_text(items: list[MissionItem], fence=(), rally=()) -> str:
    lat, lon, amsl = _home_of(items)
    entries = []
    for item in items[1:]:
        x, y = float_xy(item.frame, item.x, item.y)
        params = [item.param1, item.param2, item.param3, item.param4, x, y, item.z]
        entries.append(
            {
                "autoContinue": bool(item.autocontinue),
                "command": item.command,
                "doJumpId": item.seq,  # a DO_JUMP's param1 is a sequence number, the same here
                "frame": item.frame,
                "params": [None if math.isnan(v) else v for v in params],
                "type": "SimpleItem",
            }
        )
    plan = {
        "fileType": "Plan",
        "geoFence": _geofence(list(fence)),
        "groundStation": "quadsitl gcs",
        "mission": {
            "cruiseSpeed": 10,
            "firmwareType": mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA,
            "hoverSpeed": 10,
            "items": entries,
            "plannedHomePosition": [lat, lon, amsl],
            "vehicleType": mavlink.MAV_TYPE_QUADROTOR,
            "version": 2,
        },
        "rallyPoints": {"points": [[*float_xy(p.frame, p.x, p.y), p.z] for p in rally], "version": 2},
        "version": 1,
    }
    return json.dumps(plan, indent=4) + "\n"


def _geofence(items: list[MissionItem]) -> dict:
    """A fence plan's items as a .plan's geoFence (``_fence_items``'s inverse): a polygon from each
    run of its vertices, a circle from each circle item; other items (a return point) have no place."""
    polygons, circles, i = [], [], 0
    while i < len(items):
        item = items[i]
        lat, lon = float_xy(item.frame, item.x, item.y)
        if item.command in CIRCLE:
            circles.append({"circle": {"center": [lat, lon], "radius": item.param1}, "inclusion": CIRCLE[item.command],
                            "version": 1})  # fmt: skip
        if item.command in VERTEX:
            run = items[i : i + max(1, int(item.param1))]
            polygons.append({"inclusion": VERTEX[item.command], "version": 1,
                             "polygon": [list(float_xy(v.frame, v.x, v.y)) for v in run]})  # fmt: skip
            i += len(run)
            continue
        i += 1
    return {"circles": circles, "polygons": polygons, "version": 2}


def _home_of(items: list[MissionItem]) -> tuple[float, float, float]:
    first = items[0] if items else home()
    lat, lon = float_xy(first.frame, first.x, first.y)
    amsl = first.z if first.frame in GLOBAL_AMSL else first.z + GPS_ORIGIN[2]
    return lat, lon, amsl


# -- shared ---------------------------------------------------------------------------------------


def _item(seq: int, frame: int, command: int, params, x: float, y: float, z: float, autocontinue: int,
          where: str) -> MissionItem:  # fmt: skip
    if not 0 <= frame < 2**8 or not 0 <= command < 2**16:
        raise MissionFileError(f"{where}: frame {frame} or command {command} is not one MAVLink carries")
    if frame in GLOBAL_FRAMES and not (abs(x) <= 90.0 and abs(y) <= 180.0) and command in LOCATED:
        raise MissionFileError(f"{where}: {x:g}, {y:g} is no latitude and longitude")
    ix, iy = int_xy(frame, x, y)
    return MissionItem(seq, frame, command, *(float(v) for v in params), ix, iy, float(z), 1 if autocontinue else 0)


def _is_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)
