"""Plant-link faults on demand: dropped, duplicated, reordered and delayed datagrams, seeded.

A real autopilot's sensor bus and a real SITL's UDP link lose and reorder frames; a pair that
only ever saw a perfect loopback link has never been tested. ``FaultyLink`` stands between the
plant and its ``UdpLink``: every datagram the plant sends, and every one it receives, may be
dropped (``drop``), sent twice (``duplicate``), held back until after the next one
(``reorder``), and is delivered ``delay_s`` late. The draws come from one seeded generator, so a
faulty run is repeatable.
"""

from __future__ import annotations

import heapq
import itertools
import time
from dataclasses import dataclass

import numpy as np

from fc.process.link import UdpLink


@dataclass(frozen=True)
class LinkFaults:
    drop: float = 0.0  # probability a datagram is lost (each way)
    duplicate: float = 0.0  # probability a sent datagram goes twice
    reorder: float = 0.0  # probability a sent datagram is held back behind the next one
    delay_s: float = 0.0  # every sent datagram arrives this late
    seed: int = 0

    @property
    def any(self) -> bool:
        return bool(self.drop or self.duplicate or self.reorder or self.delay_s)


class FaultyLink:
    """``UdpLink``'s send and receive, with ``faults``; ``pump()`` sends what has come due."""

    def __init__(self, link: UdpLink, faults: LinkFaults) -> None:
        self.link = link
        self.faults = faults
        self.rng = np.random.default_rng(faults.seed)
        self._queue: list[tuple[float, int, bytes]] = []  # (due, order, datagram)
        self._order = itertools.count()
        self._held: bytes | None = None  # a datagram waiting to go after the next one
        self.dropped = self.duplicated = self.reordered = 0

    @property
    def sock(self):
        return self.link.sock

    def send(self, *messages) -> None:
        data = self.link.pack(*messages)
        f = self.faults
        if f.drop and self.rng.random() < f.drop:
            self.dropped += 1
            return
        copies = 2 if f.duplicate and self.rng.random() < f.duplicate else 1
        self.duplicated += copies - 1
        if self._held is None and f.reorder and self.rng.random() < f.reorder:
            self._held = data
            self.reordered += 1
            return
        for _ in range(copies):
            self._enqueue(data)
        if self._held is not None:
            self._enqueue(self._held)
            self._held = None
        self.pump()

    def _enqueue(self, data: bytes) -> None:
        heapq.heappush(self._queue, (time.monotonic() + self.faults.delay_s, next(self._order), data))

    def pump(self) -> float | None:
        """Send every datagram now due; seconds until the next one (None: nothing queued)."""
        now = time.monotonic()
        while self._queue and self._queue[0][0] <= now:
            self.link.send_datagram(heapq.heappop(self._queue)[2])
        return self._queue[0][0] - now if self._queue else None

    def receive(self) -> list:
        out = self.link.receive()
        if not self.faults.drop:
            return out
        kept = []
        for item in out:
            if self.rng.random() < self.faults.drop:
                self.dropped += 1
            else:
                kept.append(item)
        return kept

    def close(self) -> None:
        self.link.close()
