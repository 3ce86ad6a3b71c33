"""Mission files (QGC WPL 110 and QGroundControl's .plan) read and written, and their mistakes
said with the line or item. (Uploading and flying them: tests/test_gcs_client.py.)"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from fc.model.frames import GPS_ORIGIN, ned_to_geodetic
from fc.navigation.fence import zones_of
from fc.navigation.mission import MissionItem, check
from groundstation.missionfile import MissionFileError, describe, read_mission, write_mission

EXAMPLE = Path(__file__).resolve().parents[1] / "missions" / "square.waypoints"
REL = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT


def test_the_example_mission_reads_as_the_places_it_names_and_writes_back_byte_for_byte(tmp_path):
    items = read_mission(EXAMPLE).items
    assert [item.seq for item in items] == list(range(len(items)))
    home = items[0]
    assert (home.x, home.y, home.z) == (round(GPS_ORIGIN[0] * 1e7), round(GPS_ORIGIN[1] * 1e7), GPS_ORIGIN[2])
    corners = [item.ned()[:2] for item in items if item.command == mavlink.MAV_CMD_NAV_WAYPOINT][1:]
    assert corners == [pytest.approx(c, abs=0.01) for c in [(10, 0), (10, 10), (0, 10)]]  # 1e-7 deg is 1 cm
    assert all(check(item) == mavlink.MAV_MISSION_ACCEPTED for item in items)  # fc flies all of it
    assert describe(items[5]) == "LOITER_TURNS 5.0 m N, 5.0 m E, 5.0 m up, 1 turns of 5 m"
    again = tmp_path / "again.waypoints"
    write_mission(again, items)
    assert again.read_bytes() == EXAMPLE.read_bytes()
    plan = tmp_path / "square.plan"
    write_mission(plan, items)
    assert read_mission(plan).items == items
    assert json.loads(plan.read_text())["mission"]["plannedHomePosition"] == pytest.approx(list(GPS_ORIGIN))


def _plan(items: list[dict], **extra) -> dict:
    """A plan as QGroundControl 4 saves one (Plan > Save)."""
    mission = {"version": 2, "firmwareType": 3, "vehicleType": 2, "cruiseSpeed": 15, "hoverSpeed": 5,
               "items": items, "plannedHomePosition": [GPS_ORIGIN[0], GPS_ORIGIN[1], GPS_ORIGIN[2]]}  # fmt: skip
    return {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl", "mission": mission,
            "geoFence": {"circles": [], "polygons": [], "version": 2},
            "rallyPoints": {"points": [], "version": 2}, **extra}  # fmt: skip


def _simple(command: int, params: list, jump_id: int, frame: int = REL) -> dict:
    return {"type": "SimpleItem", "autoContinue": True, "command": command, "doJumpId": jump_id, "frame": frame,
            "params": params, "AMSLAltAboveTerrain": None, "Altitude": params[-1], "AltitudeMode": 1}  # fmt: skip


def test_a_qgroundcontrol_plan_reads_with_home_first_null_as_unused_and_jumps_by_sequence(tmp_path):
    lat, lon, _ = ned_to_geodetic(20.0, -5.0, 0.0)
    items = [
        _simple(mavlink.MAV_CMD_NAV_TAKEOFF, [0, 0, 0, None, 0, 0, 8], 1),
        _simple(mavlink.MAV_CMD_NAV_WAYPOINT, [0, 0, 0, None, lat, lon, 8], 4),  # QGC's ids need not be seqs
        _simple(mavlink.MAV_CMD_DO_JUMP, [4, 2, 0, 0, 0, 0, 0], 5, frame=mavlink.MAV_FRAME_MISSION),
        _simple(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, [0, 0, 0, 0, 0, 0, 0], 6),
    ]
    fence = {"circles": [], "polygons": [{"inclusion": True, "polygon": [[47.39, 8.54], [47.40, 8.54], [47.40, 8.55]],
                                          "version": 1}], "version": 2}  # fmt: skip
    path = tmp_path / "qgc.plan"
    fence["circles"] = [{"circle": {"center": [lat, lon], "radius": 4.5}, "inclusion": False, "version": 1}]
    rally = {"points": [[lat, lon, 12.0]], "version": 2}
    path.write_text(json.dumps(_plan(items, geoFence=fence, rallyPoints=rally)))
    read = read_mission(path)
    home, takeoff, waypoint, jump, rtl = read.items
    assert home.seq == 0 and home.frame == mavlink.MAV_FRAME_GLOBAL and home.z == GPS_ORIGIN[2]
    assert takeoff.seq == 1 and math.isnan(takeoff.param4) and takeoff.ned()[2] == 8.0
    assert waypoint.ned() == (pytest.approx(20.0, abs=0.01), pytest.approx(-5.0, abs=0.01), 8.0)
    assert (jump.param1, jump.param2) == (2.0, 2.0)  # doJumpId 4 is item 2
    assert rtl.seq == 4
    # the geofence as QGroundControl uploads it: a vertex an item (param1 their count), a circle an item
    assert [(f.seq, f.command, f.param1, f.mission_type) for f in read.fence] == [
        (0, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 3.0, 1),
        (1, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 3.0, 1),
        (2, mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, 3.0, 1),
        (3, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, 4.5, 1),
    ]
    zones = zones_of(read.fence)  # fc's reading of it
    assert [z.inclusion for z in zones] == [True, False] and zones[1].centre == pytest.approx((20.0, -5.0), abs=0.01)
    assert [(r.command, r.z, r.mission_type) for r in read.rally] == [(mavlink.MAV_CMD_NAV_RALLY_POINT, 12.0, 2)]
    assert read.notes == []
    again = tmp_path / "again.plan"  # written back (gcs mission download x.plan), read the same
    write_mission(again, read.items, read.fence, read.rally)
    back = read_mission(again)
    assert (back.fence, back.rally) == (read.fence, read.rally) and back.items[1:] == read.items[1:]
    assert read_mission(EXAMPLE).fence is None  # a waypoints file says nothing of a fence: the vehicle's stays


HOME = "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.4\t8.5\t488\t1\n"
BROKEN = [
    ("broken.waypoints", "", "starts with the line 'QGC WPL 110'"),
    ("broken.waypoints", "QGC WPL 110\n0\t1\t0\t16\t0\t0\t0\t0\t47.4\t8.5\t488\n", "line 2: 11 fields, not 12"),
    ("broken.waypoints", HOME + "2\t0\t3\t22\t0\t0\t0\t0\t0\t0\t5\t1\n", "line 3: item 2 where item 1 was due"),
    ("broken.waypoints", HOME.replace("47.4", "north"), "line 2: a field is not a number"),
    ("broken.waypoints", HOME.replace("47.4", "95"), "line 2: 95, 8.5 is no latitude and longitude"),
    ("broken.waypoints", "QGC WPL 110\n", "no items"),
    ("broken.plan", "{", "not JSON"),
    ("broken.plan", json.dumps({"fileType": "Mission"}), "not a QGroundControl plan"),
    ("broken.plan", json.dumps(_plan([{"type": "ComplexItem", "complexItemType": "survey"}])),
     "plan item 1: a 'survey' with no simple items saved in it"),
    ("broken.plan", json.dumps(_plan([_simple(16, [0, 0, 0], 1)])), "params is not a list of 7 numbers"),
    ("broken.plan", json.dumps(_plan([_simple(177, [9, 1, 0, 0, 0, 0, 0], 1)])),
     "DO_JUMP to doJumpId 9, which no item has"),
]  # fmt: skip


def test_a_survey_flies_the_simple_items_qgroundcontrol_saved_in_it(tmp_path):
    """QGroundControl saves a survey's flight inside it (TransectStyleComplexItem's Items), as
    MAVSDK's importer reads it; its DO_JUMP targets (doJumpId) count those items too."""
    corners = [ned_to_geodetic(n, e, 0.0)[:2] for n, e in [(30, 0), (30, 20), (40, 20)]]
    inner = [_simple(16, [0, 0, 0, None, lat, lon, 50], 2 + i) for i, (lat, lon) in enumerate(corners)]
    inner.insert(1, _simple(206, [25, 0, 1, 0, 0, 0, 0], 9, frame=mavlink.MAV_FRAME_MISSION))  # camera trigger
    survey = {"type": "ComplexItem", "complexItemType": "survey", "version": 5,
              "TransectStyleComplexItem": {"Items": inner, "version": 1}, "polygon": []}  # fmt: skip
    items = [
        _simple(530, [0, 2, None, None, None, None, None], 1, frame=mavlink.MAV_FRAME_MISSION),  # camera mode
        survey,
        _simple(mavlink.MAV_CMD_DO_JUMP, [3, 1, 0, 0, 0, 0, 0], 10, frame=mavlink.MAV_FRAME_MISSION),
    ]
    path = tmp_path / "survey.plan"
    path.write_text(json.dumps(_plan(items)))
    read = read_mission(path).items
    assert [item.command for item in read] == [16, 530, 16, 206, 16, 16, 177]
    assert (read[1].x, read[1].y) == (0, 0)  # null: unused, 0 on the wire
    assert [read[i].ned()[:2] for i in (2, 4, 5)] == [pytest.approx(c, abs=0.01) for c in [(30, 0), (30, 20), (40, 20)]]
    assert read[6].param1 == 4.0  # doJumpId 3, the survey's second corner, is item 4
    assert all(check(item) == mavlink.MAV_MISSION_ACCEPTED for item in read[1:])


@pytest.mark.parametrize(("name", "text", "said"), BROKEN)
def test_a_broken_mission_file_is_an_error_that_names_its_line_or_item(tmp_path, name, text, said):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(MissionFileError, match=said):
        read_mission(path)


def test_a_missing_or_unwritable_file_is_an_error_not_a_traceback(tmp_path):
    with pytest.raises(MissionFileError, match="no such file"):
        read_mission(tmp_path / "nowhere.waypoints")
    with pytest.raises(MissionFileError, match="cannot write"):
        write_mission(tmp_path / "no-such-dir" / "out.waypoints", read_mission(EXAMPLE).items)


def test_a_legacy_mission_item_in_local_ned_carries_metres_not_degrees():
    """MISSION_ITEM's x, y are metres in LOCAL_NED (MISSION_ITEM_INT's are metres times 1e4): a
    legacy upload of a place 3.5 m north was read as degrees, 0.35 mm north."""
    msg = mavlink.MAVLink_mission_item_message(
        1, 1, 0, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_CMD_NAV_WAYPOINT, 0, 1, 0, 0, 0, 0, 3.5, -2.0, -4.0, 0
    )
    item = MissionItem.of(msg)
    assert item.ned() == (3.5, -2.0, 4.0)
    back = item.legacy_message((255, 190))
    assert (back.x, back.y) == (3.5, -2.0)
