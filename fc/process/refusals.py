"""Refused input, counted per reason and reported at a bounded rate. No I/O.

A flight controller on a network hears bad packets: a buggy client, a fuzzer, an attacker. Each
refusal must be visible to the operator, but echoing each one as a STATUSTEXT turns a flood of
bad packets into a flood of STATUSTEXT (an amplifier) and scrolls the console away. So every
refusal is counted under its reason; the first of a reason in a report period is said at once,
with its details, and the rest are summarised once per period ("ignored 4,982
SET_ATTITUDE_TARGET: |q| not unit, last 1 s"). The totals go out as telemetry (NAMED_VALUE_INT,
one per reason, named as in ``REASONS``; their sum as SYS_STATUS errors_count1).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

REPORT_PERIOD_S = 1.0
"""At most one STATUSTEXT and one console line per reason per period (vehicle time)."""

REASONS: dict[str, str] = {
    "RJ_FRAME": "malformed MAVLink datagrams (bad CRC, truncated, unknown id)",
    "RJ_SIGN": "MAVLink not signed with our key",
    "RJ_ATT_Q": "SET_ATTITUDE_TARGET: |q| not unit",
    "RJ_ATT_W": "SET_ATTITUDE_TARGET: body rates not finite or too large",
    "RJ_ATT_T": "SET_ATTITUDE_TARGET: thrust not within [0, 1]",
    "RJ_FENCE": "setpoints outside the fence (FENCE_ALT_*, FENCE_RADIUS)",
    "RJ_ALT": "SET_POSITION_TARGET_*: vertical values not finite or too large",
    "RJ_POS": "SET_POSITION_TARGET_* / go-to: horizontal target refused (no position, a bad value or frame)",
    "RJ_MODE": "setpoints outside GUIDED",
    "RJ_MISSION": "mission items or requests refused (a bad place, count or item number)",
    "RJ_TKOFF": "NAV_TAKEOFF refused",
    "RJ_CMD": "COMMAND_LONG refused",
    "RJ_PARAM": "PARAM_SET refused",
    "RJ_PLIST": "PARAM_REQUEST_LIST within 1 s of the last",
    "RJ_SENSOR": "plant samples not finite (truth, GPS), ignored",
    "RJ_ERROR": "messages that raised an error in fc (a bug: please report it)",
}
"""Reason -> what it counts. The reason is the NAMED_VALUE_INT name (at most 10 characters)."""


@dataclass
class _Reason:
    total: int = 0
    unreported: int = 0  # refusals since the last report
    reported_at: float = -math.inf


@dataclass
class Refusals:
    """Counts and rate-limited reports; ``say(text)`` is called for every report (STATUSTEXT and
    console line)."""

    say: Callable[[str], None]
    period_s: float = REPORT_PERIOD_S
    reasons: dict[str, _Reason] = field(default_factory=lambda: {name: _Reason() for name in REASONS})
    _pending: set[str] = field(default_factory=set)

    def refuse(self, reason: str, text: str, t: float, count: int = 1) -> None:
        """``count`` inputs refused for ``reason`` at vehicle time ``t``; ``text`` says why in detail."""
        r = self.reasons[reason]
        r.total += count
        if t - r.reported_at < self.period_s:
            r.unreported += count
            self._pending.add(reason)
        elif r.unreported:  # a stream of them: one summary, this one included
            r.unreported += count
            self._summarise(reason, t)
        else:
            r.reported_at = t
            self.say(text if count == 1 else f"{text} (x{count:,})")

    def flush(self, t: float) -> None:
        """Summarise the reasons whose report period has passed (call it every tick: cheap when idle)."""
        if not self._pending:
            return
        for reason in list(self._pending):
            if t - self.reasons[reason].reported_at >= self.period_s:
                self._summarise(reason, t)

    def _summarise(self, reason: str, t: float) -> None:
        r = self.reasons[reason]
        self.say(f"ignored {r.unreported:,} {REASONS[reason]}, last {t - r.reported_at:.0f} s")
        r.unreported = 0
        r.reported_at = t
        self._pending.discard(reason)

    def total(self, reason: str | None = None) -> int:
        if reason is not None:
            return self.reasons[reason].total
        return sum(r.total for r in self.reasons.values())

    def counters(self) -> dict[str, int]:
        """Every reason with a refusal so far, and its total."""
        return {name: r.total for name, r in self.reasons.items() if r.total}
