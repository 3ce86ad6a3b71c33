"""The parameter protocol (PARAM_REQUEST_LIST/READ, PARAM_SET) and the FTP refusal that sends MAVProxy to it."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mavlink

from fc.process.autopilot.base import (
    FTP_ERR_FILE_NOT_FOUND,
    PARAM_LIST_HOLDOFF_S,
)
from fc.process.params import REARM_PARAMETER

if TYPE_CHECKING:
    from fc.process.autopilot.core import Autopilot


class ParameterProtocol:
    """A part of ``Autopilot`` (fc.process.autopilot.core) with its own memory: when the last full
    list went out. It reads and sets the autopilot's parameter table, and flies a new value through
    the autopilot's calls (``validate``, ``apply_params``, ``event``)."""

    def __init__(self, autopilot: Autopilot) -> None:
        self.ap = autopilot
        self.list_t = -math.inf  # when the last full parameter list went out

    def handlers(self) -> dict[str, Callable]:
        """The messages this part answers, by MAVLink name."""
        return {
            "PARAM_REQUEST_LIST": self.on_request_list,
            "PARAM_REQUEST_READ": self.on_request_read,
            "PARAM_SET": self.on_set,
            "FILE_TRANSFER_PROTOCOL": self.on_file_transfer_protocol,
        }

    def value(self, name: str) -> mavlink.MAVLink_param_value_message:
        """PARAM_VALUE of parameter ``name``."""
        params = self.ap.params
        names = params.names()
        return mavlink.MAVLink_param_value_message(
            name.encode(), params[name], mavlink.MAV_PARAM_TYPE_REAL32, len(names), names.index(name)
        )

    def on_request_list(self, msg, t: float) -> None:
        ap = self.ap
        if not ap.for_us(msg):
            return
        if t - self.list_t < PARAM_LIST_HOLDOFF_S:  # one request must not buy 30 answers at any rate
            ago = t - self.list_t
            ap.refusals.refuse("RJ_PLIST", f"PARAM_REQUEST_LIST ignored: a list went out {ago:.2f} s ago", t)
            return
        self.list_t = t
        ap.replies.extend(self.value(n) for n in ap.params.names())

    def on_request_read(self, msg, t: float) -> None:
        ap = self.ap
        if not ap.for_us(msg):
            return
        names = ap.params.names()
        name = (
            msg.param_id.rstrip("\x00")
            if msg.param_index < 0
            else (names[msg.param_index] if msg.param_index < len(names) else "")
        )
        if name in names:
            ap.replies.append(self.value(name))

    def on_set(self, msg, t: float) -> None:
        ap = self.ap
        if not ap.for_us(msg):
            return
        params = ap.params
        name = msg.param_id.rstrip("\x00")
        if name not in params.names():
            ap.refusals.refuse("RJ_PARAM", f"PARAM_SET: unknown parameter {name!r}", t)
            return
        reason = params.set(name, float(msg.param_value), ap.armed, ap.validate)
        if reason:
            ap.refusals.refuse("RJ_PARAM", f"{name} refused: {reason}", t)
        else:
            rearm = name == REARM_PARAMETER and params[name] == 1.0
            if rearm:
                params.values[name] = 0.0  # a command, not a setting: it reads 0 again
            ap.apply_params()
            if rearm and ap.guard.tripped and ap.guarded is not None:
                ap.guarded.rearm()  # the user's memory restarts from zero
                ap.event(f"guard: {params.law.name} re-armed, its memory restarted")
            ap.log(f"parameter {name} = {params[name]:g}")
        ap.outbox.append(self.value(name))  # to every link: each GCS sees the new value

    def on_file_transfer_protocol(self, msg, t: float) -> None:
        """FTP is not offered: NAK every request, so MAVProxy falls back to the parameter protocol."""
        request = bytes(msg.payload)
        seq = (int.from_bytes(request[0:2], "little") + 1) % 65536
        nak = bytearray(251)
        nak[0:2] = seq.to_bytes(2, "little")
        nak[2] = request[2]  # session
        nak[3] = 129  # NAK
        nak[4] = 1  # size of data: one error code
        nak[5] = request[3]  # the opcode that failed
        nak[12] = FTP_ERR_FILE_NOT_FOUND  # as ArduPilot's GCS_FTP: MAVProxy then asks for the parameters
        self.ap.replies.append(
            mavlink.MAVLink_file_transfer_protocol_message(0, msg.get_srcSystem(), msg.get_srcComponent(), nak)
        )
