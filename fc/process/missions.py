"""The MAVLink mission protocol (https://mavlink.io/en/services/mission.html): upload, download,
clear and the current item, for missions, fences and rally points (mission types 0, 1, 2).

- Upload: MISSION_COUNT -> MISSION_REQUEST_INT for each item in turn -> MISSION_ITEM_INT (or the
  legacy MISSION_ITEM, ArduPilot's link accepts it as ArduPilot does) -> MISSION_ACK. A request
  not answered within ``ITEM_TIMEOUT_S`` is sent again, ``RETRIES`` times, then the upload is
  abandoned. The new plan replaces the old one only when its last item is in: an upload broken off
  halfway (or refused at an item, with that item's error code) leaves the previous plan intact.
- Download: MISSION_REQUEST_LIST -> MISSION_COUNT; MISSION_REQUEST_INT (or the legacy
  MISSION_REQUEST, answered with MISSION_ITEM) -> the item.
- On ArduCopter's link item 0 of a mission is home, as ArduPilot and QGroundControl have it: an
  empty mission downloads as one item (home), an uploaded item 0 is not flown.
- MISSION_CLEAR_ALL, MISSION_SET_CURRENT; MISSION_CURRENT goes out as a stream.

Items are checked as they come (``fc.navigation.mission.check``): a wrong one ends the upload
with the protocol's code (MAV_MISSION_INVALID_PARAM5_X for a latitude no place has, ...).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import common as mavlink

from fc.model.frames import GPS_ORIGIN
from fc.navigation.fence import FenceError, Zone, zones_of
from fc.navigation.mission import MissionItem, check, renumbered

ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
MISSION = mavlink.MAV_MISSION_TYPE_MISSION
FENCE = mavlink.MAV_MISSION_TYPE_FENCE
RALLY = mavlink.MAV_MISSION_TYPE_RALLY
TYPES = {MISSION: "mission", FENCE: "fence", RALLY: "rally"}
ITEM_TIMEOUT_S = 1.5
"""The protocol's default time for an item to answer a request (mavlink.io, mission protocol)."""
RETRIES = 5
MAX_ITEMS = 700
"""ArduPilot keeps about this many on a board with little storage; fc has room, but a count of
millions is a mistake, answered MAV_MISSION_NO_SPACE."""
NO_MISSION_TOTAL = 0xFFFF
"""MISSION_CURRENT's total when the vehicle has no mission (0 says it does not tell)."""
MESSAGES = (
    "MISSION_REQUEST_LIST",
    "MISSION_COUNT",
    "MISSION_ITEM",
    "MISSION_ITEM_INT",
    "MISSION_REQUEST",
    "MISSION_REQUEST_INT",
    "MISSION_CLEAR_ALL",
    "MISSION_SET_CURRENT",
    "MISSION_ACK",
)
"""Every mission message the autopilot hands to ``MissionStore.handle``."""


@dataclass
class Upload:
    """An upload under way: from whom, what type, how many, which item next."""

    to: tuple[int, int]
    mission_type: int
    count: int
    home_first: bool
    items: list[MissionItem] = field(default_factory=list)
    asked_t: float = 0.0
    retries: int = 0


def home_item() -> MissionItem:
    """Item 0 of ArduCopter's link: home, where the vehicle armed (here, the local origin)."""
    lat, lon, _ = GPS_ORIGIN
    return MissionItem(0, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_CMD_NAV_WAYPOINT, x=round(lat * 1e7),
                       y=round(lon * 1e7), z=0.0)  # fmt: skip


class MissionStore:
    """The plans of each mission type, the current item, and one upload at a time."""

    def __init__(self) -> None:
        self.plans: dict[int, list[MissionItem]] = {t: [] for t in TYPES}
        self.fence: list[Zone] = []  # the fence plan's zones (fc.navigation.fence), enforced
        self.rally: list[tuple[float, float]] = []  # the rally plan's points (NE, m): RTL's choice
        self.home_first = False  # the mission was uploaded with ArduCopter's home as item 0
        self.current = 0
        self.upload: Upload | None = None
        self.changed = False  # a new plan or current item: MISSION_CURRENT goes out now
        self.complete = False  # AUTO reached the last item (MISSION_CURRENT's MISSION_STATE_COMPLETE)
        self.events: list[str] = []  # what happened, to say
        self.refused: list[str] = []  # requests refused, to count (RJ_MISSION) and say at a bounded rate

    def make_current(self, seq: int, say: bool = True) -> None:
        """Item ``seq`` is the current one; ``say``: MISSION_CURRENT says so at once (else its
        stream does, as the vehicle flies on through the plan)."""
        self.current = seq
        self.changed = self.changed or say

    def restart(self) -> None:
        """AUTO flies the mission (again) from its current item: it is not complete."""
        self.complete = False

    def reached(self, following: int, last: bool) -> None:
        """An item was reached: ``following`` is current (said at once); ``last``: AUTO reached the
        last item, and the mission is complete."""
        self.make_current(following)
        self.complete = last

    def flight_plan(self) -> tuple[list[MissionItem], int]:
        """The mission and the index of its first item to fly (1 when item 0 is home)."""
        return self.plans[MISSION], 1 if self.home_first else 0

    def flown_count(self) -> int:
        """How many of the mission's items are flown (home not counted): 0 for no mission."""
        plan, first = self.flight_plan()
        return max(len(plan) - first, 0)

    def handle(self, msg, t: float, ardupilot: bool) -> list:
        """The answers to one mission message (``MESSAGES``) from a link that speaks ArduCopter's
        dialect (``ardupilot``) or PX4's."""
        kind = msg.get_type()
        to = (msg.get_srcSystem(), msg.get_srcComponent())
        mission_type = getattr(msg, "mission_type", MISSION)
        if kind == "MISSION_ACK":
            return []  # the end of a download: nothing is kept for it
        if mission_type not in TYPES:
            return [self._ack(to, mavlink.MAV_MISSION_UNSUPPORTED, mission_type)]
        if kind == "MISSION_REQUEST_LIST":
            return [
                mavlink.MAVLink_mission_count_message(*to, len(self._listed(mission_type, ardupilot)), mission_type)
            ]
        if kind in ("MISSION_REQUEST", "MISSION_REQUEST_INT"):
            return [self._item(msg, to, mission_type, ardupilot, legacy=kind == "MISSION_REQUEST")]
        if kind == "MISSION_CLEAR_ALL":
            return self._clear(to, mission_type)
        if kind == "MISSION_SET_CURRENT":
            seq = msg.seq - self.shift(ardupilot)  # the link's numbering, the store's
            if not 0 <= seq < len(self.plans[MISSION]):
                self.refused.append(f"mission: no item {msg.seq} to make current")
                return []
            self.current, self.changed = seq, True
            return []
        if kind == "MISSION_COUNT":
            return self._start_upload(msg, to, mission_type, t, ardupilot)
        return self._receive_item(msg, to, t)

    def shift(self, ardupilot: bool) -> int:
        """How far a link numbers the mission's items from the store: ArduCopter's link counts home
        as item 0 (+1 for a plan uploaded without it), PX4's does not (-1 for one uploaded with it)."""
        if ardupilot != self.home_first:
            return 1 if ardupilot else -1
        return 0

    def _listed(self, mission_type: int, ardupilot: bool) -> list[MissionItem]:
        plan = self.plans[mission_type]
        shift = self.shift(ardupilot) if mission_type == MISSION else 0
        if shift > 0:
            return [home_item(), *renumbered(plan, +1)]
        if shift < 0:
            return renumbered(plan[1:], -1)
        return plan

    def _item(self, msg, to: tuple[int, int], mission_type: int, ardupilot: bool, legacy: bool):
        listed = self._listed(mission_type, ardupilot)
        if not 0 <= msg.seq < len(listed):
            return self._ack(to, mavlink.MAV_MISSION_INVALID_SEQUENCE, mission_type)
        item = listed[msg.seq]
        if legacy:
            return item.legacy_message(to, item.seq == self.current)
        return item.message(to, item.seq == self.current)

    def _start_upload(self, msg, to: tuple[int, int], mission_type: int, t: float, ardupilot: bool) -> list:
        if not 0 <= msg.count <= MAX_ITEMS:
            return [self._ack(to, mavlink.MAV_MISSION_NO_SPACE, mission_type)]
        if msg.count == 0:  # an empty upload clears, as MISSION_CLEAR_ALL does
            return self._clear(to, mission_type)
        self.upload = Upload(to, mission_type, msg.count, ardupilot and mission_type == MISSION, asked_t=t)
        return [self._request(0)]

    def _request(self, seq: int):
        up = self.upload
        return mavlink.MAVLink_mission_request_int_message(*up.to, seq, up.mission_type)

    def _receive_item(self, msg, to: tuple[int, int], t: float) -> list:
        up = self.upload
        mission_type = getattr(msg, "mission_type", MISSION)
        if up is None or to != up.to or mission_type != up.mission_type:
            return [self._ack(to, mavlink.MAV_MISSION_DENIED if up else mavlink.MAV_MISSION_ERROR, mission_type)]
        if msg.seq != len(up.items):  # a repeat or a skip: ask again for the one expected
            return [self._request(len(up.items))]
        item = MissionItem.of(msg)
        result = ACCEPTED if (up.home_first and msg.seq == 0) or mission_type != MISSION else check(item)
        if mission_type != MISSION and not all(math.isfinite(v) for v in (item.param1, item.z)):
            result = mavlink.MAV_MISSION_INVALID
        if result != ACCEPTED:
            self.upload = None
            self.refused.append(f"mission upload refused at item {msg.seq}: {_result_name(result)}")
            return [self._ack(to, result, mission_type)]
        up.items.append(item)
        up.asked_t, up.retries = t, 0
        if len(up.items) < up.count:
            return [self._request(len(up.items))]
        try:
            self._replace(mission_type, up.items)
        except FenceError as exc:  # a fence is checked whole: a polygon's vertices come one by one
            self.upload = None
            self.refused.append(f"fence upload refused: {exc}")
            return [self._ack(to, exc.result, mission_type)]
        if mission_type == MISSION:
            self.home_first = up.home_first
            self.current, self.changed = (1 if up.home_first and up.count > 1 else 0), True
            self.complete = False  # a new plan is not flown yet
        self.upload = None
        self.events.append(f"{TYPES[mission_type]} received: {up.count} items")
        return [self._ack(to, ACCEPTED, mission_type)]

    def _clear(self, to: tuple[int, int], mission_type: int) -> list:
        self.upload = None
        self._replace(mission_type, [])
        if mission_type == MISSION:
            self.current, self.home_first, self.changed, self.complete = 0, False, True, False
        return [self._ack(to, ACCEPTED, mission_type)]

    def _replace(self, mission_type: int, items: list[MissionItem]) -> None:
        """``items`` are the plan of ``mission_type``; a fence's zones (FenceError if they are none,
        and the old fence stays) and the rally points with them."""
        if mission_type == FENCE:
            self.fence = zones_of(items)
        elif mission_type == RALLY:
            self.rally = [item.ned()[:2] for item in items]
        self.plans[mission_type] = items

    def service(self, t: float) -> list:
        """An upload's request again when its answer is late; the upload abandoned after RETRIES."""
        up = self.upload
        if up is None or t - up.asked_t < ITEM_TIMEOUT_S:
            return []
        if up.retries >= RETRIES:
            self.upload = None
            self.events.append(f"mission upload abandoned at item {len(up.items)}: no answer; the old plan stays")
            return [self._ack(up.to, mavlink.MAV_MISSION_OPERATION_CANCELLED, up.mission_type)]
        up.retries += 1
        up.asked_t = t
        return [self._request(len(up.items))]

    @staticmethod
    def _ack(to: tuple[int, int], result: int, mission_type: int):
        return mavlink.MAVLink_mission_ack_message(*to, result, mission_type)


def _result_name(result: int) -> str:
    entry = mavlink.enums["MAV_MISSION_RESULT"].get(result)
    return entry.name if entry else str(result)
