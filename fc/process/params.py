"""The flight controller's parameters: names, defaults, limits, and the file they persist to.

Names follow PX4/ArduPilot habits (upper case, a prefix per subsystem). Controller gains
default to the ``realtime`` gain set (``fc/control/gain_sets.py``), which flies every controller at the
default loop rate with the realistic motor lag. Whether a value is acceptable can depend on
other values (a gain against the loop rate): ``ParamTable.set`` asks a validator, and a refused
value leaves the old one in place with the reason.

The file format is MAVProxy's and QGroundControl's plain parameter file: one ``NAME VALUE`` per
line, ``#`` comments.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from fc.control.envelope import CLIMB_RATE_MAX_MPS, FENCE_ALT_MAX_M, FENCE_ALT_MIN_M
from fc.control.gain_sets import gain_set
from fc.control.law_loader import builtin_names

CONTROLLER_BY_INDEX = builtin_names()
"""FC_CTRL's values: the built-in laws in the registry's order (a user's law is FC_CTRL = its length)."""
DEFAULT_RATE_HZ = 250.0
"""The real-time loop rate, one tick per IMU frame of the profiles: what a Python loop holds with
sub-millisecond jitter, and what the ``realtime`` gain set is shown to fly at with a 20 ms motor lag."""


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: float
    minimum: float
    maximum: float
    doc: str
    disarmed_only: bool = False
    integer: bool = False
    controller: str | None = None  # the controller this gain belongs to
    gain: str | None = None  # the gain's name in that controller's gains dataclass


def _gain_specs() -> tuple[ParamSpec, ...]:
    """Every built-in law's gains as parameters, in the registry's order (``fc.control.law_loader``):
    each named by its ``Gain.parameter``, its default the ``realtime`` gain set's value. A gain that
    two laws share (Nonlinear3 flies with the proposed law's ALT_K3/K4) is the first law's."""
    from fc.control.law_loader import builtin_names, load_law, parameter_names

    specs: dict[str, ParamSpec] = {}
    for controller in builtin_names():
        law = load_law(controller)
        realtime = gain_set("realtime", controller)
        for gain, name in parameter_names(law).items():
            if name not in specs:
                g = law.gains[gain]
                default = realtime.get(gain, g.default)
                specs[name] = ParamSpec(name, default, g.minimum, g.maximum, g.doc, controller=controller, gain=gain)
    return tuple(specs.values())


SPECS: tuple[ParamSpec, ...] = (
    ParamSpec(
        "FC_CTRL",
        0,
        0,
        len(CONTROLLER_BY_INDEX) - 1,
        "controller: 0 proposed, 1 nonlinear1, 2 nonlinear2, 3 nonlinear3, 4 nonlinear2-derived",
        disarmed_only=True,
        integer=True,
    ),
    ParamSpec("FC_RATE_HZ", DEFAULT_RATE_HZ, 50, 2000, "control loop rate (Hz)", disarmed_only=True),
    ParamSpec("FS_SP_TIMEOUT", 1.0, 0.1, 60, "setpoint stream silence (s) before ALT_HOLD"),
    ParamSpec("FS_SENS_TIMEOUT", 0.2, 0.05, 5.0, "sensor silence (s) before a CRITICAL warning and LAND, in real time"),
    ParamSpec("FS_GCS_TIMEOUT", 5.0, 0.5, 600, "ground-station heartbeat silence (s) before LAND, while armed"),
    ParamSpec("LAND_SPEED", 0.5, 0.1, 3.0, "descent speed in LAND (m/s)"),
    ParamSpec("TKOFF_SPEED", 1.0, 0.1, 5.0, "climb speed of a takeoff (m/s)"),
    ParamSpec("FENCE_ALT_MAX", FENCE_ALT_MAX_M, 1.0, 10000.0, "highest altitude setpoint or takeoff accepted (m)"),
    ParamSpec("FENCE_ALT_MIN", FENCE_ALT_MIN_M, -100.0, 9999.0, "lowest altitude setpoint accepted (m; ground 0)"),
    ParamSpec("ALT_VEL_MAX", CLIMB_RATE_MAX_MPS, 0.1, 20.0, "fastest climb or descent toward a far target (m/s)"),
    *_gain_specs(),
)
BY_NAME = {s.name: s for s in SPECS}
MAX_NAME = 16  # MAVLink param_id is 16 characters


def gain_parameters(controller: str) -> dict[str, str]:
    """``controller``'s gain name -> the parameter that holds it (k2 -> ATT_K2), as its law
    declares them (``fc.control.law_loader.parameter_names``)."""
    from fc.control.law_loader import load_law, parameter_names

    return parameter_names(load_law(controller))


def gains_for(values: dict[str, float], controller: str) -> dict[str, float]:
    """The gains-dataclass overrides of ``controller`` in a set of parameter values."""
    return {gain: values[name] for gain, name in gain_parameters(controller).items()}


class ParamTable:
    """Current values; ``set`` validates (range, armed state, the caller's checks) and persists."""

    def __init__(self, path: str | Path | None = None) -> None:
        self.values = {s.name: float(s.default) for s in SPECS}
        self.path = None  # set after loading, so that loading does not rewrite the file line by line
        if path and Path(path).exists():
            self.load(Path(path))
        self.path = Path(path) if path else None

    def names(self) -> list[str]:
        return [s.name for s in SPECS]

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def index(self, name: str) -> int:
        return self.names().index(name)

    def controller_name(self) -> str:
        return CONTROLLER_BY_INDEX[int(self.values["FC_CTRL"])]

    def gains_for(self, controller: str) -> dict[str, float]:
        return gains_for(self.values, controller)

    def set(
        self, name: str, value: float, armed: bool, validate: Callable[[dict[str, float]], str | None] | None = None
    ) -> str | None:
        """Set ``name`` to ``value``; returns None, or the reason it was refused (old value kept)."""
        spec = BY_NAME.get(name)
        if spec is None:
            return f"unknown parameter {name}"
        if not math.isfinite(value):
            return f"{name}: {value} is not a finite number"
        if spec.integer and value != int(value):
            return f"{name}: {value:g} must be a whole number"
        if not spec.minimum <= value <= spec.maximum:
            return f"{name}: {value:g} is outside [{spec.minimum:g}, {spec.maximum:g}]"
        if spec.disarmed_only and armed and value != self.values[name]:
            return f"{name} can only change while disarmed"
        candidate = dict(self.values)
        candidate[name] = float(value)
        if validate is not None:
            reason = validate(candidate)
            if reason:
                return reason
        self.values = candidate
        if self.path:
            self.save(self.path)
        return None

    def save(self, path: Path) -> None:
        lines = ["# quadsitl fc parameters (MAVProxy/QGC format: NAME VALUE)"]
        lines += [f"{name} {self.values[name]:.9g}" for name in self.names()]
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text("\n".join(lines) + "\n", encoding="utf-8")
        tmp.replace(path)

    def load(self, path: Path) -> None:
        """Read a parameter file; a bad line is an error naming the file and the line."""
        for number, raw in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            line = raw.split("#", 1)[0].strip()
            if not line:
                continue
            parts = line.replace(",", " ").split()
            if len(parts) != 2:
                raise ValueError(f"{path}:{number}: expected NAME VALUE, got '{raw.strip()}'")
            name, text = parts
            try:
                value = float(text)
            except ValueError:
                raise ValueError(f"{path}:{number}: {name} value '{text}' is not a number") from None
            reason = self.set(name, value, armed=False) if name in BY_NAME else f"unknown parameter {name}"
            if reason:
                raise ValueError(f"{path}:{number}: {reason}")
