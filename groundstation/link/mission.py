"""The ground station's side of the MAVLink mission protocol (https://mavlink.io/en/services/mission.html):
a vehicle's mission uploaded, downloaded and cleared, and flown in AUTO while we watch it.

- Upload: MISSION_COUNT; the vehicle asks for each item (MISSION_REQUEST_INT, or the legacy
  MISSION_REQUEST, answered with MISSION_ITEM) and ends with MISSION_ACK. The count goes again
  when no request comes within the protocol's item timeout; once the vehicle asks, it is the one
  that asks again.
- Download: MISSION_REQUEST_LIST -> MISSION_COUNT, then MISSION_REQUEST_INT for each item (sent
  again when its item does not come), and our MISSION_ACK.
- Clear: MISSION_CLEAR_ALL -> MISSION_ACK.

Missions here are as a file holds them (``groundstation.missionfile``): item 0 is home. On
ArduCopter's link (a MAV_AUTOPILOT_ARDUPILOTMEGA heartbeat; fc's 14550) home goes up as item 0,
as MAVProxy and QGroundControl send it; on PX4's it is left out and the items renumbered, a
DO_JUMP's target with them.
"""

from __future__ import annotations

import math
import time

from pymavlink import mavutil

from fc.navigation.mission import MissionItem, renumbered
from fc.process.dialects import PX4_AUTO, PX4_AUTO_MISSION
from fc.process.missions import ITEM_TIMEOUT_S, RETRIES, TYPES
from groundstation.link.client import Vehicle, VehicleError, arm_when_ready, is_armed, is_vehicle_heartbeat, mode_name
from groundstation.missionfile import describe, home

mavlink = mavutil.mavlink
MISSION = mavlink.MAV_MISSION_TYPE_MISSION
LANDING = (mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH)
"""A mission that ends in one of these ends on the ground, disarmed (its last item is reached on the way down)."""
ANSWER_TIMEOUT_S = ITEM_TIMEOUT_S * (RETRIES + 1)
"""How long an upload waits for the vehicle's next request: its own retries, and a margin of one."""


def home_first(v: Vehicle) -> bool:
    """Whether the vehicle keeps home as its mission's item 0 (ArduPilot does; PX4 does not)."""
    return v.heartbeat.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA


def upload(v: Vehicle, items: list[MissionItem], say=print, mission_type: int = MISSION) -> int:
    """Upload ``items`` as the vehicle's plan of ``mission_type``: a mission (item 0 home), or a
    fence or rally points as they are; the number of items it took. A refusal raises with the
    item, what it is, and the vehicle's reason."""
    mission = mission_type == MISSION
    sent = renumbered(items[1:], -1) if mission and not home_first(v) else items
    kind = TYPES[mission_type]
    before = len(v.statustexts)
    count = len(sent)
    asked = None
    ours = _for(v, mission_type)
    for _ in range(RETRIES + 1):
        v.keepalive(now=True)
        v.mav.mission_count_send(v.conn.target_system, v.conn.target_component, count, mission_type)
        m = v.pump(ITEM_TIMEOUT_S, ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"), ours)
        if m is not None:
            break
    else:
        raise VehicleError(f"no answer to the {kind}'s upload (MISSION_COUNT {count}) within {ANSWER_TIMEOUT_S:g} s")
    while m.get_type() != "MISSION_ACK":
        if not 0 <= m.seq < count:
            raise VehicleError(f"the vehicle asked for item {m.seq} of a {kind} of {count}")
        asked = m.seq
        item = sent[m.seq]
        v.mav.send(item.legacy_message(_target(v)) if m.get_type() == "MISSION_REQUEST" else item.message(_target(v)))
        m = v.pump(ANSWER_TIMEOUT_S, ("MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"), ours)
        if m is None:
            raise VehicleError(f"the upload stopped: no request after item {asked} within {ANSWER_TIMEOUT_S:g} s")
    if m.type != mavlink.MAV_MISSION_ACCEPTED:
        v.pump(0.2)
        reasons = v.reasons_since(before)
        at = ""
        if asked is not None:
            at = f" at item {file_seq(asked, home_first(v)) if mission else asked} ({describe(sent[asked])})"
        raise VehicleError(f"{kind} refused{at}: {_result(m.type)}" + (f"; {reasons}" if reasons else ""))
    if count and asked != count - 1:
        raise VehicleError(f"the vehicle accepted the {kind} after item {asked} of {count}")
    home = " (item 0 home, not flown)" if mission and home_first(v) and count else ""
    say(f"{kind} uploaded: {count} items{home}")
    return count


def download(v: Vehicle, mission_type: int = MISSION) -> list[MissionItem]:
    """The vehicle's plan of ``mission_type``: a mission with item 0 home (PX4's link has none: its
    HOME_POSITION, else the origin), or a fence's or rally points' items as they are."""
    kind = TYPES[mission_type]

    def ask(send, answer: str, what: str, condition=None):
        return _ask(v, send, answer, what, condition, mission_type=mission_type)

    m = ask(lambda: v.mav.mission_request_list_send(*_target(v), mission_type), "MISSION_COUNT", f"the {kind}'s count")
    items = []
    for seq in range(m.count):
        item = ask(
            lambda seq=seq: v.mav.mission_request_int_send(*_target(v), seq, mission_type),
            "MISSION_ITEM_INT",
            f"{kind} item {seq}",
            lambda msg, seq=seq: msg.seq == seq,
        )
        items.append(MissionItem.of(item))
    v.mav.mission_ack_send(*_target(v), mavlink.MAV_MISSION_ACCEPTED, mission_type)
    if mission_type != MISSION:
        return items
    if home_first(v):
        return items or [home()]
    place = v.pump(2.0, "HOME_POSITION")
    first = home() if place is None else home(place.latitude * 1e-7, place.longitude * 1e-7, place.altitude * 1e-3)
    return [first, *renumbered(items, +1)]


def clear(v: Vehicle, mission_type: int = MISSION) -> None:
    """MISSION_CLEAR_ALL: the vehicle has no plan of ``mission_type``."""

    def send() -> None:
        v.mav.mission_clear_all_send(*_target(v), mission_type)

    m = _ask(v, send, "MISSION_ACK", f"the {TYPES[mission_type]}'s clear", mission_type=mission_type)
    if m.type != mavlink.MAV_MISSION_ACCEPTED:
        raise VehicleError(f"{TYPES[mission_type]} not cleared: {_result(m.type)}")


def fly(v: Vehicle, watch_s: float | None = None, say=print) -> bool:
    """Fly the vehicle's mission in AUTO: armed first if it is not (in GUIDED, as MAVProxy's
    users do; on PX4's link in the hold it is in), then AUTO (PX4's AUTO.MISSION), then each
    item as the vehicle starts it (numbered as the file numbers it, home 0), and what it says,
    until it disarms (a mission that ends in LAND or RTL) or holds at the end, or ``watch_s``
    pass. Whether the mission was flown to its end; a vehicle that leaves AUTO (a failsafe,
    another ground station) ends the watch with the mode it took."""
    items = download(v)
    flown = items[1:]
    if not flown:
        raise VehicleError("the vehicle has no mission: gcs mission upload FILE first (or gcs mission fly FILE)")
    say(f"mission of {len(flown)} items")
    lands = flown[-1].command in LANDING
    said = len(v.statustexts)
    state = v.latest("HEARTBEAT", 2.0) or v.heartbeat
    px4 = not home_first(v)
    auto = "AUTO.MISSION" if px4 else "AUTO"
    if not is_armed(state):
        if not px4:  # PX4 arms in the hold it is in
            v.set_mode("GUIDED")
        arm_when_ready(v, say)
    if px4:  # as MAVSDK's start_mission: PX4's custom mode AUTO, sub mode MISSION
        v.command(mavlink.MAV_CMD_DO_SET_MODE, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, PX4_AUTO, PX4_AUTO_MISSION)
    else:
        v.set_mode("AUTO")  # the vehicle says so
    end = math.inf if watch_s is None else time.monotonic() + watch_s
    current = None
    flying = False  # an armed heartbeat in AUTO seen (MISSION_CURRENT after the mode's ACK is AUTO's)
    while time.monotonic() < end:
        m = v.pump(1.0, ("MISSION_CURRENT", "HEARTBEAT"), _not_another_gcs)
        for text in v.statustexts[said:]:
            say(f"vehicle: {text}")
        said = len(v.statustexts)
        if m is None:
            continue
        if m.get_type() == "HEARTBEAT":
            in_auto = mode_name(m) == auto
            if flying and not is_armed(m):
                say("landed and disarmed: mission flown")
                return True
            if flying and not in_auto:
                say(f"left {auto} for {mode_name(m)}: no longer watching the mission")
                return False
            flying = flying or (in_auto and is_armed(m))
            continue
        seq = file_seq(m.seq, home_first(v))
        if seq != current and 0 < seq < len(items):
            current = seq
            say(f"item {seq}: {describe(items[seq])}")
        if getattr(m, "mission_state", 0) == mavlink.MISSION_STATE_COMPLETE and not lands:
            here = v.latest("LOCAL_POSITION_NED", 1.0)
            where = "" if here is None else f" at {here.x:.1f} m N, {here.y:.1f} m E, {-here.z:.1f} m up"
            say(f"mission complete: holding{where} (gcs land, or gcs mode RTL)")
            return True
    say(f"watched for {watch_s:g} s; the mission flies on until FS_GCS_TIMEOUT without a ground station")
    return False


def _not_another_gcs(m) -> bool:
    return m.get_type() != "HEARTBEAT" or is_vehicle_heartbeat(m)


def file_seq(seq: int, home_first: bool) -> int:
    """A vehicle's item number as a file numbers it and as fc's texts say it (home 0, the first item
    1): a vehicle that keeps no home in its mission (PX4; ``home_first`` False) counts from 0."""
    return seq if home_first else seq + 1


def _target(v: Vehicle) -> tuple[int, int]:
    return v.conn.target_system, v.conn.target_component


def _for(v: Vehicle, mission_type: int = MISSION):
    """Whether a mission message is meant for us (another ground station's are not) and of a
    plan of ``mission_type``."""

    def ours(m) -> bool:
        to_us = getattr(m, "target_system", 0) in (0, v.mav.srcSystem)
        return to_us and getattr(m, "mission_type", MISSION) == mission_type

    return ours


def _ask(v: Vehicle, send, kind: str, what: str, condition=None, mission_type: int = MISSION):
    """``send`` a request until its ``kind`` answer comes (RETRIES times again, ITEM_TIMEOUT_S apart)."""
    ours = _for(v, mission_type)

    def answer(m) -> bool:  # the answer asked for, or a refusal
        return ours(m) and (m.get_type() == "MISSION_ACK" or condition is None or condition(m))

    for _ in range(RETRIES + 1):
        v.keepalive(now=True)
        send()
        m = v.pump(ITEM_TIMEOUT_S, (kind, "MISSION_ACK"), answer)
        if m is not None and m.get_type() == kind:
            return m
        if m is not None:
            raise VehicleError(f"{what} refused: {_result(m.type)}")
    raise VehicleError(f"no answer for {what} within {ITEM_TIMEOUT_S * (RETRIES + 1):g} s")


def _result(code: int) -> str:
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(code)
    return entry.description.rstrip(".") if entry and entry.description else str(code)
