"""Bad datagrams for a flight controller's GCS port, seeded: what a fuzzer, a buggy client or an
attacker sends. Used by the fuzz test (tests/test_fuzz.py) and the flood benchmark
(bench/bench_flood.py); docs/reliability.md tabulates what fc did with each kind.

Every kind is bad input that must not move the vehicle: none is a well-formed command that a
vehicle should obey (no LAND, no valid takeoff, no valid mode change, no in-range parameter).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np
from pymavlink.dialects.v10 import common as mavlink1
from pymavlink.dialects.v20 import common as mavlink

from fc.process.params import SPECS

BAD_FLOATS = (math.nan, math.inf, -math.inf, 3.4e38, -3.4e38, 1e38, -1e38, 1e9, -1e9, 2.0**31, -(2.0**31))
"""Values no parameter, setpoint or command may take (each is NaN, infinite, or far out of range)."""

HANDLED = (
    "HEARTBEAT",
    "COMMAND_LONG",
    "COMMAND_INT",
    "SET_MODE",
    "SET_ATTITUDE_TARGET",
    "SET_POSITION_TARGET_LOCAL_NED",
    "SET_POSITION_TARGET_GLOBAL_INT",
    "MISSION_COUNT",
    "MISSION_ITEM_INT",
    "MISSION_ITEM",
    "MISSION_REQUEST_INT",
    "MISSION_SET_CURRENT",
    "PARAM_REQUEST_LIST",
    "PARAM_REQUEST_READ",
    "PARAM_SET",
    "TIMESYNC",
    "FILE_TRANSFER_PROTOCOL",
)
"""Every message fc handles from a ground station."""

COMMANDS_THAT_MOVE = frozenset(
    {mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, mavlink.MAV_CMD_DO_REPOSITION}
)
"""Never bad input, whatever their parameters (LAND and RTL take none; a go-to with NaN, MAVLink's
"unchanged", everywhere goes where the vehicle is): the random commands leave them out."""

INT_RANGES = {
    "uint8_t": (0, 2**8),
    "int8_t": (-(2**7), 2**7),
    "uint16_t": (0, 2**16),
    "int16_t": (-(2**15), 2**15),
    "uint32_t": (0, 2**32),
    "int32_t": (-(2**31), 2**31),
    "uint64_t": (0, 2**63),
    "int64_t": (-(2**63), 2**63 - 1),
}


class Fuzzer:
    """``datagram()`` -> (kind, bytes): one bad datagram, the kinds taken in turn."""

    def __init__(self, seed: int = 0, system: int = 255, component: int = 190) -> None:
        self.rng = np.random.default_rng(seed)
        self.v2 = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
        self.v1 = mavlink1.MAVLink(None, srcSystem=system, srcComponent=component)
        self.kinds: dict[str, Callable[[], bytes]] = {
            "random bytes": self._random_bytes,
            "truncated frame": self._truncated,
            "oversized datagram": self._oversized,
            "bad CRC": self._bad_crc,
            "MAVLink 1 frame, bad values": self._mavlink1,
            "unknown message id": self._unknown_id,
            "NaN/inf/huge in every field": self._bad_fields,
            "zero or non-unit quaternion": self._bad_quaternion,
            "out-of-fence setpoint or takeoff": self._out_of_fence,
            "PARAM_SET to a bad value": self._bad_param,
            "random COMMAND_LONG": self._random_command,
            "valid command, other system": self._other_system,
            "thrust NaN/inf/out of [0, 1]": self._bad_thrust,
            "a mode of the other dialect": self._crossed_mode,
            "position target: bad value, frame or place": self._bad_position_target,
            "mission message: bad count, item or place": self._bad_mission,
        }
        self._names = list(self.kinds)
        self._turn = 0

    def datagram(self) -> tuple[str, bytes]:
        kind = self._names[self._turn % len(self._names)]
        self._turn += 1
        return kind, self.kinds[kind]()

    def datagrams(self, n: int) -> Iterator[tuple[str, bytes]]:
        for _ in range(n):
            yield self.datagram()

    # ---- helpers -----------------------------------------------------------------------------
    def _bad(self) -> float:
        return BAD_FLOATS[self.rng.integers(len(BAD_FLOATS))]

    def _pack(self, msg, v1: bool = False) -> bytes:
        return msg.pack(self.v1 if v1 else self.v2)

    def _valid_frame(self) -> bytes:
        return self._pack(mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 0b111, [1.0, 0, 0, 0], 0, 0, 0, 0.5))

    def _random_message(self, name: str, dialect=mavlink):
        cls = dialect.mavlink_map[getattr(dialect, f"MAVLINK_MSG_ID_{name}")]
        values = []
        for field, ftype in zip(cls.fieldnames, cls.fieldtypes, strict=True):
            length = cls.array_lengths[cls.ordered_fieldnames.index(field)]
            if ftype == "char":
                values.append(bytes(self.rng.integers(32, 127, size=max(length, 1)).astype(np.uint8)))
            elif ftype in ("float", "double"):
                values.append([self._bad() for _ in range(length)] if length else self._bad())
            else:
                lo, hi = INT_RANGES[ftype]
                if field in ("target_system", "target_component"):  # mostly us, so the values reach a handler
                    values.append(int(self.rng.choice([0, 1, 1, 1, int(self.rng.integers(lo, hi))])))
                elif field == "command" and name in ("COMMAND_LONG", "COMMAND_INT"):
                    values.append(self._command_id())
                elif length:
                    values.append([int(v) for v in self.rng.integers(lo, hi, size=length)])
                else:
                    values.append(int(self.rng.integers(lo, hi)))
        return cls(*values)

    def _command_id(self) -> int:
        while True:
            command = int(self.rng.integers(0, 2**16))
            if command not in COMMANDS_THAT_MOVE:
                return command

    # ---- the kinds -----------------------------------------------------------------------------
    def _random_bytes(self) -> bytes:
        n = int(self.rng.integers(1, 300))
        data = bytearray(self.rng.integers(0, 256, size=n).astype(np.uint8).tobytes())
        if self.rng.random() < 0.5:
            data[0] = 0xFD if self.rng.random() < 0.5 else 0xFE  # looks like a frame start
        return bytes(data)

    def _truncated(self) -> bytes:
        frame = self._pack(self._random_message(HANDLED[self.rng.integers(len(HANDLED))]))
        return frame[: int(self.rng.integers(1, len(frame)))]

    def _oversized(self) -> bytes:
        junk = self.rng.integers(0, 256, size=int(self.rng.integers(300, 4000))).astype(np.uint8).tobytes()
        return self._valid_frame()[:-2] + junk if self.rng.random() < 0.5 else junk + b"\xfd" * 8

    def _bad_crc(self) -> bytes:
        frame = bytearray(self._pack(self._random_message(HANDLED[self.rng.integers(len(HANDLED))])))
        i = int(self.rng.integers(10, len(frame)))  # past the header: payload or checksum
        frame[i] ^= 1 << int(self.rng.integers(8))
        return bytes(frame)

    def _mavlink1(self) -> bytes:
        name = ("HEARTBEAT", "SET_MODE", "PARAM_SET", "COMMAND_LONG", "SET_ATTITUDE_TARGET")[self.rng.integers(5)]
        names = ("SET_POSITION_TARGET_LOCAL_NED", name)
        return self._pack(self._random_message(names[self.rng.integers(2)], mavlink1), v1=True)

    def _unknown_id(self) -> bytes:
        while True:
            msgid = int(self.rng.integers(0, 2**24))
            if msgid not in mavlink.mavlink_map:
                break
        n = int(self.rng.integers(0, 255))
        header = bytes([0xFD, n, 0, 0, 0, 255, 190, msgid & 0xFF, (msgid >> 8) & 0xFF, msgid >> 16])
        return header + self.rng.integers(0, 256, size=n + 2).astype(np.uint8).tobytes()

    def _bad_fields(self) -> bytes:
        return self._pack(self._random_message(HANDLED[self.rng.integers(len(HANDLED))]))

    def _bad_quaternion(self) -> bytes:
        norm = (0.0, 0.5, 0.99, 1.002, 1.5, 2.0, 1e6)[self.rng.integers(7)]
        q = self.rng.normal(size=4)
        q = q / np.linalg.norm(q) * norm
        mask = int(self.rng.choice([0, 0b111, 0b1000000]))
        return self._pack(
            mavlink.MAVLink_set_attitude_target_message(0, 1, 1, mask, [float(v) for v in q], 0, 0, 0, 0.5)
        )

    def _out_of_fence(self) -> bytes:
        if self.rng.random() < 0.5:
            altitude = float(self.rng.choice([-1.0, 1.0])) * 10.0 ** float(self.rng.uniform(0, 6))
            if 0.0 <= altitude <= 100.0:
                altitude += 100.5
            return self._pack(mavlink.MAVLink_command_long_message(1, 1, 22, 0, 0, 0, 0, 0, 0, 0, altitude))
        altitude = 100.0 + 10.0 ** float(self.rng.uniform(-2, 6)) if self.rng.random() < 0.5 else -0.5
        mask = 0b110111111011  # only z
        return self._pack(
            mavlink.MAVLink_set_position_target_local_ned_message(
                0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, mask, 0, 0, -altitude, 0, 0, 0, 0, 0, 0, 0, 0
            )
        )

    def _bad_param(self) -> bytes:
        spec = SPECS[self.rng.integers(len(SPECS))]
        choices = [self._bad(), spec.minimum - 1.0 - abs(spec.minimum), spec.maximum + 1.0 + abs(spec.maximum)]
        if spec.integer:
            choices.append(spec.minimum + 0.5)
        value = choices[self.rng.integers(len(choices))]
        return self._pack(
            mavlink.MAVLink_param_set_message(1, 1, spec.name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32)
        )

    def _random_command(self) -> bytes:
        params = [self._bad() for _ in range(7)]
        return self._pack(mavlink.MAVLink_command_long_message(1, 1, self._command_id(), 0, *params))

    def _bad_thrust(self) -> bytes:
        """A level attitude whose thrust field is NaN, infinite or outside [0, 1]."""
        thrust = (math.nan, math.inf, -math.inf, -0.01, -1.0, 1.01, 2.0, 1e9)[self.rng.integers(8)]
        return self._pack(mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 0b111, [1.0, 0, 0, 0], 0, 0, 0, thrust))

    def _crossed_mode(self) -> bytes:
        """PX4's mode numbers in ArduCopter's field, and the other way round, where they mean a mode
        this vehicle refuses: DO_SET_MODE with PX4's MANUAL (1), POSCTL (3), RATTITUDE (8), which
        are ArduCopter's ACRO, AUTO (refused: no mission uploaded) and nothing; SET_MODE with PX4's
        encoding and its reserved low bits set; PX4's main mode in the low bits. (PX4's OFFBOARD, 6,
        and STABILIZED, 7, are ArduCopter's RTL and CIRCLE, which fly.)"""
        main = int(self.rng.choice([1, 3, 8]))
        sub = int(self.rng.integers(0, 10))
        choices = (
            mavlink.MAVLink_command_long_message(1, 1, mavlink.MAV_CMD_DO_SET_MODE, 0, 1, main, sub, 0, 0, 0, 0),
            mavlink.MAVLink_set_mode_message(1, 1, (main << 16) | (sub << 24) | int(self.rng.integers(1, 2**16))),
            mavlink.MAVLink_set_mode_message(1, 1, main),
        )
        return self._pack(choices[self.rng.integers(len(choices))])

    def _bad_position_target(self) -> bytes:
        """A horizontal target no vehicle flies: NaN, infinite or huge positions, velocities and
        accelerations, a frame that is not local, or a place beyond FENCE_RADIUS (300 m)."""
        x, y, vx, vy, ax, ay = 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        frame, mask = mavlink.MAV_FRAME_LOCAL_NED, 0b110111111000  # x, y, z
        case = int(self.rng.integers(5))
        if case == 0:
            x, y = self._bad(), float(self.rng.uniform(-5, 5))
        elif case == 1:
            mask, vx, vy = 0b110111000111, self._bad(), 0.0  # velocity
        elif case == 2:
            mask, ax = 0b110000111111, self._bad()  # acceleration
        elif case == 3:
            frame, x = int(self.rng.choice([2, 4, 5, 6, 99])), 1.0  # MISSION, ENU, GLOBAL_INT..., none
        else:
            x = float(self.rng.choice([-1.0, 1.0])) * 10.0 ** float(self.rng.uniform(2.5, 6))  # beyond 300 m
        if self.rng.random() < 0.2:
            lat = int(self.rng.choice([-1, 1])) * int(self.rng.integers(900_000_001, 2**31 - 1))
            return self._pack(mavlink.MAVLink_set_position_target_global_int_message(
                0, 1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, 0b110111111000, lat, 85_455_940, 2.0,
                0, 0, 0, 0, 0, 0, 0, 0))  # fmt: skip
        return self._pack(mavlink.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, frame, mask, x, y, -2.0, vx, vy, 0, ax, ay, 0, 0, 0))  # fmt: skip

    def _bad_mission(self) -> bytes:
        """The mission protocol given what it must refuse: a count beyond any storage, items with
        no upload under way or with impossible places, a guided go-to (current = 2) to no place,
        a current item the mission does not have."""
        lat = int(self.rng.choice([-1, 1])) * int(self.rng.integers(900_000_001, 2**31 - 1))
        choices = (
            mavlink.MAVLink_mission_count_message(1, 1, int(self.rng.integers(10_000, 2**16)), 0),
            mavlink.MAVLink_mission_item_int_message(1, 1, 0, 6, 16, 2, 1, 0, 0, 0, 0, lat, 85_455_940, 2.0, 0),
            mavlink.MAVLink_mission_item_int_message(
                1, 1, 0, 6, 16, 2, 1, 0, 0, 0, 0, 473_977_420, 85_455_940, self._bad(), 0
            ),
            mavlink.MAVLink_mission_item_message(1, 1, 0, 6, 16, 2, 1, 0, 0, 0, 0, self._bad(), 8.5, 2.0, 0),
            mavlink.MAVLink_mission_set_current_message(1, 1, int(self.rng.integers(1, 2**16))),
            mavlink.MAVLink_mission_request_int_message(1, 1, int(self.rng.integers(1, 2**16)), 0),
        )
        return self._pack(choices[self.rng.integers(len(choices))])

    def _other_system(self) -> bytes:
        """Well-formed commands that would move the vehicle, addressed to another system."""
        other = int(self.rng.integers(2, 256))
        half = math.radians(45.0) / 2
        choices = (
            mavlink.MAVLink_set_attitude_target_message(
                0, other, 1, 0b111, [math.cos(half), math.sin(half), 0, 0], 0, 0, 0, 0.5
            ),
            mavlink.MAVLink_command_long_message(other, 1, mavlink.MAV_CMD_NAV_LAND, 0, 0, 0, 0, 0, 0, 0, 0),
            mavlink.MAVLink_command_long_message(other, 1, 400, 0, 0, 21196, 0, 0, 0, 0, 0),
            mavlink.MAVLink_param_set_message(other, 1, b"FENCE_ALT_MAX", 5.0, mavlink.MAV_PARAM_TYPE_REAL32),
            mavlink.MAVLink_set_mode_message(other, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 9),
        )
        return self._pack(choices[self.rng.integers(len(choices))])


def flood(address: tuple[str, int], rate_hz: float, seconds: float, seed: int = 0, pool: int = 20_000) -> int:
    """Send ``rate_hz * seconds`` bad datagrams (a pool of ``pool`` from ``Fuzzer(seed)``, cycled) to
    ``address`` at ``rate_hz``, in 1 ms bursts; returns how many were sent. A burst that is late
    (a busy host) goes at once, so the count is reached, at most ``2 * seconds`` after the start.
    Bounded in count and time, and meant for loopback: a benchmark's load, not an attack tool."""
    import socket
    import time

    datagrams = [data for _, data in Fuzzer(seed).datagrams(pool)]
    per_burst = max(1, round(rate_hz / 1000.0))
    total = round(rate_hz * seconds)
    sent = 0
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        start = time.monotonic()
        burst = 0
        while sent < total and (now := time.monotonic()) - start < 2.0 * seconds:
            due = start + burst * 1e-3
            if now < due:
                time.sleep(due - now)
            for _ in range(min(per_burst, total - sent)):
                try:  # noqa: SIM105 - contextlib.suppress costs more in this loop
                    sock.sendto(datagrams[sent % pool], address)
                except OSError:  # the receiver's queue is full or it went away: that datagram is lost
                    pass
                sent += 1
            burst += 1
    return sent
