"""Telemetry logs (tlog, the format of QGroundControl, MAVProxy and ``fc --tlog``): read, record,
replay, and report how a recorded flight tracked the targets the vehicle reported.

A record is an 8-byte big-endian Unix time in microseconds, then one raw MAVLink packet
(``fc.process.link.tlog_record``). The reader walks the packets by their own length fields, so a damaged
record is counted and skipped rather than taking the rest of the file with it.
"""

from __future__ import annotations

import math
import struct
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pymavlink import mavutil
from pymavlink.dialects.v20 import all as mavlink  # every dialect: QGroundControl's tlogs, ArduPilot's

from fc.model.frames import GPS_ORIGIN
from fc.process.autopilot.base import names_place
from fc.process.link import tlog_record
from groundstation.link.client import is_armed, is_vehicle_heartbeat, mode_name, statustext_continues
from groundstation.metrics import FIXED_BAND, channel_metrics

STX_V1, STX_V2 = 0xFE, 0xFD
SIGNED = 0x01
"""MAVLink 2 incompat flag: a 13-byte signature follows the checksum."""


class TlogError(ValueError):
    """A tlog that cannot be read: the message names the file and what is wrong."""


@dataclass
class Tlog:
    path: str
    messages: list = field(default_factory=list)  # (unix time, message), in file order
    raw: list[tuple[float, bytes]] = field(default_factory=list)
    bad_records: int = 0


def _packet_length(data: bytes, at: int) -> int | None:
    if at >= len(data):
        return None
    if data[at] == STX_V2 and at + 3 <= len(data):
        return 12 + data[at + 1] + (13 if data[at + 2] & SIGNED else 0)
    if data[at] == STX_V1 and at + 2 <= len(data):
        return 8 + data[at + 1]
    return None


def read_tlog(path: str | Path) -> Tlog:
    """Every packet of a tlog, parsed; damaged records counted in ``bad_records``."""
    p = Path(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise TlogError(f"{path}: no such file") from None
    except OSError as exc:
        raise TlogError(f"{path}: cannot read it ({exc.strerror})") from None
    log = Tlog(str(path))
    parser = mavlink.MAVLink(None)
    parser.robust_parsing = True
    at = 0
    in_step = True  # False from a damaged record until a packet whose CRC checks out
    while at + 8 < len(data):
        (stamp_us,) = struct.unpack_from(">Q", data, at)
        length = _packet_length(data, at + 8)
        if length is None or at + 8 + length > len(data):
            log.bad_records += 1
            in_step = False
            at = _resync(data, at + 1)
            continue
        packet = data[at + 8 : at + 8 + length]
        try:
            msg = parser.decode(bytearray(packet))
        except Exception:  # pymavlink raises its MAVError and struct errors alike on a bad packet
            msg = None
        # an unknown message id has no CRC we can check: believe it in step, never to resync on
        unknown = msg is not None and msg.get_type().startswith("UNKNOWN")
        if (
            msg is None
            or msg.get_type() == "BAD_DATA"
            or (unknown and not (in_step and _record_starts(data, at + 8 + length)))
        ):
            log.bad_records += 1
            in_step = False
            at = _resync(data, at + 1)
            continue
        in_step = True
        log.messages.append((stamp_us * 1e-6, msg))
        log.raw.append((stamp_us * 1e-6, bytes(packet)))
        at += 8 + length
    if not log.messages:
        raise TlogError(f"{path}: no MAVLink packets in it: is it a tlog?")
    return log


def _record_starts(data: bytes, at: int) -> bool:
    return at == len(data) or (at + 8 < len(data) and data[at + 8] in (STX_V1, STX_V2))


def _resync(data: bytes, start: int) -> int:
    """The next offset whose byte 8 on is a MAVLink start byte (a record may start there)."""
    for at in range(start, len(data) - 8):
        if data[at + 8] in (STX_V1, STX_V2):
            return at
    return len(data)


def record(
    connect: str,
    path: str,
    duration: float | None = None,
    say: Callable[[str], None] = print,
    every_s: float = 5.0,
) -> int:
    """Write every packet heard on ``connect`` to ``path`` until ``duration`` or Ctrl-C.

    A passive listener: it sends nothing, so it never stands in for a ground station that
    the vehicle's GCS-loss failsafe is watching. Returns the number of packets written."""
    try:
        conn = mavutil.mavlink_connection(connect, source_system=255, source_component=191)
    except OSError as exc:
        raise TlogError(f"cannot open {connect}: {exc.strerror or exc} (is another ground station on it?)") from None
    count = 0
    start = time.monotonic()
    next_report = start + every_s
    try:
        with open(path, "ab") as out:
            try:
                while duration is None or time.monotonic() - start < duration:
                    msg = conn.recv_match(blocking=True, timeout=0.2)
                    if msg is not None and msg.get_type() != "BAD_DATA":
                        out.write(tlog_record(msg.get_msgbuf()))
                        count += 1
                    if time.monotonic() >= next_report:
                        out.flush()
                        say(f"recorded {count} packets in {time.monotonic() - start:.0f} s")
                        next_report += every_s
            except KeyboardInterrupt:
                pass
    except OSError as exc:
        raise TlogError(f"cannot write {path}: {exc.strerror}") from None
    finally:
        conn.close()
    return count


def replay(log: Tlog, out: str, speed: float = 1.0, say: Callable[[str], None] = print, every_s: float = 5.0) -> int:
    """Send a tlog's packets, unchanged, to ``out`` (e.g. ``udpout:127.0.0.1:14550``), paced by their
    timestamps divided by ``speed`` (0: as fast as possible). Returns the number sent."""
    if not (speed >= 0 and math.isfinite(speed)):
        raise TlogError(f"--speed {speed}: a non-negative number (0 = as fast as possible)")
    try:
        conn = mavutil.mavlink_connection(out, source_system=255, source_component=191)
    except OSError as exc:
        raise TlogError(f"cannot open {out}: {exc.strerror or exc}") from None
    t_first = log.raw[0][0]
    start = time.monotonic()
    next_report = start + every_s
    sent = 0
    try:
        for stamp, packet in log.raw:
            if speed > 0:
                wait = start + (stamp - t_first) / speed - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
            conn.write(packet)
            sent += 1
            if time.monotonic() >= next_report:
                say(f"replayed {sent} of {len(log.raw)} packets ({stamp - t_first:.0f} s of the log)")
                next_report += every_s
    except KeyboardInterrupt:
        pass
    finally:
        conn.close()
    return sent


# ---- the report of a recorded flight -----------------------------------------------------------
def _vehicle_messages(messages: Iterable, kind: str) -> list:
    return [m for _, m in messages if m.get_type() == kind and m.get_srcComponent() == 1]


def _held(t_target: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """The last target at or before each time (the vehicle holds a setpoint until the next)."""
    idx = np.clip(np.searchsorted(t_target, t, side="right") - 1, 0, len(t_target) - 1)
    return values[idx]


def _euler_deg(q: np.ndarray) -> np.ndarray:
    from fc.model.frames import quats_to_euler

    return np.degrees(quats_to_euler(np.ascontiguousarray(q, dtype=float)))


def telemetry_series(messages: list) -> dict:
    """The vehicle's telemetry of a flight as arrays (vehicle seconds, degrees, metres): attitude
    and its targets, altitude and its targets, the rotor outputs (SERVO_OUTPUT_RAW as 0..1), and
    the mode changes and STATUSTEXT events, each stamped with the vehicle time of the telemetry
    just before it. ``flight_report`` judges these; ``groundstation.plots`` draws them."""
    att = _vehicle_messages(messages, "ATTITUDE")
    att_sp = _vehicle_messages(messages, "ATTITUDE_TARGET")
    pos = _vehicle_messages(messages, "LOCAL_POSITION_NED")
    pos_sp = _vehicle_messages(messages, "POSITION_TARGET_LOCAL_NED")
    servo = _vehicle_messages(messages, "SERVO_OUTPUT_RAW")
    events: list[tuple[float, str]] = []
    changes: list[tuple[float, str]] = []
    truth: list[tuple[float, float, float, float, float]] = []  # SIM_STATE: t, roll, pitch, yaw (deg), altitude
    vehicle_t = 0.0
    last = None
    for _, m in messages:
        if m.get_srcComponent() != 1:
            continue
        stamp = getattr(m, "time_boot_ms", None)
        if stamp is not None:
            vehicle_t = stamp * 1e-3
        if m.get_type() == "SIM_STATE":
            truth.append((vehicle_t, *np.degrees([m.roll, m.pitch, m.yaw]), m.alt - GPS_ORIGIN[2]))
        elif m.get_type() == "STATUSTEXT":
            if statustext_continues(m) and events:  # a long text's next 50 characters: one event
                events[-1] = (events[-1][0], events[-1][1] + m.text)
            else:
                events.append((round(vehicle_t, 3), m.text))
        elif is_vehicle_heartbeat(m):
            armed = is_armed(m)
            now = (mode_name(m), armed)
            if now != last:
                changes.append((round(vehicle_t, 3), f"{now[0]}{', armed' if armed else ''}"))
                last = now
    empty = np.zeros((0, 3))
    return {
        "t": np.array([m.time_boot_ms for m in att]) * 1e-3,
        "attitude": np.degrees(np.array([[m.roll, m.pitch, m.yaw] for m in att])) if att else empty,
        "t_target": np.array([m.time_boot_ms for m in att_sp]) * 1e-3,
        "attitude_target": _euler_deg(np.array([m.q for m in att_sp])) if att_sp else empty,
        "t_position": np.array([m.time_boot_ms for m in pos]) * 1e-3,
        "altitude": -np.array([m.z for m in pos]),
        "horizontal": np.array([[m.x, m.y] for m in pos]).reshape(-1, 2),
        "horizontal_target": np.array([[m.x, m.y] for m in pos_sp]).reshape(-1, 2),
        # which targets named a place (a vertical-only one says north and east 0, to be ignored)
        "horizontal_targeted": np.array([names_place(m.type_mask) for m in pos_sp], dtype=bool),
        "t_position_target": np.array([m.time_boot_ms for m in pos_sp]) * 1e-3,
        "altitude_target": -np.array([m.z for m in pos_sp]),
        "t_servo": np.array([m.time_usec for m in servo]) * 1e-6,
        "rotors": np.array([[m.servo1_raw, m.servo2_raw, m.servo3_raw, m.servo4_raw] for m in servo]) / 1000.0 - 1.0
        if servo
        else np.zeros((0, 4)),
        "modes": changes,
        "events": events,
        # the simulator's truth where fc sent it (SIM_STATE, sensing profiles): beside the estimate
        "t_truth": np.array([row[0] for row in truth]),
        "truth_attitude": np.array([row[1:4] for row in truth]) if truth else empty,
        "truth_altitude": np.array([row[4] for row in truth]),
    }


def flight_report(messages: list, window: tuple[float, float] | None = None, position: bool = False) -> dict:
    """Modes, events and tracking metrics of a flight, from the vehicle's own telemetry.

    The response is ATTITUDE and LOCAL_POSITION_NED; the reference is what the vehicle said it
    was tracking (ATTITUDE_TARGET, POSITION_TARGET_LOCAL_NED), held between reports. Times are
    vehicle seconds (``time_boot_ms``); ``window`` limits the metrics to ``[start, end]``; without
    it they cover the time the vehicle was armed (the whole log if it never was). With
    ``position`` (a scenario that gives north and east), those two channels are judged too."""
    series = telemetry_series(messages)
    params = {m.param_id: m.param_value for _, m in messages if m.get_type() == "PARAM_VALUE"}
    out: dict = {
        "messages": len(messages),
        "duration_s": round(messages[-1][0] - messages[0][0], 3) if messages else 0.0,
        "controller": _controller_name(params.get("FC_CTRL")),
        "rate_hz": params.get("FC_RATE_HZ"),
        "modes": series["modes"],
        "events": series["events"],
        "window_s": None,
        "channels": {},
    }
    t, t_sp = series["t"], series["t_target"]
    if len(t) < 2 or not len(t_sp):
        return out
    if window is None:
        window = _armed_window(messages, t)
    keep = (t >= window[0] - 1e-9) & (t <= window[1] + 1e-9)
    if keep.sum() < 2:
        return out
    out["window_s"] = [round(float(t[keep][0]), 3), round(float(t[keep][-1]), 3)]
    target, response = series["attitude_target"], series["attitude"]
    for i, name in enumerate(("roll", "pitch", "yaw")):
        if position and name != "yaw":  # the position loop's own tilt, not a reference the scenario gave
            continue
        y = response[keep, i]
        r = _held(t_sp, target[:, i], t[keep])
        if name == "yaw":
            y, r = np.degrees(np.unwrap(np.radians(y))), np.degrees(np.unwrap(np.radians(r)))
        out["channels"][name] = channel_metrics(t[keep], y, r, FIXED_BAND[name], angle=True)
    tp, t_psp = series["t_position"], series["t_position_target"]
    if len(tp) >= 2 and len(t_psp):
        keep_p = (tp >= window[0] - 1e-9) & (tp <= window[1] + 1e-9)
        if keep_p.sum() >= 2:
            h = series["altitude"][keep_p]
            r = _held(t_psp, series["altitude_target"], tp[keep_p])
            out["channels"]["altitude"] = channel_metrics(tp[keep_p], h, r, FIXED_BAND["altitude"])
            for i, name in enumerate(("north", "east") if position else ()):
                y = series["horizontal"][keep_p, i]
                r = _held(t_psp, series["horizontal_target"][:, i], tp[keep_p])
                out["channels"][name] = channel_metrics(tp[keep_p], y, r, FIXED_BAND[name])
    return out


def _controller_name(index: float | None) -> str | None:
    if index is None:
        return None
    from fc.process.params import CONTROLLER_BY_INDEX

    i = int(index)
    if i == len(CONTROLLER_BY_INDEX):  # fc --controller FILE: the law's own name is not in the log
        return f"a user's law (FC_CTRL {i})"
    return CONTROLLER_BY_INDEX[i] if 0 <= i < len(CONTROLLER_BY_INDEX) else None


def _armed_window(messages: list, t: np.ndarray) -> tuple[float, float]:
    """Vehicle time from the first to the last armed heartbeat's neighbouring ATTITUDE sample."""
    armed_at: list[float] = []
    last_t = None
    for _, m in messages:
        if m.get_type() == "ATTITUDE" and m.get_srcComponent() == 1:
            last_t = m.time_boot_ms * 1e-3
        elif is_vehicle_heartbeat(m) and is_armed(m) and last_t is not None:
            armed_at.append(last_t)
    if not armed_at:
        return float(t[0]), float(t[-1])
    return armed_at[0], armed_at[-1]


ANSWERS: dict[str, tuple[str, ...]] = {
    "COMMAND_LONG": ("COMMAND_ACK",),
    "COMMAND_INT": ("COMMAND_ACK",),
    "PARAM_REQUEST_LIST": ("PARAM_VALUE",),
    "PARAM_REQUEST_READ": ("PARAM_VALUE",),
    "PARAM_SET": ("PARAM_VALUE",),
    "MISSION_REQUEST_LIST": ("MISSION_COUNT",),
    "MISSION_COUNT": ("MISSION_ACK",),
    "MISSION_REQUEST_INT": ("MISSION_ACK", "MISSION_ITEM_INT"),
    "MISSION_REQUEST": ("MISSION_ACK", "MISSION_ITEM"),
    "MISSION_CLEAR_ALL": ("MISSION_ACK",),
    "TIMESYNC": ("TIMESYNC",),
    "FILE_TRANSFER_PROTOCOL": ("FILE_TRANSFER_PROTOCOL",),
}
"""A ground station's request -> the messages that answer it (MAVLink's microservices)."""
NO_ANSWER_IN_THE_PROTOCOL = frozenset({"REQUEST_DATA_STREAM"})
"""Requests MAVLink gives no reply to (ArduPilot's legacy stream rates): listed, not judged."""


@dataclass
class Request:
    kind: str  # "COMMAND_LONG 511", "PARAM_REQUEST_LIST", ...
    count: int = 0
    answered: int = 0
    answers: set[str] = field(default_factory=set)  # e.g. "COMMAND_ACK UNSUPPORTED"
    slowest_s: float = 0.0


def requests_answered(messages: list, vehicle: int = 1, within_s: float = 1.0) -> dict[str, Request]:
    """What ground stations asked the vehicle (system ``vehicle``) in a tlog, and whether each was
    answered within ``within_s``: a COMMAND_LONG by the COMMAND_ACK of its command, a parameter
    request by PARAM_VALUE, a mission request by MISSION_COUNT or MISSION_ACK, a TIMESYNC by the
    echo of its ts1."""
    out: dict[str, Request] = {}
    for i, (t, m) in enumerate(messages):
        kind = m.get_type()
        if m.get_srcSystem() == vehicle or kind not in ANSWERS.keys() | NO_ANSWER_IN_THE_PROTOCOL:
            continue
        if getattr(m, "target_system", vehicle) not in (0, vehicle) or (kind == "TIMESYNC" and m.tc1 != 0):
            continue
        name = f"{kind} {m.command}" if kind in ("COMMAND_LONG", "COMMAND_INT") else kind
        row = out.setdefault(name, Request(name))
        row.count += 1
        for t2, reply in messages[i + 1 :]:
            if t2 - t > within_s:
                break
            if reply.get_srcSystem() != vehicle or reply.get_type() not in ANSWERS.get(kind, ()):
                continue
            r = reply.get_type()
            if r == "COMMAND_ACK" and reply.command != m.command:
                continue
            if r == "TIMESYNC" and reply.ts1 != m.ts1:
                continue
            if kind == "PARAM_SET" and reply.param_id != m.param_id:
                continue
            row.answered += 1
            row.slowest_s = max(row.slowest_s, t2 - t)
            if r == "COMMAND_ACK":
                r += " " + mavlink.enums["MAV_RESULT"][reply.result].name.removeprefix("MAV_RESULT_")
            elif r == "MISSION_ACK":
                r += " " + mavlink.enums["MAV_MISSION_RESULT"][reply.type].name.removeprefix("MAV_MISSION_")
            row.answers.add(r)
            break
    return out
