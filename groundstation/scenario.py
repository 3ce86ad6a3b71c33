"""Scenario files (TOML, DESIGN.md "Scenario files") and the references they define.

A scenario names a duration, an initial altitude (the run starts there in hover, at rest) and up
to four channels: roll, pitch, yaw (degrees) and altitude (metres, relative to the initial
altitude). In place of roll and pitch it may give ``north`` and ``east`` (metres from where the
scenario starts): fc's position loop (``fc.navigation``) then makes the roll and pitch, and the
scenario flies through fc (``gcs fly``, ``gcs sim --profile``), not in the paper's loop. Each
channel has a shape with an analytic first and second derivative, so the desired body rates
and accelerations (``Omega_d``, ``dOmega_d``) are exact, never finite differences.

Shapes (every one also takes ``initial``, the value before it starts, default 0):
  step      final, start=0                       value jumps to ``final`` at ``start``
  ramp      final, rise, start=0                 reaches ``final`` ``rise`` s after ``start``, holds
  parabola  final, rise, start=0                 ``initial + (final - initial) ((t - start)/rise)^2``, holds
  sine      amplitude, frequency, offset=0       ``offset + amplitude sin(frequency t)``, rad/s
  points    points = [[t, value], ...]           piecewise linear, held after the last; a repeated
                                                  time is a jump
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fc.model.signals import setpoints_from_euler
from fc.process.inputs import read_toml

CHANNELS = {"roll": "deg", "pitch": "deg", "yaw": "deg", "altitude": "m"}
ANGLE_CHANNELS = ("roll", "pitch", "yaw")
POSITION_CHANNELS = {"north": "m", "east": "m"}
"""The horizontal channels, from the scenario's start point; flown by fc's position loop."""
MAX_DURATION_S = 600.0
"""Longest run a scenario may ask for: at 4 kHz a 600 s run records ~0.6 GB of trace."""

# shape -> (required keys, optional keys with defaults)
SHAPES: dict[str, tuple[tuple[str, ...], dict[str, float]]] = {
    "step": (("final",), {"start": 0.0, "initial": 0.0}),
    "ramp": (("final", "rise"), {"start": 0.0, "initial": 0.0}),
    "parabola": (("final", "rise"), {"start": 0.0, "initial": 0.0}),
    "sine": (("amplitude", "frequency"), {"offset": 0.0}),
    "points": (("points",), {}),
}
SCALARS = {"name", "description", "duration", "initial_altitude"}
TOP_LEVEL = {*SCALARS, *CHANNELS, *POSITION_CHANNELS}


class ScenarioError(ValueError):
    """A scenario file that cannot be flown; the message names the file, the key and what is expected."""


@dataclass(frozen=True)
class Channel:
    """One reference channel: a shape and its parameters, in the channel's user unit."""

    name: str
    shape: str
    params: dict[str, Any] = field(default_factory=dict)

    def evaluate(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Value, first and second time derivative at times ``t`` (user units: deg or m)."""
        p = self.params
        t = np.asarray(t, dtype=float)
        zero = np.zeros_like(t)
        if self.shape == "sine":
            a, w = p["amplitude"], p["frequency"]
            return p["offset"] + a * np.sin(w * t), a * w * np.cos(w * t), -a * w * w * np.sin(w * t)
        if self.shape == "points":
            return _piecewise_linear(np.asarray(p["points"], dtype=float), t)
        start, initial, final = p["start"], p["initial"], p["final"]
        span = final - initial
        if self.shape == "step":
            return np.where(t >= start, final, initial), zero, zero.copy()
        s = np.clip((t - start) / p["rise"], 0.0, 1.0)
        moving = (t > start) & (t < start + p["rise"])
        if self.shape == "ramp":
            return initial + span * s, np.where(moving, span / p["rise"], 0.0), zero
        # parabola
        rise2 = p["rise"] ** 2
        return (
            initial + span * s * s,
            np.where(moving, 2.0 * span * s / p["rise"], 0.0),
            np.where(moving, 2.0 * span / rise2, 0.0),
        )


def _piecewise_linear(points: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    times, values = points[:, 0], points[:, 1]
    # Segment i spans [times[i], times[i+1]); side="right" makes a repeated time a jump.
    i = np.searchsorted(times, t, side="right") - 1
    value = np.empty_like(t)
    slope = np.zeros_like(t)
    before = i < 0
    after = i >= len(times) - 1
    inside = ~before & ~after
    value[before] = values[0]
    value[after] = values[-1]
    j = i[inside]
    dt = times[j + 1] - times[j]
    slope[inside] = (values[j + 1] - values[j]) / dt
    value[inside] = values[j] + slope[inside] * (t[inside] - times[j])
    return value, slope, np.zeros_like(t)


@dataclass(frozen=True)
class Scenario:
    """A parsed scenario. Absent channels hold 0 (altitude: the initial altitude)."""

    name: str
    duration: float
    initial_altitude: float = 0.0
    channels: dict[str, Channel] = field(default_factory=dict)
    description: str = ""
    source: str = "<scenario>"

    def channel(self, name: str) -> Channel:
        return self.channels.get(name) or Channel(name, "step", {"final": 0.0, "start": 0.0, "initial": 0.0})

    @property
    def flies_position(self) -> bool:
        """Whether the scenario gives north or east: fc's position loop flies its roll and pitch."""
        return any(name in self.channels for name in POSITION_CHANNELS)

    def refuse_position(self, where: str) -> None:
        """A ScenarioError when the scenario gives north or east to a loop that has no position loop
        (``where``: what would have flown it)."""
        if self.flies_position:
            raise ScenarioError(
                f"{self.source}: [north] and [east] are flown by fc's position loop, which {where} does not"
                " have yet; fly the scenario with gcs sim --profile ideal (or realistic), or gcs fly"
            )

    def setpoint_before(self) -> tuple[np.ndarray, tuple[float, float]]:
        """What is held before the scenario starts: each channel's value before it moves (its
        shape's ``initial``), still; the setpoint (13, ``setpoints``' layout) and north and east."""
        before = np.array([-1e-9])
        value = {name: self.channel(name).evaluate(before)[0][0] for name in (*CHANNELS, *POSITION_CHANNELS)}
        eta = np.radians([[value[c] for c in ANGLE_CHANNELS]])
        still = np.zeros((1, 3))
        h = np.array([value["altitude"] + self.initial_altitude])
        row = setpoints_from_euler(eta, still, still, h, np.zeros(1), np.zeros(1))[0]
        return row, (float(value["north"]), float(value["east"]))

    def position_references(self, rate_hz: float) -> np.ndarray:
        """(n, 4): north and east (m, from the start point) and their rates (m/s) at the ticks."""
        t = self.times(rate_hz)
        (n, dn, _), (e, de, _) = (self.channel(name).evaluate(t) for name in POSITION_CHANNELS)
        return np.column_stack([n, e, dn, de])

    def times(self, rate_hz: float) -> np.ndarray:
        """Control tick times ``k / rate`` covering ``[0, duration)``."""
        return np.arange(round(self.duration * rate_hz)) / rate_hz

    def references(self, rate_hz: float) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Every channel's (value, derivative, second derivative) at the control ticks, user units;
        altitude is absolute (initial altitude added)."""
        t = self.times(rate_hz)
        out = {name: self.channel(name).evaluate(t) for name in CHANNELS}
        h, dh, ddh = out["altitude"]
        out["altitude"] = (h + self.initial_altitude, dh, ddh)
        return out

    def setpoints(self, rate_hz: float) -> np.ndarray:
        """The (n, 13) setpoints (``fc.model.signals`` layout) that the flight controller tracks."""
        refs = self.references(rate_hz)
        eta, deta, ddeta = (np.radians(np.column_stack([refs[c][k] for c in ANGLE_CHANNELS])) for k in range(3))
        h, dh, ddh = refs["altitude"]
        return setpoints_from_euler(eta, deta, ddeta, h, dh, ddh)


def load_scenario(path: str | Path) -> Scenario:
    """Read and check a scenario file; every problem is a ``ScenarioError`` naming the file."""
    path = Path(path)
    try:
        data = read_toml(path, "scenario")
    except ValueError as exc:
        raise ScenarioError(str(exc)) from None
    return parse_scenario(data, str(path), default_name=path.stem)


def parse_scenario(data: dict[str, Any], source: str = "<scenario>", default_name: str = "scenario") -> Scenario:
    def fail(msg: str) -> ScenarioError:
        return ScenarioError(f"{source}: {msg}")

    unknown = sorted(set(data) - TOP_LEVEL)
    if unknown:
        raise fail(
            f"unknown key '{unknown[0]}'; expected {', '.join(sorted(SCALARS))}"
            f" or a channel table [{'], ['.join([*CHANNELS, *POSITION_CHANNELS])}]"
        )
    if "duration" not in data:
        raise fail("missing key 'duration' (seconds)")
    duration = _number(data["duration"], "duration", fail)
    if not 0.0 < duration <= MAX_DURATION_S:
        raise fail(f"duration = {duration:g} must be positive and at most {MAX_DURATION_S:g} s")
    initial_altitude = _number(data.get("initial_altitude", 0.0), "initial_altitude", fail)
    name = data.get("name", default_name)
    if not isinstance(name, str) or not name:
        raise fail("name must be a non-empty string")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise fail("description must be a string")
    channels = {}
    for ch in (*CHANNELS, *POSITION_CHANNELS):
        if ch in data:
            channels[ch] = _parse_channel(ch, data[ch], fail)
    tilt = [ch for ch in ("roll", "pitch") if ch in channels]
    if tilt and any(ch in channels for ch in POSITION_CHANNELS):
        raise fail(
            f"[{tilt[0]}] beside [north] or [east]: the position loop makes the roll and pitch; a scenario"
            " gives either the tilt or the place"
        )
    return Scenario(name, duration, initial_altitude, channels, description, source)


def _number(value: Any, key: str, fail: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise fail(f"{key} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise fail(f"{key} must be finite, got {value!r}")
    return float(value)


def _parse_channel(name: str, table: Any, fail: Any) -> Channel:
    if not isinstance(table, dict):
        raise fail(f"'{name}' must be a table [{name}] with a shape, got {table!r}")
    if "shape" not in table:
        raise fail(f"[{name}] has no 'shape'; expected one of {', '.join(SHAPES)}")
    shape = table["shape"]
    if shape not in SHAPES:
        raise fail(f"[{name}] shape {shape!r} is not one of {', '.join(SHAPES)}")
    required, optional = SHAPES[shape]
    keys = set(table) - {"shape"}
    unknown = sorted(keys - set(required) - set(optional))
    if unknown:
        allowed = ", ".join([*required, *optional]) or "none"
        raise fail(f"[{name}] unknown key '{unknown[0]}' for shape '{shape}'; expected {allowed}")
    missing = [k for k in required if k not in table]
    if missing:
        raise fail(f"[{name}] shape '{shape}' needs '{missing[0]}'")
    if shape == "points":
        return Channel(name, shape, {"points": _parse_points(name, table["points"], fail)})
    params = {k: _number(table.get(k, optional.get(k)), f"[{name}] {k}", fail) for k in (*required, *optional)}
    if "rise" in params and not params["rise"] > 0.0:
        raise fail(f"[{name}] rise = {params['rise']:g} must be positive (seconds to reach 'final')")
    if "start" in params and params["start"] < 0.0:
        raise fail(f"[{name}] start = {params['start']:g} must not be negative")
    return Channel(name, shape, params)


def _parse_points(name: str, points: Any, fail: Any) -> tuple[tuple[float, float], ...]:
    if not isinstance(points, list) or not points:
        raise fail(f"[{name}] points must be a non-empty list of [t, value] pairs")
    out = []
    for i, pair in enumerate(points):
        if not isinstance(pair, list) or len(pair) != 2:
            raise fail(f"[{name}] points[{i}] must be a [t, value] pair, got {pair!r}")
        t = _number(pair[0], f"[{name}] points[{i}] time", fail)
        v = _number(pair[1], f"[{name}] points[{i}] value", fail)
        if t < 0.0:
            raise fail(f"[{name}] points[{i}] time {t:g} must not be negative")
        if out and t < out[-1][0]:
            raise fail(f"[{name}] points[{i}] time {t:g} comes before the previous point's {out[-1][0]:g}")
        out.append((t, v))
    return tuple(out)
