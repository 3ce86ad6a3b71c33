"""The mission protocol, answered at once: this vehicle has no horizontal loop, so it holds no mission.

MAVSDK's mission plugin and QGroundControl's plan view ask for the mission when they connect and
upload one when told to; unanswered, each waits for its timeout (MAVSDK: several seconds per
retry) before it gives up. Here:

- MISSION_REQUEST_LIST -> MISSION_COUNT 0 (of the asked mission type): the download ends at once;
- MISSION_COUNT (an upload starts) -> MISSION_ACK MAV_MISSION_UNSUPPORTED, and so is every
  MISSION_ITEM(_INT) sent anyway;
- MISSION_REQUEST(_INT) (an item of the empty mission) -> MISSION_ACK MAV_MISSION_INVALID_SEQUENCE;
- MISSION_CLEAR_ALL -> MISSION_ACK MAV_MISSION_ACCEPTED: there was nothing, and now there is nothing.

Each answer goes to the sender's system and component, as the protocol addresses them.
"""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

ACCEPTED = mavlink.MAV_MISSION_ACCEPTED
UNSUPPORTED = mavlink.MAV_MISSION_UNSUPPORTED
INVALID_SEQUENCE = mavlink.MAV_MISSION_INVALID_SEQUENCE

_ACKS = {
    "MISSION_COUNT": UNSUPPORTED,
    "MISSION_ITEM": UNSUPPORTED,
    "MISSION_ITEM_INT": UNSUPPORTED,
    "MISSION_REQUEST": INVALID_SEQUENCE,
    "MISSION_REQUEST_INT": INVALID_SEQUENCE,
    "MISSION_CLEAR_ALL": ACCEPTED,
}
MESSAGES = ("MISSION_REQUEST_LIST", *_ACKS)
"""Every mission message the autopilot answers (``fc.process.autopilot.Autopilot.handle``)."""


def mission_reply(msg) -> mavlink.MAVLink_message:
    """The answer to one mission message of ``MESSAGES``."""
    kind = msg.get_type()
    to = (msg.get_srcSystem(), msg.get_srcComponent())
    mission_type = getattr(msg, "mission_type", mavlink.MAV_MISSION_TYPE_MISSION)
    if kind == "MISSION_REQUEST_LIST":
        return mavlink.MAVLink_mission_count_message(*to, 0, mission_type)
    return mavlink.MAVLink_mission_ack_message(*to, _ACKS[kind], mission_type)
