"""Tracking metrics per channel (PAPER_NOTES section 6). Angles in degrees, altitude in metres.

- ``settling_time``: time from the moment the reference first moves (from time 0 when the
  response starts farther from the first reference than the band or the fixed band) until the
  error stays inside the band for good. The band is 2 % of the change the channel is asked for (from the vehicle's
  start to the reference's final value, or the reference's range if larger). A channel asked to
  change by no more than a fixed band (``FIXED_BAND``), a reference that does not move included,
  is judged against that band from time 0, so 0 means it never left the band. ``None`` when it
  is still outside at the end.
- ``overshoot_pct``: how far past the final reference the response went, in % of the change
  (``None`` for a channel that is not asked to move).
- ``steady_state_error``: mean |e| over the last second.
- ``max_error``: max |e|.
- ``iae``: integral of |e| dt (trapezoid). The paper's "IAE = (1/N) integral e dt" mixes a
  sample count with an integral and has no absolute value; we report the integral and, as
  ``mae``, the mean absolute error (IAE / duration). Tables say which one they show.
- ``attitude``: the geodesic attitude error ``2 acos |q_e0|`` (deg), a fifth channel judged
  against zero; the Euler channels lose their meaning past pitch 90 deg, this one does not.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fc.model.frames import attitude_angle, quats_to_euler, wrap_angle

SETTLING_FRACTION = 0.02
FIXED_BAND = {"roll": 1.0, "pitch": 1.0, "yaw": 1.0, "altitude": 0.02, "attitude": 1.0, "north": 0.2, "east": 0.2}
"""Band (deg, m) for a channel whose reference does not move: 2 % of the paper's typical
45-60 deg attitude steps and of its 1 m altitude step; north and east: 2 % of a 10 m step (the
paper has none; docs/navigation.md's step)."""
STEADY_STATE_WINDOW_S = 1.0
_MOVE_EPS = 1e-9


@dataclass(frozen=True)
class Judging:
    """How a channel is judged, fixed by its reference and where the response starts: the band
    it must settle into, when the clock starts, and whether (and against what) overshoot counts.
    ``groundstation.metrics`` judges a stored trace with it; ``sitl.batch`` judges a flight as it
    runs, with the same numbers."""

    moving: bool  # asked to change by more than its fixed band
    band: float
    t_move: float
    overshoot: bool
    direction: float  # +1 or -1: the way the reference goes from the start
    final: float  # the reference's last value
    step: float  # |final - start|, what overshoot is a percentage of


def judging(t: np.ndarray, r: np.ndarray, y0: float, fixed_band: float, floor: float = 0.0) -> Judging:
    """The judging of a channel whose reference is ``r`` at times ``t`` and whose response starts at
    ``y0``; its band is at least ``floor`` (a campaign on fc's estimator: its error's,
    ``groundstation.campaign.bands``)."""
    change = max(abs(r[-1] - y0), float(r.max() - r.min()))
    # a change smaller than the fixed band is no command to judge at 2 % of itself: telemetry
    # noise about a held zero, or a hold that starts a few tenths of a degree off
    moving = change > fixed_band
    if moving:
        band = SETTLING_FRACTION * change
        moved = np.nonzero(np.abs(r - r[0]) > _MOVE_EPS)[0]
        # a response that starts within a band (the fixed one or 2 %) of its first reference starts
        # on it: a measured response (an estimate's noise, a hold's lean of a few tenths of a
        # degree) is never exactly on it, and the clock would otherwise start with the record,
        # counting the link's latency to the step, rather than with the command
        on_it = abs(r[0] - y0) <= max(band, fixed_band)
        t_move = t[moved[0]] if on_it and len(moved) else t[0]
    else:
        band = fixed_band
        t_move = t[0]
    step = abs(r[-1] - y0)
    return Judging(
        moving=bool(moving),
        band=float(max(band, floor)),
        t_move=float(t_move),
        overshoot=bool(moving and step > _MOVE_EPS),
        direction=math.copysign(1.0, r[-1] - y0),
        final=float(r[-1]),
        step=float(step),
    )


def channel_metrics(
    t: np.ndarray, y: np.ndarray, r: np.ndarray, fixed_band: float, angle: bool = False
) -> dict[str, float | None]:
    """Metrics of response ``y`` tracking reference ``r`` at times ``t`` (uniform or not)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    r = np.asarray(r, dtype=float)
    if len(t) < 2:
        raise ValueError("metrics need at least two samples")
    e = y - r
    if angle:
        e = np.degrees(wrap_angle(np.radians(e)))
    abs_e = np.abs(e)
    j = judging(t, r, float(y[0]), fixed_band)
    outside = np.nonzero(abs_e > j.band)[0]
    if len(outside) == 0:
        settling: float | None = 0.0
    elif outside[-1] == len(t) - 1:
        settling = None
    else:
        settling = max(0.0, float(t[outside[-1] + 1] - j.t_move))
    overshoot: float | None = None
    if j.overshoot:
        past = j.direction * (y - j.final)
        overshoot = max(0.0, float(past.max())) / j.step * 100.0
    last = t >= t[-1] - STEADY_STATE_WINDOW_S
    iae = float(np.trapezoid(abs_e, t)) if hasattr(np, "trapezoid") else float(np.trapz(abs_e, t))
    span = float(t[-1] - t[0])
    return {
        "settling_time": settling,
        "overshoot_pct": overshoot,
        "steady_state_error": float(abs_e[last].mean()),
        "max_error": float(abs_e.max()),
        "iae": iae,
        "mae": iae / span if span > 0 else 0.0,
    }


def response_channels(state: np.ndarray) -> dict[str, np.ndarray]:
    """Roll, pitch, yaw (deg, yaw unwrapped) and altitude (m) of an (n, 13) state trace."""
    euler = quats_to_euler(np.ascontiguousarray(state[:, 6:10]))
    return {
        "roll": np.degrees(euler[:, 0]),
        "pitch": np.degrees(euler[:, 1]),
        "yaw": np.degrees(np.unwrap(euler[:, 2])),
        "altitude": -state[:, 2],
    }


def attitude_error_deg(state: np.ndarray, setpoints: np.ndarray) -> np.ndarray:
    """Geodesic attitude error ``2 acos |q_e0|`` (deg) between each state and its setpoint.

    Unlike the Euler channels it means the same thing in every pose, past pitch 90 deg included."""
    return np.degrees(attitude_angle(state[:, 6:10], setpoints[:, 0:4]))  # q_e0 = <q_d, q>


def flight_metrics(
    t: np.ndarray, state: np.ndarray, references: dict[str, np.ndarray], setpoints: np.ndarray | None = None
) -> dict[str, dict]:
    """Metrics of every channel of a flight; ``references`` in deg and m, one value per sample.

    With ``setpoints``, an ``attitude`` channel (geodesic error against a zero reference) too."""
    response = response_channels(state)
    names = [*response, *(["attitude"] if setpoints is not None else [])]
    if len(t) < 2:
        return {name: {} for name in names}
    out = {
        name: channel_metrics(t, response[name], references[name][: len(t)], FIXED_BAND[name], angle=name != "altitude")
        for name in response
    }
    if setpoints is not None:
        error = attitude_error_deg(state, setpoints[: len(t)])
        out["attitude"] = channel_metrics(t, error, np.zeros_like(error), FIXED_BAND["attitude"])
    return out
