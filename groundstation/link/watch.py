"""``gcs status --watch``: a live view of the vehicle in the terminal, refreshed at 10 Hz (rich).

Mode and arming, the mission's current item, attitude, position and altitude against the
targets the vehicle reports, the loop's rate and jitter, the link's health (messages per second,
the age of the last heartbeat, refused input) and the last STATUSTEXT lines. Ctrl-C leaves it
cleanly.
"""

from __future__ import annotations

import math
import signal
import threading
import time
from collections import deque

from pymavlink.dialects.v20 import common as mavlink

from fc.process.missions import NO_MISSION_TOTAL
from groundstation.link.client import Vehicle, is_armed, is_vehicle_heartbeat, mode_name, statustext_continues
from groundstation.link.mission import file_seq

REFRESH_HZ = 10.0
TEXT_LINES = 6
HORIZONTAL_IGNORED = mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
MISSION_STATES = {
    mavlink.MISSION_STATE_NOT_STARTED: "not started",
    mavlink.MISSION_STATE_ACTIVE: "flying",
    mavlink.MISSION_STATE_PAUSED: "paused",
    mavlink.MISSION_STATE_COMPLETE: "complete",
}


class Watch:
    """What the live view shows, updated message by message."""

    def __init__(self) -> None:
        self.values: dict[str, float] = {}
        self.counters: dict[str, int] = {}
        self.mode = "?"
        self.armed = False
        self.mission = ""  # "item 3 of 7, flying": MISSION_CURRENT, when there is a mission
        self.home_first = True  # the vehicle keeps home as its mission's item 0 (ArduPilot's heartbeat)
        self.heartbeat_at = -math.inf
        self.texts: deque[str] = deque(maxlen=TEXT_LINES)
        self.arrivals: deque[float] = deque()

    def take(self, m) -> None:
        now = time.monotonic()
        self.arrivals.append(now)
        kind = m.get_type()
        if kind == "HEARTBEAT" and is_vehicle_heartbeat(m):
            self.mode, self.armed, self.heartbeat_at = mode_name(m), is_armed(m), now
            self.home_first = m.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        elif kind == "ATTITUDE":
            for name in ("roll", "pitch", "yaw"):
                self.values[name] = math.degrees(getattr(m, name))
        elif kind == "ATTITUDE_TARGET":
            from fc.model.frames import quat_to_euler

            for name, value in zip(("roll_t", "pitch_t", "yaw_t"), quat_to_euler(list(m.q)), strict=True):
                self.values[name] = math.degrees(value)
        elif kind == "LOCAL_POSITION_NED":
            self.values["altitude"], self.values["climb"] = -m.z, -m.vz
            self.values["north"], self.values["east"] = m.x, m.y
        elif kind == "POSITION_TARGET_LOCAL_NED":
            self.values["altitude_t"] = -m.z
            if m.type_mask & HORIZONTAL_IGNORED:  # no place targeted: an attitude or altitude flight
                for key in ("north_t", "east_t"):
                    self.values.pop(key, None)
            else:
                self.values["north_t"], self.values["east_t"] = m.x, m.y
        elif kind == "MISSION_CURRENT":
            state = MISSION_STATES.get(getattr(m, "mission_state", 0))
            total = getattr(m, "total", 0)
            known = 0 < total < NO_MISSION_TOTAL
            item = file_seq(m.seq, self.home_first)  # as the vehicle's texts number it, on either link
            self.mission = f"item {item} of {total}" + (f", {state}" if state else "") if known else ""
        elif kind == "NAMED_VALUE_FLOAT":
            self.values[m.name] = m.value
        elif kind == "NAMED_VALUE_INT":
            self.counters[m.name] = m.value
        elif kind == "SYS_STATUS":
            self.values["load"] = m.load / 10.0
        elif kind == "STATUSTEXT":
            if statustext_continues(m) and self.texts:
                self.texts[-1] += m.text
            else:
                self.texts.append(m.text)

    def rate(self) -> float:
        now = time.monotonic()
        while self.arrivals and now - self.arrivals[0] > 1.0:
            self.arrivals.popleft()
        return float(len(self.arrivals))

    def render(self):
        from rich.console import Group
        from rich.panel import Panel
        from rich.table import Table

        v = self.values

        def f(key: str, spec: str = ".1f") -> str:
            return format(v[key], spec) if key in v else "-"

        state = Table.grid(padding=(0, 2))
        state.add_row("mode", f"[bold]{self.mode}[/bold]", "armed" if self.armed else "disarmed")
        if self.mission:
            state.add_row("mission", self.mission, "")
        flight = Table("", "vehicle", "target", title="flight", title_justify="left")
        for name, unit in (("roll", "deg"), ("pitch", "deg"), ("yaw", "deg")):
            flight.add_row(f"{name} ({unit})", f(name), f(f"{name}_t"))
        flight.add_row("north (m)", f("north", ".2f"), f("north_t", ".2f"))
        flight.add_row("east (m)", f("east", ".2f"), f("east_t", ".2f"))
        flight.add_row("altitude (m)", f("altitude", ".2f"), f("altitude_t", ".2f"))
        flight.add_row("climb (m/s)", f("climb", ".2f"), "")
        age = time.monotonic() - self.heartbeat_at
        link = Table.grid(padding=(0, 2))
        link.add_row("loop", f"{f('LOOP_HZ')} Hz", f"jitter p99 {f('JITTER_P99', '.2f')} ms", f"load {f('load')} %")
        link.add_row(
            "link", f"{self.rate():.0f} msg/s", f"heartbeat {age:.1f} s ago" if math.isfinite(age) else "no heartbeat"
        )
        refused = ", ".join(f"{k} {n:,}" for k, n in self.counters.items() if k.startswith("RJ_")) or "none"
        link.add_row("refused", refused)
        texts = "\n".join(self.texts) or "(none yet)"
        return Group(
            Panel(state, title="vehicle"), flight, Panel(link, title="health"), Panel(texts, title="STATUSTEXT")
        )


def watch(v: Vehicle, seconds: float | None = None) -> int:
    """Show the live view until Ctrl-C (or ``seconds``); exit status 0."""
    from rich.console import Console
    from rich.live import Live

    w = Watch()
    w.texts.extend(v.statustexts)  # what it said while we waited for it
    w.take(v.heartbeat)
    end = math.inf if seconds is None else time.monotonic() + seconds
    console = Console()
    # Ctrl-C sets a flag instead of raising: a KeyboardInterrupt raised while rich's refresh
    # thread writes to the terminal made the write fail ("reentrant call" on stdout, a
    # RuntimeError) and gcs exit 1 instead of 0, now and then
    stop = threading.Event()
    previous = signal.signal(signal.SIGINT, lambda *_: stop.set())
    try:
        with Live(w.render(), console=console, refresh_per_second=REFRESH_HZ, transient=False) as live:
            while time.monotonic() < end and not stop.is_set():
                tick_end = time.monotonic() + 1.0 / REFRESH_HZ
                while (left := tick_end - time.monotonic()) > 0 and not stop.is_set():
                    v.answer_timesync()
                    v.keepalive()
                    m = v.receive(left)
                    if m is not None:
                        w.take(m)
                live.update(w.render())
    finally:
        signal.signal(signal.SIGINT, previous)
    return 0
