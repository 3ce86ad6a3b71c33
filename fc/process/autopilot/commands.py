"""COMMAND_LONG / COMMAND_INT and SET_MODE: arming, modes,
takeoff and land, message intervals and requests; each answered by a COMMAND_ACK."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mavlink

from fc.navigation.targets import GLOBAL_FRAMES
from fc.process.autopilot.base import (
    ACCEPTED,
    DENIED,
    FORCE_MAGIC,
    TEMPORARILY_REJECTED,
    UNSUPPORTED,
    whole_number,
)
from fc.process.autopilot.streams import message_name
from fc.process.dialects import ModeRequest
from fc.process.modes import (
    ALT_HOLD,
    AUTO,
    CIRCLE,
    HOLD_MODES,
    LAND,
    MODE_NAMES,
    POSITION_MODES,
    RTL,
    SETPOINT_MODES,
)

if TYPE_CHECKING:
    from fc.process.autopilot.core import Autopilot


class Commands:
    """A part of ``Autopilot`` (fc.process.autopilot.core) with no memory of its own: each command
    is answered at once by a COMMAND_ACK, from the autopilot's state, through its calls (``arm``,
    ``set_mode``, ``takeoff``, ``go_to_command``, ``orbit_command`` ...)."""

    def __init__(self, autopilot: Autopilot) -> None:
        self.ap = autopilot

    def handlers(self) -> dict[str, Callable]:
        """The messages this part answers, by MAVLink name."""
        return {
            "COMMAND_LONG": self.on_command_long,
            "COMMAND_INT": self.on_command_int,
            "SET_MODE": self.on_set_mode,
        }

    def _ack(self, command: int, result: int, text: str = "", t: float = 0.0) -> None:
        """Every COMMAND_LONG gets its COMMAND_ACK; a refusal's reason is counted and said at a
        bounded rate (``fc.process.refusals``)."""
        ap = self.ap
        ap.replies.append(mavlink.MAVLink_command_ack_message(command, result, 0, 0, 0, 0))
        if text and result == ACCEPTED:
            ap.statustext(mavlink.MAV_SEVERITY_INFO, text)
        elif result not in (ACCEPTED, UNSUPPORTED):
            reason = "RJ_TKOFF" if command == mavlink.MAV_CMD_NAV_TAKEOFF else "RJ_CMD"
            ap.refusals.refuse(reason, text or f"command {command} refused", t)

    def on_command_int(self, msg, t: float) -> None:
        """COMMAND_INT: as COMMAND_LONG, its x and y (degrees times 1e7 in the global frames) as
        param5 and param6, its frame said (MAVSDK's goto_location and QGroundControl's Go to
        location send DO_REPOSITION so)."""
        if not self.ap.for_us(msg):
            return
        scale = 1e-7 if msg.frame in GLOBAL_FRAMES else 1e-4
        self._command(msg, msg.command, (msg.param1, msg.param2, msg.param3, msg.param4,
                      msg.x * scale, msg.y * scale, msg.z), msg.frame, t)  # fmt: skip

    def on_command_long(self, msg, t: float) -> None:
        ap = self.ap
        if not ap.for_us(msg):
            return
        params = (msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7)
        # a COMMAND_LONG's place: above home on ArduCopter's link (ArduPilot converts it so), AMSL on PX4's
        frame = mavlink.MAV_FRAME_GLOBAL if ap.dialect.name == "px4" else mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT
        self._command(msg, msg.command, params, frame, t)

    def _command(self, msg, c: int, p: tuple, frame: int, t: float) -> None:
        ap = self.ap
        if c == mavlink.MAV_CMD_DO_REPOSITION:
            north, east, altitude = ap.navigation.place(p[4], p[5], p[6], frame)
            self._ack(c, *ap.navigation.go_to_command(north, east, altitude, t, p[0], p[3], "go to location"), t)
        elif c == mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            self._ack(c, *ap.navigation.return_command(t), t)
        elif c == mavlink.MAV_CMD_DO_ORBIT:
            self._ack(c, *ap.navigation.orbit_command(p, frame, t), t)
        elif c == mavlink.MAV_CMD_DO_CHANGE_SPEED:
            self._ack(c, *ap.navigation.change_speed_command(p[1]), t)
        elif c == mavlink.MAV_CMD_CONDITION_YAW:
            self._ack(c, *ap.navigation.condition_yaw_command(p[0], p[1], p[2], p[3]), t)
        elif c in (mavlink.MAV_CMD_DO_SET_MISSION_CURRENT, mavlink.MAV_CMD_MISSION_START):
            self._ack(c, *self.mission_command(c, p, t), t)
        else:
            self._command_long(msg, c, p, t)

    def mission_command(self, c: int, p: tuple, t: float) -> tuple[int, str]:
        """DO_SET_MISSION_CURRENT (param1 the item) and MISSION_START (AUTO from param1)."""
        ap = self.ap
        plan, first = ap.missions.flight_plan()
        seq = whole_number(p[0])
        if c == mavlink.MAV_CMD_MISSION_START:
            seq = first if seq is None or seq == 0 else seq
        if seq is None or not 0 <= seq < len(plan):
            return DENIED, f"mission: no item {p[0]:g} (the mission has {len(plan)})"
        ap.missions.make_current(seq)
        if c == mavlink.MAV_CMD_MISSION_START and ap.mode != AUTO:
            return self._request_mode(ModeRequest(AUTO), t)
        ap.current_item_changed(t)
        return ACCEPTED, ""

    def _command_long(self, msg, c: int, p: tuple, t: float) -> None:
        ap = self.ap
        if c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            arm = whole_number(p[0])
            if arm not in (0, 1):
                self._ack(c, DENIED, f"arm/disarm: param1 {p[0]:g} must be 1 (arm) or 0 (disarm)", t)
                return
            force = whole_number(p[1]) == FORCE_MAGIC  # NaN (MAVSDK's "unused") is no force
            result, text = ap.arm(t, force) if arm else ap.disarm(t, force)
            self._ack(c, result, text if result != ACCEPTED else "", t)
        elif c == mavlink.MAV_CMD_DO_SET_MODE:
            mode = whole_number(p[1])
            if mode is None:
                self._ack(c, DENIED, f"set mode: param2 {p[1]:g} is not a mode number", t)
            else:
                self._ack(c, *self._request_mode(ap.dialect.do_set_mode(mode, whole_number(p[2])), t), t)
        elif c == mavlink.MAV_CMD_NAV_TAKEOFF:
            altitude = p[6]
            if math.isnan(altitude) and ap.dialect.name == "px4":  # PX4's: NaN takes MIS_TAKEOFF_ALT
                altitude = ap.params["MIS_TAKEOFF_ALT"]
            self._ack(c, *ap.takeoff(altitude, t), t)
        elif c == mavlink.MAV_CMD_NAV_LAND:
            if not ap.armed:
                self._ack(c, TEMPORARILY_REJECTED, "land: not armed", t)
            else:
                if ap.mode != LAND:
                    ap.set_mode(LAND, t)
                self._ack(c, ACCEPTED)
        elif c == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            msgid = whole_number(p[0])
            if msgid is None or not math.isfinite(p[1]):
                self._ack(c, DENIED, "set_message_interval: param1 and param2 must be numbers", t)
            else:
                self._ack(c, *ap.streams.set_interval(msgid, p[1], ap.rate_hz), t)
        elif c == mavlink.MAV_CMD_REQUEST_MESSAGE:
            msgid = whole_number(p[0])
            built = None if msgid is None else ap.streams.build(message_name(msgid), t)
            if msgid is None or not 0 <= msgid < 2**24:
                self._ack(c, DENIED, f"request_message: {p[0]:g} is no message id", t)
            elif built is None:  # a message fc does not send (QGroundControl asks for AVAILABLE_MODES,
                self._ack(c, UNSUPPORTED)  # COMPONENT_METADATA...): answered at once and quietly, as ArduPilot
            else:
                self._ack(c, ACCEPTED)
                ap.replies.extend(built if isinstance(built, list) else [built])
        elif c == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._ack(c, ACCEPTED)
            ap.replies.append(ap.streams.build("AUTOPILOT_VERSION", t))
        else:
            self._ack(c, UNSUPPORTED)

    def on_set_mode(self, msg, t: float) -> None:
        ap = self.ap
        if msg.target_system in (0, ap.system_id):
            result, text = self._request_mode(ap.dialect.set_mode(int(msg.custom_mode)), t)
            if result != ACCEPTED:
                ap.refusals.refuse("RJ_CMD", f"SET_MODE refused: {text}", t)

    def _request_mode(self, request: ModeRequest, t: float) -> tuple[int, str]:
        """A mode request in the link's dialect (``fc.process.dialects``): flown, flown as the
        nearest mode this vehicle has (said), or refused with the reason."""
        ap = self.ap
        if request.takeoff:
            altitude = ap.params["MIS_TAKEOFF_ALT"]
            return ap.takeoff(altitude, t)
        mode = request.mode
        if mode is None:
            return DENIED, request.text
        if mode == LAND and not ap.armed:
            return TEMPORARILY_REJECTED, "LAND: not armed"
        if mode in POSITION_MODES:
            name = request.name or MODE_NAMES[mode]
            why = ap.position_refusal(name)
            if why and mode in HOLD_MODES:  # held as the nearest mode that needs no position, said
                request = ModeRequest(ALT_HOLD, f"{name} flies as ALT_HOLD: {why}", hold=True)
                mode = ALT_HOLD
            elif why:
                return DENIED, f"{name} refused: {why}" + ("; use LAND" if mode != AUTO else "")
            elif mode == AUTO and not ap.missions.flown_count():
                return DENIED, f"{name} refused: no mission (upload one first)"
            elif mode == AUTO and (beyond := ap.navigation.mission_beyond_fence()):  # PX4's geofence check
                return DENIED, f"{name} refused: {beyond}"
            elif mode in (RTL, CIRCLE) and not ap.armed:
                return TEMPORARILY_REJECTED, f"{name}: not armed"
        offboard = mode in SETPOINT_MODES and ap.dialect.name == "px4"
        if offboard and not (ap.mode in SETPOINT_MODES and ap.setpoints.stream_seen):
            if t - ap.setpoints.last_t() > ap.params["FS_SP_TIMEOUT"]:  # as PX4: none without a stream
                return DENIED, "OFFBOARD refused: stream setpoints first (none within FS_SP_TIMEOUT)"
            ap.set_mode(mode, t, keep_setpoints=True)
        elif mode != ap.mode or request.hold != ap.hold_label:
            ap.set_mode(mode, t, hold_label=request.hold)
        if request.text:  # how it is flown, said once here (an ACCEPTED ack's text would say it again)
            ap.event(request.text)
        return ACCEPTED, ""
