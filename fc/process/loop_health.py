"""How well the fixed-rate loop keeps time: achieved rate, period jitter, overruns, load."""

from __future__ import annotations

from collections import deque

import numpy as np


class LoopHealth:
    """A rolling window of tick start times and busy times (seconds, one clock)."""

    def __init__(self, rate_hz: float, window: int = 2000) -> None:
        self.period = 1.0 / rate_hz
        self.starts: deque[float] = deque(maxlen=window)
        self.busy: deque[float] = deque(maxlen=window)
        self.overruns = 0
        self.ticks = 0

    def record(self, start: float, busy: float, late: float) -> None:
        """A tick began at ``start``, ``late`` after its schedule, and took ``busy``."""
        self.starts.append(start)
        self.busy.append(busy)
        self.ticks += 1
        if late > self.period:
            self.overruns += 1

    def achieved_rate_hz(self) -> float:
        if len(self.starts) < 2:
            return 0.0
        return (len(self.starts) - 1) / (self.starts[-1] - self.starts[0])

    def jitter_p99_ms(self) -> float:
        """99th percentile of |period - nominal| (ms)."""
        if len(self.starts) < 3:
            return 0.0
        periods = np.diff(np.asarray(self.starts))
        return float(np.percentile(np.abs(periods - self.period), 99) * 1000.0)

    def load(self) -> float:
        """Busy fraction of the period (0..1+)."""
        if not self.busy:
            return 0.0
        return float(np.mean(self.busy) / self.period)
