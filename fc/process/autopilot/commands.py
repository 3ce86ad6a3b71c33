"""COMMAND_LONG / COMMAND_INT and SET_MODE: arming, modes,
takeoff and land, message intervals and requests; each answered by a COMMAND_ACK."""

from __future__ import annotations

import math

from pymavlink.dialects.v20 import common as mavlink

from fc.process.autopilot.base import (
    ACCEPTED,
    DENIED,
    FORCE_MAGIC,
    SYSTEM_ID,
    TEMPORARILY_REJECTED,
    UNSUPPORTED,
    default_interval,
)
from fc.process.modes import GUIDED, LAND, MODE_NAMES, SETPOINT_MODES
from fc.process.telemetry import STREAM_RATES_HZ


def whole_number(value: float) -> int | None:
    """A COMMAND_LONG parameter read as an integer (a mode, a message id), or None when it is not
    a finite number in range: MAVSDK sends NaN in every parameter it does not use."""
    if not abs(value) < 2.0**31:  # NaN and inf fail this too
        return None
    return round(value)


class Commands:
    """A part of ``Autopilot`` (fc.process.autopilot.core), on its state."""

    def _ack(self, command: int, result: int, text: str = "", t: float = 0.0) -> None:
        """Every COMMAND_LONG gets its COMMAND_ACK; a refusal's reason is counted and said at a
        bounded rate (``fc.process.refusals``)."""
        self.outbox.append(mavlink.MAVLink_command_ack_message(command, result, 0, 0, 0, 0))
        if text and result == ACCEPTED:
            self.statustext(mavlink.MAV_SEVERITY_INFO, text)
        elif result not in (ACCEPTED, UNSUPPORTED):
            reason = "RJ_TKOFF" if command == mavlink.MAV_CMD_NAV_TAKEOFF else "RJ_CMD"
            self.refusals.refuse(reason, text or f"command {command} refused", t)

    def _on_command_int(self, msg, t: float) -> None:
        if self._for_us(msg):
            self._ack(msg.command, UNSUPPORTED)

    def _on_command_long(self, msg, t: float) -> None:
        if not self._for_us(msg):
            return
        c = msg.command
        if c == mavlink.MAV_CMD_COMPONENT_ARM_DISARM:
            arm = whole_number(msg.param1)
            if arm not in (0, 1):
                self._ack(c, DENIED, f"arm/disarm: param1 {msg.param1:g} must be 1 (arm) or 0 (disarm)", t)
                return
            force = whole_number(msg.param2) == FORCE_MAGIC  # NaN (MAVSDK's "unused") is no force
            result, text = self.arm(t, force) if arm else self.disarm(t, force)
            self._ack(c, result, text if result != ACCEPTED else "", t)
        elif c == mavlink.MAV_CMD_DO_SET_MODE:
            mode = whole_number(msg.param2)
            if mode is None:
                self._ack(c, DENIED, f"set mode: param2 {msg.param2:g} is not a mode number", t)
            else:
                self._ack(c, *self._request_mode(mode, t), t)
        elif c == mavlink.MAV_CMD_NAV_TAKEOFF:
            self._ack(c, *self._takeoff(msg.param7, t), t)
        elif c == mavlink.MAV_CMD_NAV_LAND:
            if not self.armed:
                self._ack(c, TEMPORARILY_REJECTED, "land: not armed", t)
            else:
                if self.mode != LAND:
                    self._set_mode(LAND, t)
                self._ack(c, ACCEPTED)
        elif c == mavlink.MAV_CMD_SET_MESSAGE_INTERVAL:
            msgid = whole_number(msg.param1)
            if msgid is None or not math.isfinite(msg.param2):
                self._ack(c, DENIED, "set_message_interval: param1 and param2 must be numbers", t)
            else:
                self._ack(c, *self._set_interval(msgid, msg.param2), t)
        elif c == mavlink.MAV_CMD_REQUEST_MESSAGE:
            msgid = whole_number(msg.param1)
            built = None if msgid is None else self._build(self._name_of(msgid), t)
            if built is None:
                self._ack(c, DENIED, f"request_message: cannot send message {msg.param1:g}", t)
            else:
                self._ack(c, ACCEPTED)
                self.outbox.extend(built if isinstance(built, list) else [built])
        elif c == mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            self._ack(c, ACCEPTED)
            self.outbox.append(self._build("AUTOPILOT_VERSION", t))
        else:
            self._ack(c, UNSUPPORTED)

    def _on_set_mode(self, msg, t: float) -> None:
        if msg.target_system in (0, SYSTEM_ID):
            _result, text = self._request_mode(int(msg.custom_mode), t)
            if text:
                self.refusals.refuse("RJ_CMD", f"SET_MODE refused: {text}", t)

    def _request_mode(self, mode: int, t: float) -> tuple[int, str]:
        if mode not in MODE_NAMES:
            return DENIED, f"unknown mode {mode}; modes: " + ", ".join(f"{n} {k}" for k, n in MODE_NAMES.items())
        if mode == LAND and not self.armed:
            return TEMPORARILY_REJECTED, "LAND: not armed"
        if mode != self.mode:
            self._set_mode(mode, t)
        return ACCEPTED, ""

    def _takeoff(self, altitude: float, t: float) -> tuple[int, str]:
        if not self.armed:
            return TEMPORARILY_REJECTED, "takeoff: arm first"
        outside = self._fence(altitude) if math.isfinite(altitude) else "altitude is not a finite number"
        if outside or altitude <= 0.0:
            return DENIED, f"takeoff refused: {outside or f'altitude {altitude:g} m is not above the ground'}"
        if self.mode not in SETPOINT_MODES:
            self._set_mode(GUIDED, t)
        self.climb = (self.altitude(), float(altitude), t)
        self.altitude_target = None
        self._event(f"takeoff to {altitude:g} m")
        return ACCEPTED, ""

    def _name_of(self, msgid: int) -> str | None:
        cls = mavlink.mavlink_map.get(msgid)
        return None if cls is None else cls.msgname

    def _set_interval(self, msgid: int, interval_us: float) -> tuple[int, str]:
        name = self._name_of(msgid)
        if name not in STREAM_RATES_HZ:
            return DENIED, f"set_message_interval: message {msgid} is not a stream of this vehicle"
        if interval_us < 0:
            self.intervals[name] = math.inf
        elif interval_us == 0:
            self.intervals[name] = default_interval(name)
        else:
            self.intervals[name] = max(interval_us * 1e-6, 1.0 / self.rate_hz)
        return ACCEPTED, ""
