"""The guard: a user's control law flies under a trusted built-in one, kept warm beside it.

What no peer has (ArduPilot's ``AC_CustomControl`` falls back on a pilot's RC switch only): every
tick both laws run, the trusted one first, so its memory follows the flight; the user's wrench
flies unless, this tick,

- its tick raised,
- it returned NaN or inf,
- it took longer than its time budget (``budget_s``, measured around the call), or
- the vehicle has been outside the envelope (tilt, body rate, altitude error) for ``hold_s``,

and then the trusted law's wrench of the same tick flies instead: the switch is within one tick.
The trip is latched (``GuardState``: why, when, how many) until ``rearm``, which restarts the
user's memory from zero. No I/O here: ``fc.process.autopilot`` says it in a CRITICAL STATUSTEXT.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from fc.control.controllers import LawController
from fc.kernels.jit import njit

ENVELOPE_OK, ENVELOPE_TILT, ENVELOPE_RATE, ENVELOPE_ALTITUDE = range(4)


@njit(inline=True)
def envelope_violation(
    x: np.ndarray, sp: np.ndarray, tilt_max_deg: float, rate_max_dps: float, altitude_error_max_m: float
) -> tuple[int, float]:
    """What of the envelope state ``x`` is outside of now (an ENVELOPE_* code) and by how much
    (deg, deg/s, m): the one check of fc's guard and of the batched engine's (``sitl.batch``).
    NaN is outside."""
    r33 = 1.0 - 2.0 * (x[7] * x[7] + x[8] * x[8])
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, r33))))
    if not tilt <= tilt_max_deg:
        return ENVELOPE_TILT, tilt
    rate = math.degrees(max(abs(x[10]), max(abs(x[11]), abs(x[12]))))
    if not rate <= rate_max_dps:
        return ENVELOPE_RATE, rate
    error = abs(-x[2] - sp[10])
    if not error <= altitude_error_max_m:
        return ENVELOPE_ALTITUDE, error
    return ENVELOPE_OK, 0.0


@dataclass(frozen=True)
class Envelope:
    """Where the user's law may fly: beyond any bound for ``hold_s`` seconds, the guard trips."""

    tilt_max_deg: float = 70.0
    rate_max_dps: float = 360.0
    altitude_error_max_m: float = 5.0
    hold_s: float = 0.05  # a few ticks: a spike of one sample does not trip, a tumble does at once

    def violation(self, state: np.ndarray, setpoint: np.ndarray) -> str | None:
        """What is outside the envelope now, or None."""
        code, value = envelope_violation(
            state, setpoint, self.tilt_max_deg, self.rate_max_dps, self.altitude_error_max_m
        )
        if code == ENVELOPE_TILT:
            return f"tilt {value:.0f} deg > {self.tilt_max_deg:g} deg"
        if code == ENVELOPE_RATE:
            return f"body rate {value:.0f} deg/s > {self.rate_max_dps:g} deg/s"
        if code == ENVELOPE_ALTITUDE:
            return f"altitude error {value:.1f} m > {self.altitude_error_max_m:g} m"
        return None


@dataclass
class GuardState:
    """The guard's memory across controller rebuilds (a parameter change rebuilds the controllers)."""

    tripped: bool = False
    reason: str | None = None
    at_s: float | None = None  # flight time (s since arming) of the trip
    trips: int = 0
    clock_s: float = 0.0  # flight time: seconds of ticks since arming
    pending: list[str] = field(default_factory=list)  # trips not yet announced


class GuardedController:
    """``user`` flies under ``trusted``; the Controller protocol of ``fc.control.controllers``."""

    def __init__(
        self,
        user: LawController,
        trusted: LawController,
        envelope: Envelope,
        budget_s: float,
        rate_hz: float,
        state: GuardState | None = None,
    ) -> None:
        self.user = user
        self.trusted = trusted
        self.envelope = envelope
        self.budget_s = budget_s
        self.dt = 1.0 / rate_hz
        self.state = state or GuardState()
        self.name = f"{user.name} (guarded by {trusted.name})"
        self._outside_s = 0.0
        self._warming = True  # FlightController's warm-up tick (then reset) must not trip

    def update(self, state: np.ndarray, setpoint: np.ndarray, rotor_speeds: np.ndarray) -> np.ndarray:
        if not self._warming:
            self.state.clock_s += self.dt
        fallback = self.trusted.update(state, setpoint, rotor_speeds)
        if self.state.tripped:
            return fallback
        outside = self.envelope.violation(state, setpoint)
        self._outside_s = self._outside_s + self.dt if outside else 0.0
        if outside and self._outside_s >= self.envelope.hold_s - 1e-12:
            return self._trip(f"left the envelope ({outside}) for {self._outside_s:.2f} s", fallback)
        start = time.perf_counter()
        try:
            wrench = self.user.update(state, setpoint, rotor_speeds)
        except Exception as exc:
            return self._trip(f"tick raised {type(exc).__name__}: {exc}", fallback)
        elapsed = time.perf_counter() - start
        if not np.all(np.isfinite(wrench)):
            values = ", ".join(f"{v:.3g}" for v in wrench)
            return self._trip(f"tick returned a non-finite wrench [{values}]", fallback)
        if elapsed > self.budget_s:
            budget = f"{self.budget_s * 1e3:.2f} ms"
            return self._trip(f"tick took {elapsed * 1e3:.2f} ms, over its {budget} budget", fallback)
        return wrench

    def _trip(self, why: str, fallback: np.ndarray) -> np.ndarray:
        if self._warming:
            return fallback
        s = self.state
        s.tripped, s.reason, s.at_s = True, why, s.clock_s
        s.trips += 1
        s.pending.append(f"guard: {self.user.name} {why}, {s.clock_s:.3f} s after arming; {self.trusted.name} flies")
        return fallback

    def rearm(self) -> None:
        """Hand the vehicle back to the user's law, its memory restarted from zero."""
        self.user.reset()
        self.state.tripped = False
        self.state.reason = None
        self._outside_s = 0.0

    def check_rate(self, rate_hz: float) -> None:
        self.user.check_rate(rate_hz)
        self.trusted.check_rate(rate_hz)

    @property
    def climb_time_constant(self) -> float:
        return max(self.user.climb_time_constant, self.trusted.climb_time_constant)

    def reset(self) -> None:
        """Both laws' memory restarts (at arming, and when a parameter change rebuilds the laws);
        a trip stays latched, and the flight clock is the autopilot's to restart at arming."""
        self.user.reset()
        self.trusted.reset()
        self._outside_s = 0.0
        self._warming = False
