"""The parameter protocol (PARAM_REQUEST_LIST/READ, PARAM_SET) and the FTP refusal that sends MAVProxy to it."""

from __future__ import annotations

from pymavlink.dialects.v20 import common as mavlink

from fc.process.autopilot.base import (
    FTP_ERR_FILE_NOT_FOUND,
    PARAM_LIST_HOLDOFF_S,
)
from fc.process.params import REARM_PARAMETER


class ParameterProtocol:
    """A part of ``Autopilot`` (fc.process.autopilot.core), on its state."""

    def _param_value(self, name: str):
        names = self.params.names()
        return mavlink.MAVLink_param_value_message(
            name.encode(), self.params[name], mavlink.MAV_PARAM_TYPE_REAL32, len(names), names.index(name)
        )

    def _on_param_request_list(self, msg, t: float) -> None:
        if not self._for_us(msg):
            return
        if t - self.param_list_t < PARAM_LIST_HOLDOFF_S:  # one request must not buy 30 answers at any rate
            self.refusals.refuse(
                "RJ_PLIST", f"PARAM_REQUEST_LIST ignored: a list went out {t - self.param_list_t:.2f} s ago", t
            )
            return
        self.param_list_t = t
        self.replies.extend(self._param_value(n) for n in self.params.names())

    def _on_param_request_read(self, msg, t: float) -> None:
        if not self._for_us(msg):
            return
        names = self.params.names()
        name = (
            msg.param_id.rstrip("\x00")
            if msg.param_index < 0
            else (names[msg.param_index] if msg.param_index < len(names) else "")
        )
        if name in names:
            self.replies.append(self._param_value(name))

    def _on_param_set(self, msg, t: float) -> None:
        if not self._for_us(msg):
            return
        name = msg.param_id.rstrip("\x00")
        if name not in self.params.names():
            self.refusals.refuse("RJ_PARAM", f"PARAM_SET: unknown parameter {name!r}", t)
            return
        reason = self.params.set(name, float(msg.param_value), self.armed, self.validate)
        if reason:
            self.refusals.refuse("RJ_PARAM", f"{name} refused: {reason}", t)
        else:
            rearm = name == REARM_PARAMETER and self.params[name] == 1.0
            if rearm:
                self.params.values[name] = 0.0  # a command, not a setting: it reads 0 again
            self.apply_params()
            if rearm and self.guard.tripped and self.guarded is not None:
                self.guarded.rearm()  # the user's memory restarts from zero
                self.event(f"guard: {self.params.law.name} re-armed, its memory restarted")
            self.log(f"parameter {name} = {self.params[name]:g}")
        self.outbox.append(self._param_value(name))  # to every link: each GCS sees the new value

    def _on_file_transfer_protocol(self, msg, t: float) -> None:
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
        self.replies.append(
            mavlink.MAVLink_file_transfer_protocol_message(0, msg.get_srcSystem(), msg.get_srcComponent(), nak)
        )
