"""The two dialects fc speaks: ArduCopter's and PX4's mode numbers, heartbeats and thrust.

One vehicle, one set of modes (``fc.process.modes``), two ways to name them on the wire, one per
link, as PX4's SITL has two links (docs/sitl.md, "Dialects"):

- the GCS link (``--udp``, 14550) speaks ArduCopter's by default: its HEARTBEAT says
  MAV_AUTOPILOT_ARDUPILOTMEGA with ArduCopter's custom-mode numbers, which MAVProxy, QGroundControl
  and MAVSDK all read as ArduCopter's (MAVSDK then asks for GUIDED when a script starts offboard,
  and LOITER for hold); SET_ATTITUDE_TARGET thrust is a climb rate unless GUID_OPTIONS bit 3;
- the offboard API link (14540 + instance, where MAVSDK's examples listen for PX4's SITL) speaks
  PX4's: MAV_AUTOPILOT_PX4, custom_mode = main mode << 16 | sub mode << 24, OFFBOARD thrust is the
  collective thrust over its maximum.

A request for a mode this vehicle cannot fly as asked (no RC sticks; a hold without a position
estimate) is flown as the nearest mode it has, said in the answer, or refused with the reason.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

from fc.process.modes import (
    ALT_HOLD,
    AUTO,
    BRAKE,
    CIRCLE,
    GUIDED,
    GUIDED_NOGPS,
    LAND,
    LOITER,
    MODE_NAMES,
    POSHOLD,
    RTL,
)

# PX4's custom modes (PX4's src/modules/commander/px4_custom_mode.h)
PX4_MANUAL, PX4_ALTCTL, PX4_POSCTL, PX4_AUTO, PX4_ACRO, PX4_OFFBOARD, PX4_STABILIZED, PX4_RATTITUDE = range(1, 9)
PX4_AUTO_READY, PX4_AUTO_TAKEOFF, PX4_AUTO_LOITER, PX4_AUTO_MISSION, PX4_AUTO_RTL, PX4_AUTO_LAND = range(1, 7)
PX4_AUTO_RTGS = 7  # return to ground station
PX4_POSCTL_ORBIT = 1  # POSCTL's sub mode: Orbit (MAV_CMD_DO_ORBIT)
PX4_MAIN_NAMES = {
    PX4_MANUAL: "MANUAL",
    PX4_ALTCTL: "ALTCTL",
    PX4_POSCTL: "POSCTL",
    PX4_AUTO: "AUTO",
    PX4_ACRO: "ACRO",
    PX4_OFFBOARD: "OFFBOARD",
    PX4_STABILIZED: "STABILIZED",
    PX4_RATTITUDE: "RATTITUDE",
}
PX4_AUTO_NAMES = {
    PX4_AUTO_READY: "READY",
    PX4_AUTO_TAKEOFF: "TAKEOFF",
    PX4_AUTO_LOITER: "LOITER",
    PX4_AUTO_MISSION: "MISSION",
    PX4_AUTO_RTL: "RTL",
    PX4_AUTO_LAND: "LAND",
    PX4_AUTO_RTGS: "RTGS",
    8: "FOLLOW_TARGET",
    9: "PRECLAND",
}

# ArduCopter's modes that fc does not fly (ArduCopter's mode.h numbers)
COPTER_OTHER = {
    0: "STABILIZE",
    1: "ACRO",
    11: "DRIFT",
    13: "SPORT",
    14: "FLIP",
    15: "AUTOTUNE",
    18: "THROW",
    21: "SMART_RTL",
}
GUID_OPTIONS_THRUST = 8
"""GUID_OPTIONS bit 3, as ArduCopter's: SET_ATTITUDE_TARGET thrust is thrust, not a climb rate."""

NO_STICKS = "needs a pilot's sticks, and fc has no RC input"
COPTER_FLOWN = (ALT_HOLD, AUTO, GUIDED, LOITER, RTL, CIRCLE, LAND, POSHOLD, BRAKE, GUIDED_NOGPS)


@dataclass(frozen=True)
class ModeRequest:
    """What a mode request becomes: the mode fc flies (None: refused) and what to say about it."""

    mode: int | None
    text: str = ""  # the refusal's reason, or how a request is flown when not as asked
    takeoff: bool = False  # PX4's AUTO.TAKEOFF: a takeoff to MIS_TAKEOFF_ALT
    hold: bool = False  # ALT_HOLD asked for as a hold (PX4's AUTO.LOITER, ArduCopter's LOITER): PX4 names it so
    name: str = ""  # the mode as it was asked for (PX4's AUTO.LOITER for fc's LOITER), for what fc says


def px4_custom_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


def px4_mode_name(main: int, sub: int) -> str:
    name = PX4_MAIN_NAMES.get(main, str(main))
    if main == PX4_POSCTL and sub == PX4_POSCTL_ORBIT:
        return "ORBIT"
    return f"AUTO.{PX4_AUTO_NAMES.get(sub, sub)}" if main == PX4_AUTO else name


def px4_request(main: int, sub: int) -> ModeRequest:
    """A PX4 main/sub mode as fc flies it."""
    name = px4_mode_name(main, sub)
    if main == PX4_OFFBOARD:
        return ModeRequest(GUIDED)
    if main == PX4_ALTCTL:
        return ModeRequest(ALT_HOLD)
    if main == PX4_POSCTL and sub == PX4_POSCTL_ORBIT:  # PX4 enters it by DO_ORBIT; asked for, a circle ahead
        return ModeRequest(CIRCLE, name=name)
    if main == PX4_POSCTL:  # with no sticks, a hold of the position
        return ModeRequest(POSHOLD, name=name)
    if main == PX4_AUTO and sub == PX4_AUTO_LOITER:
        return ModeRequest(LOITER, name=name)
    if main == PX4_AUTO and sub == PX4_AUTO_LAND:
        return ModeRequest(LAND)
    if main == PX4_AUTO and sub == PX4_AUTO_TAKEOFF:
        return ModeRequest(None, takeoff=True)
    if main == PX4_AUTO and sub == PX4_AUTO_RTL:
        return ModeRequest(RTL, name=name)
    if main == PX4_AUTO and sub == PX4_AUTO_MISSION:
        return ModeRequest(AUTO, name=name)
    if main in (PX4_MANUAL, PX4_ACRO, PX4_STABILIZED, PX4_RATTITUDE):
        return ModeRequest(None, f"{name} refused: it {NO_STICKS}")
    return ModeRequest(None, f"PX4 mode {name} (main {main}, sub {sub}) is not flown here")


def copter_request(number: int) -> ModeRequest:
    """An ArduCopter mode number as fc flies it."""
    if number in COPTER_FLOWN:
        return ModeRequest(number)
    name = COPTER_OTHER.get(number)
    if name == "SMART_RTL":  # ArduCopter's own fallback for it when it has no path: RTL
        return ModeRequest(RTL, "SMART_RTL flies as RTL (fc keeps no path)", name=name)
    if name is not None:
        return ModeRequest(None, f"{name} refused: it {NO_STICKS}")
    flown = ", ".join(f"{n} {MODE_NAMES[n]}" for n in COPTER_FLOWN)
    return ModeRequest(None, f"unknown mode {number}; modes: {flown}")


class Dialect:
    """How one link names modes and reads thrust."""

    name = ""
    autopilot = mavlink.MAV_AUTOPILOT_GENERIC

    def custom_mode(self, mode: int, taking_off: bool, hold: bool) -> int:
        raise NotImplementedError

    def do_set_mode(self, param2: int, param3: int | None) -> ModeRequest:
        """MAV_CMD_DO_SET_MODE's custom mode (param2) and sub mode (param3)."""
        raise NotImplementedError

    def set_mode(self, custom_mode: int) -> ModeRequest:
        """SET_MODE's custom_mode. PX4's numbers (main mode << 16, the low 16 bits reserved, zero)
        never collide with ArduCopter's (below 256), so either is understood on either link."""
        if custom_mode >= 1 << 16:
            if custom_mode & 0xFFFF:
                return ModeRequest(None, f"custom mode {custom_mode:#x} is neither ArduCopter's nor PX4's")
            return px4_request((custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF)
        return copter_request(custom_mode)

    def thrust_is_thrust(self, guid_options: int) -> bool:
        """Whether SET_ATTITUDE_TARGET thrust is the collective thrust over its maximum (else a climb rate)."""
        raise NotImplementedError


class ArduCopter(Dialect):
    name = "ardupilot"
    autopilot = mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA

    def custom_mode(self, mode: int, taking_off: bool, hold: bool) -> int:
        return mode

    def do_set_mode(self, param2: int, param3: int | None) -> ModeRequest:
        return copter_request(param2)

    def thrust_is_thrust(self, guid_options: int) -> bool:
        return bool(guid_options & GUID_OPTIONS_THRUST)


class Px4(Dialect):
    name = "px4"
    autopilot = mavlink.MAV_AUTOPILOT_PX4

    def custom_mode(self, mode: int, taking_off: bool, hold: bool) -> int:
        if taking_off:
            return px4_custom_mode(PX4_AUTO, PX4_AUTO_TAKEOFF)
        if mode == LAND:
            return px4_custom_mode(PX4_AUTO, PX4_AUTO_LAND)
        if mode in (GUIDED, GUIDED_NOGPS):
            return px4_custom_mode(PX4_OFFBOARD)
        if mode in (LOITER, BRAKE):
            return px4_custom_mode(PX4_AUTO, PX4_AUTO_LOITER)
        if mode == POSHOLD:
            return px4_custom_mode(PX4_POSCTL)
        if mode == RTL:
            return px4_custom_mode(PX4_AUTO, PX4_AUTO_RTL)
        if mode == AUTO:
            return px4_custom_mode(PX4_AUTO, PX4_AUTO_MISSION)
        if mode == CIRCLE:
            return px4_custom_mode(PX4_POSCTL, PX4_POSCTL_ORBIT)
        return px4_custom_mode(PX4_AUTO, PX4_AUTO_LOITER) if hold else px4_custom_mode(PX4_ALTCTL)

    def do_set_mode(self, param2: int, param3: int | None) -> ModeRequest:
        return px4_request(param2, param3 or 0)

    def thrust_is_thrust(self, guid_options: int) -> bool:
        return True


DIALECTS: dict[str, Dialect] = {d.name: d for d in (ArduCopter(), Px4())}
