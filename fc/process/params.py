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

CONTROLLER_BY_INDEX = ("proposed", "nonlinear1", "nonlinear2", "nonlinear3", "nonlinear2-derived")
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


def _gain(
    name: str, controller: str, gain: str, paper_default: float, doc: str, lo: float = 1e-6, hi: float = 1e6
) -> ParamSpec:
    default = gain_set("realtime", controller).get(gain, paper_default)
    return ParamSpec(name, default, lo, hi, doc, controller=controller, gain=gain)


def _calibrated(controller: str, name: str) -> float:
    from fc.control.calibration import calibrated

    return calibrated(controller, name)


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
    _gain("ATT_K1", "proposed", "k1", 4.0, "proposed attitude gain k1 (Eq. 16)"),
    _gain("ATT_K2", "proposed", "k2", 4.0, "proposed attitude gain k2 (Eq. 21)"),
    _gain("ALT_K3", "proposed", "k3", 4.0, "altitude gain k3 (Eq. 34), also Nonlinear3's"),
    _gain("ALT_K4", "proposed", "k4", 4.0, "altitude gain k4 (Eq. 34), also Nonlinear3's"),
    _gain("N1_Q_ATT", "nonlinear1", "q_att", _calibrated("nonlinear1", "q_att"), "Nonlinear1 attitude LQR weight"),
    _gain("N1_Q_ALT", "nonlinear1", "q_alt", _calibrated("nonlinear1", "q_alt"), "Nonlinear1 altitude LQR weight"),
    *(
        _gain(f"N2_C{i}", "nonlinear2", f"c{i}", d, f"Nonlinear2 backstepping gain c{i}")
        for i, d in enumerate((2.5, 2.5, 2.5, 2.5, 2.0, 2.0, 2.2, 0.5), start=1)
    ),
    _gain("N3_A1", "nonlinear3", "a1", 30.0, "Nonlinear3 attitude gain a1"),
    _gain("N3_A2", "nonlinear3", "a2", 30.0, "Nonlinear3 auxiliary-error gain a2"),
    _gain("N3_GAMMA", "nonlinear3", "gamma", _calibrated("nonlinear3", "gamma"), "Nonlinear3 auxiliary gain gamma"),
)
BY_NAME = {s.name: s for s in SPECS}
MAX_NAME = 16  # MAVLink param_id is 16 characters


def gain_parameters(controller: str) -> dict[str, str]:
    """``controller``'s gain name -> the parameter that holds it (k2 -> ATT_K2). Nonlinear2's
    derived variant shares Nonlinear2's; Nonlinear3 also takes ALT_K3/K4: it flies with the
    proposed altitude law."""
    base = "nonlinear2" if controller == "nonlinear2-derived" else controller
    out = {s.gain: s.name for s in SPECS if s.controller == base and s.gain}
    if controller == "nonlinear3":
        out.update(k3="ALT_K3", k4="ALT_K4")
    return out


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
