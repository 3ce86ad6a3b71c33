"""A MAVLink 2 endpoint on one UDP socket: pymavlink packs and parses, we decide who hears it.

Sends go to every known peer: the configured targets and anyone who has written to us (as
PX4 and ArduPilot SITL answer whoever talks to them). Malformed datagrams are counted and
dropped. With a tlog, every packet in and out is recorded in the standard format: an 8-byte
big-endian microsecond Unix timestamp, then the raw packet (mavlogdump.py reads it).
"""

from __future__ import annotations

import ipaddress
import os
import select
import socket
import struct
import time
from typing import BinaryIO

from pymavlink.dialects.v20 import common as mavlink

MAX_DATAGRAMS_PER_CALL = 64
SIGNING_EPOCH = 1420070400
"""MAVLink 2 signing timestamps count 10 us units since 2015-01-01 00:00 UTC."""
UNSIGNED_ALLOWED = frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS})
"""What a signed link still takes unsigned, as ArduPilot does: a radio's own status reports."""
MAX_ERRORS_PER_CALL = 1024
PEER_TIMEOUT_S = 10.0
"""A ground station that has written to us and then been silent this long is forgotten: sending to
a closed port makes the kernel queue an ICMP error on our socket for every datagram."""


LOCKSTEP_SPIN_S = 0.002
"""In lockstep the two processes take turns; spinning this long before sleeping in select cuts a
round trip from ~90 us (the wake-up) to ~10 us on the CI machine, at the cost of busy cores."""


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an address or a name) is this machine's loopback."""
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        pass
    try:
        return all(ipaddress.ip_address(info[4][0]).is_loopback for info in socket.getaddrinfo(host, None))
    except (OSError, ValueError):
        return False


def gcs_bind_address(listen: str | None, ground_stations: list[tuple[str, int]]) -> tuple[str, str | None]:
    """The address the GCS socket binds, and what to tell the user about it (None: nothing to say).

    Loopback unless the user names a remote ground station (which must be able to reach us) or
    ``listen``: anyone who can reach an open GCS port can fly the vehicle unless signing is on."""
    if listen is not None:
        if is_loopback(listen):
            return listen, None
        return listen, f"GCS link listens on {listen}: any host that reaches it can command the vehicle"
    remote = [f"{h}:{p}" for h, p in ground_stations if not is_loopback(h)]
    if not remote:
        return "127.0.0.1", None
    return "0.0.0.0", (
        f"GCS link listens on all interfaces (0.0.0.0) because a remote ground station is named"
        f" ({', '.join(remote)}): any host that reaches it can command the vehicle"
    )


def tlog_record(raw: bytes, unix_time: float | None = None) -> bytes:
    """One tlog record: the 8-byte big-endian Unix time in microseconds, then the raw packet."""
    return struct.pack(">Q", int((time.time() if unix_time is None else unix_time) * 1e6)) + raw


def enable_signing(mav: mavlink.MAVLink, key: bytes) -> None:
    """Sign everything ``mav`` packs with ``key``; take only messages signed with it (and
    UNSIGNED_ALLOWED). Our timestamps start at the wall clock, as a receiver expects."""
    signing = mav.signing
    signing.secret_key = key
    signing.sign_outgoing = True
    signing.link_id = 0
    signing.timestamp = int(max(time.time() - SIGNING_EPOCH, 0) * 100_000)
    signing.allow_unsigned_callback = lambda _mav, msg_id: msg_id in UNSIGNED_ALLOWED


def wait_readable(socks: list, timeout: float, spin: float = 0.0) -> list:
    """The sockets of ``socks`` with data, waiting up to ``timeout`` (spinning the first ``spin`` s)."""
    if spin > 0.0:
        end = time.perf_counter() + min(spin, timeout)
        while True:
            ready, _, _ = select.select(socks, [], [], 0)
            if ready:
                return ready
            os.sched_yield()  # a third process (a ground station) may want this core more than we do
            now = time.perf_counter()
            if now >= end:
                timeout -= spin
                break
    ready, _, _ = select.select(socks, [], [], max(timeout, 0.0))
    return ready


class UdpLink:
    def __init__(
        self,
        bind: tuple[str, int],
        targets: list[tuple[str, int]] | None = None,
        system: int = 1,
        component: int = 1,
        tlog: BinaryIO | None = None,
        learn_peers: bool = True,
        signing_key: bytes | None = None,
    ) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        self.sock.bind(bind)
        self.sock.setblocking(False)
        self.peers: list[tuple[str, int]] = list(targets or [])
        self.targets = set(self.peers)  # configured: never forgotten
        self.last_heard: dict[tuple[str, int], float] = {}
        self._next_forget = 0.0
        self.learn_peers = learn_peers
        self.mav = mavlink.MAVLink(None, srcSystem=system, srcComponent=component)
        self.mav.robust_parsing = True
        self.tlog = tlog
        self.bad_packets = 0
        self.received = 0  # datagrams with at least one good message
        self.datagrams = 0  # every datagram read
        self.unsigned_rejected = 0
        self.last_unsigned_from: tuple[str, int] | None = None
        if signing_key is not None:
            enable_signing(self.mav, signing_key)

    @property
    def port(self) -> int:
        return self.sock.getsockname()[1]

    def _log(self, raw: bytes) -> None:
        if self.tlog is not None:
            self.tlog.write(tlog_record(raw))

    def send(self, *messages) -> None:
        """Pack ``messages`` into one datagram and send it to every peer."""
        if messages:
            self.send_datagram(self.pack(*messages))

    def pack(self, *messages) -> bytes:
        """``messages`` packed (and signed, and logged to the tlog) as one datagram."""
        packets = [m.pack(self.mav) for m in messages]
        for p in packets:
            self._log(p)
        return b"".join(packets)

    def send_datagram(self, data: bytes) -> None:
        for peer in self.peers:
            try:  # noqa: SIM105 - contextlib.suppress costs more on this hot path
                self.sock.sendto(data, peer)
            except OSError:  # nobody listening there (ICMP refused), or the network is down
                pass

    def receive(self, max_datagrams: int = MAX_DATAGRAMS_PER_CALL) -> list:
        """The messages waiting (at most ``max_datagrams`` datagrams), as (message, address)."""
        out = []
        datagrams = errors = 0
        while datagrams < max_datagrams:
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except ConnectionRefusedError:  # an earlier send hit a closed port: not a datagram
                errors += 1
                if errors >= MAX_ERRORS_PER_CALL:
                    break
                continue
            datagrams += 1
            self.datagrams += 1
            try:
                messages = self.mav.parse_buffer(data) or []
            except Exception:  # pymavlink raises on some corrupt frames even when robust
                self.bad_packets += 1
                self._forget_partial_frame()
                continue
            if self.mav.buf_len():
                self.bad_packets += 1
                self._forget_partial_frame()
            good = False
            for m in messages:
                kind = m.get_type()
                if kind.startswith("UNKNOWN_"):  # an id outside our dialect: no CRC to check, so no meaning
                    self.bad_packets += 1
                    continue
                if kind == "BAD_DATA":
                    if "signature" in str(getattr(m, "reason", "")):
                        self.unsigned_rejected += 1
                        self.last_unsigned_from = addr
                    else:
                        self.bad_packets += 1
                    continue
                good = True
                self._log(m.get_msgbuf())
                out.append((m, addr))
            if good:
                self.received += 1
                self.last_heard[addr] = time.monotonic()
                if self.learn_peers and addr not in self.peers:
                    self.peers.append(addr)
        self._forget_silent_peers()
        return out

    def _forget_partial_frame(self) -> None:
        """A MAVLink frame cut short by the end of its datagram: over UDP the next datagram never
        continues it, and left in the parser it would swallow the start of a good one."""
        mav = self.mav
        mav.buf = bytearray()
        mav.buf_index = 0
        mav.expected_length = mavlink.HEADER_LEN_V1 + 2
        mav.have_prefix_error = False

    def _forget_silent_peers(self) -> None:
        now = time.monotonic()
        if now < self._next_forget:  # receive() is on the 250 Hz path: look a tenth of the timeout apart
            return
        self._next_forget = now + PEER_TIMEOUT_S / 10
        stale = [p for p in self.peers if p not in self.targets and now - self.last_heard.get(p, now) > PEER_TIMEOUT_S]
        for p in stale:
            self.peers.remove(p)
            self.last_heard.pop(p, None)

    def close(self) -> None:
        self.sock.close()
