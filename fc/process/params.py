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

from fc.control.contract import ControlLaw
from fc.control.envelope import CLIMB_RATE_MAX_MPS, FENCE_ALT_MAX_M, FENCE_ALT_MIN_M
from fc.control.gain_sets import gain_set
from fc.control.law_loader import builtin_names
from fc.model.battery import BatteryParams
from fc.navigation.position_control import PositionGains
from fc.process.compat_params import COMPATIBILITY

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
    fixed: bool = False  # ArduPilot's, for ground stations (fc.process.compat_params): never written


def _gain_specs() -> tuple[ParamSpec, ...]:
    """Every built-in law's gains as parameters, in the registry's order (``fc.control.law_loader``):
    each named by its ``Gain.parameter``, its default the ``realtime`` gain set's value. A gain that
    two laws share (Nonlinear3 flies with the proposed law's ALT_K3/K4) is the first law's."""
    from fc.control.law_loader import load_law, parameter_names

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


_POSITION = PositionGains()  # the position loop's defaults are its own (PX4's)

SPECS: tuple[ParamSpec, ...] = (
    ParamSpec(
        "FC_CTRL",
        0,
        0,
        len(CONTROLLER_BY_INDEX) - 1,
        "controller: "
        + ", ".join(f"{i} {name}" for i, name in enumerate(CONTROLLER_BY_INDEX))
        + " (in flight only while the guard's envelope holds)",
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
    ParamSpec(
        "FENCE_ACTION",
        1,
        0,
        2,
        "a fence breached: 0 report only, 1 RTL (LAND without a position: ArduPilot's RTL-or-LAND), 2 LAND",
        integer=True,
    ),
    ParamSpec(
        "GUID_OPTIONS",
        0,
        0,
        255,
        "as ArduCopter's: bit 3 (8) reads SET_ATTITUDE_TARGET thrust as thrust, not a climb rate"
        " (the GCS link's ArduCopter dialect; other bits do nothing here)",
        integer=True,
    ),
    ParamSpec(
        "BATT_CAPACITY", BatteryParams.capacity_mah, 1.0, 100000.0, "the pack's capacity (mAh), for BATT_LOW_MAH"
    ),
    ParamSpec("BATT_LOW_VOLT", 10.5, 0.0, 100.0, "low-battery failsafe: below this voltage (V; 0: off)"),
    ParamSpec("BATT_LOW_MAH", 0.0, 0.0, 100000.0, "low-battery failsafe: below this capacity left (mAh; 0: off)"),
    ParamSpec("BATT_LOW_TIMER", 10.0, 0.0, 120.0, "low-battery failsafe: how long below a threshold first (s)"),
    ParamSpec("BATT_FS_LOW_ACT", 1, 0, 2, "low-battery failsafe action: 0 warn only, 1 LAND, 2 RTL", integer=True),
    ParamSpec("MIS_TAKEOFF_ALT", 2.5, 0.5, 100.0, "PX4's: takeoff altitude when a takeoff names none (m)"),
    # the position loop (fc.navigation.position_control), PX4's names and defaults
    ParamSpec("MPC_XY_P", _POSITION.xy_p, 0.0, 2.0, "position loop: position gain (1/s)"),
    ParamSpec("MPC_XY_VEL_P_ACC", _POSITION.vel_p, 1.2, 5.0, "position loop: velocity P gain (1/s)"),
    ParamSpec("MPC_XY_VEL_I_ACC", _POSITION.vel_i, 0.0, 60.0, "position loop: velocity I gain (1/s^2)"),
    ParamSpec("MPC_XY_VEL_D_ACC", _POSITION.vel_d, 0.1, 2.0, "position loop: velocity D gain"),
    ParamSpec("MPC_XY_VEL_MAX", _POSITION.vel_max, 0.0, 20.0, "position loop: fastest horizontal speed (m/s)"),
    ParamSpec(
        "MPC_ACC_HOR",
        _POSITION.acc_max,
        2.0,
        15.0,
        "position loop: horizontal acceleration of a hold or a target (m/s^2)",
    ),
    ParamSpec("MPC_TILTMAX_AIR", _POSITION.tilt_max_deg, 20.0, 89.0, "position loop: largest tilt it asks for (deg)"),
    ParamSpec(
        "POS_FF_JERK", _POSITION.jerk_max, 1.0, 1000.0, "position loop: fastest change of its fed-forward accel (m/s^3)"
    ),
    # the navigator (fc.navigation.navigator), ArduCopter's names, units and defaults
    ParamSpec("WPNAV_SPEED", 1000.0, 20.0, 2000.0, "go-to, mission and RTL horizontal speed (cm/s)"),
    ParamSpec("WPNAV_ACCEL", 250.0, 50.0, 500.0, "go-to, mission and RTL horizontal acceleration (cm/s^2)"),
    ParamSpec("WPNAV_RADIUS", 200.0, 5.0, 1000.0, "a mission waypoint is reached within this (cm)"),
    ParamSpec(
        "WP_YAW_BEHAVIOR",
        2,
        0,
        3,
        "heading on the way to a place: 0 kept, 1 face the next waypoint, 2 the same except in RTL,"
        " 3 face the direction of travel (the ArduCopter link's; PX4's keeps it)",
        integer=True,
    ),
    ParamSpec("RTL_ALT", 1500.0, 200.0, 8000.0, "RTL climbs to this altitude first, unless higher (cm)"),
    ParamSpec(
        "RALLY_INCL_HOME",
        1.0,
        0.0,
        1.0,
        "RTL returns home when nearer than every rally point (0: a rally point)",
        integer=True,
    ),
    ParamSpec(
        "RALLY_LIMIT_KM",
        0.3,
        0.0,
        10.0,
        "RTL returns home when every rally point is farther than this from the vehicle (km; 0: no limit)",
    ),
    ParamSpec("GUID_TIMEOUT", 3.0, 0.1, 5.0, "GUIDED: a velocity or acceleration target older than this stops (s)"),
    ParamSpec("FENCE_RADIUS", 300.0, 30.0, 10000.0, "circular fence about home: targets beyond it are refused (m)"),
    ParamSpec(
        "FENCE_MARGIN", 2.0, 0.0, 100.0, "a horizontal breach is over once the vehicle is this far back inside (m)"
    ),
    # the simulator's air (sitl.wind), ArduPilot SITL's names: fc sends them to the plant
    ParamSpec("SIM_WIND_SPD", 0.0, 0.0, 50.0, "simulated wind speed (m/s), settable in flight"),
    ParamSpec("SIM_WIND_DIR", 180.0, 0.0, 360.0, "simulated wind: where it blows from (deg, clockwise from north)"),
    ParamSpec("SIM_WIND_TURB", 0.0, 0.0, 10.0, "simulated wind: turbulence, standard deviation per axis (m/s)"),
    ParamSpec(
        "FS_GCS_ENABLE",
        5,
        0,
        5,
        "GCS heartbeat failsafe: 0 off, 1 RTL (LAND without a position), 5 LAND (ArduCopter's numbers)",
        integer=True,
    ),
    ParamSpec(
        "EST_TYPE",
        1,
        0,
        1,
        "estimator of the sensing profiles: 0 complementary filter (Mahony), 1 error-state EKF (fc.estimation)",
        disarmed_only=True,
        integer=True,
    ),
    *_gain_specs(),
    *(ParamSpec(name, value, value, value, doc, fixed=True) for name, (value, doc) in COMPATIBILITY.items()),
)
BY_NAME = {s.name: s for s in SPECS}
MAX_NAME = 16  # MAVLink param_id is 16 characters
REARM_PARAMETER = "GRD_REARM"
TICK_BUDGET_MS = 2.0
"""GRD_BUDGET_MS's default: a user's law's tick that takes longer trips fc's guard (a campaign
refuses such a law before it flies: ``groundstation.campaign.spec``)."""
PLANT_PARAMETERS = ("SIM_WIND_SPD", "SIM_WIND_DIR", "SIM_WIND_TURB")
"""The parameters that are the plant's, not fc's: fc sends them on the plant link (``sitl.wind``)."""


def user_law_specs(law: ControlLaw) -> tuple[ParamSpec, ...]:
    """The parameters a user's law adds to fc (``fc --controller FILE``): FC_CTRL's one more value,
    the law's gains (``U_<GAIN>`` unless it names them), and the guard's (``fc.control.guard``)."""
    from fc.control.guard import Envelope
    from fc.control.law_loader import parameter_names

    envelope = Envelope()  # the envelope's defaults are the guard's (fc.control.guard)
    n = len(CONTROLLER_BY_INDEX)
    fallbacks = ", ".join(f"{i} {name}" for i, name in enumerate(CONTROLLER_BY_INDEX))
    ctrl = BY_NAME["FC_CTRL"]
    specs = [
        ParamSpec(
            "FC_CTRL",
            n,
            0,
            n,
            f"{ctrl.doc}, {n} {law.name} (yours, guarded); in flight only while the guard's envelope holds",
            integer=True,
        ),
        ParamSpec("GRD_FALLBACK", 0, 0, n - 1, f"the trusted law under yours: {fallbacks}", integer=True),
        ParamSpec("GRD_TILT_MAX", envelope.tilt_max_deg, 5.0, 180.0, "guard envelope: largest tilt (deg)"),
        ParamSpec("GRD_RATE_MAX", envelope.rate_max_dps, 10.0, 5000.0, "guard envelope: largest body rate (deg/s)"),
        ParamSpec(
            "GRD_ALT_ERR", envelope.altitude_error_max_m, 0.1, 1000.0, "guard envelope: largest altitude error (m)"
        ),
        ParamSpec("GRD_ENV_TIME", envelope.hold_s, 0.0, 10.0, "guard: time outside the envelope before it trips (s)"),
        ParamSpec(
            "GRD_BUDGET_MS", TICK_BUDGET_MS, 0.01, 1000.0, "guard: the longest your law's tick may take (ms, wall time)"
        ),
        ParamSpec(
            REARM_PARAMETER, 0, 0, 1, "write 1: your law flies again after a trip (memory restarted)", integer=True
        ),
    ]
    for gain, name in parameter_names(law).items():
        g = law.gains[gain]
        if name in BY_NAME:
            from fc.control.law_loader import LawError

            raise LawError(f"{law.source}: gain '{gain}' would be fc's parameter {name}, which fc has already")
        doc = f"{law.name}: {g.doc or gain}" + (f" ({g.unit})" if g.unit else "")
        specs.append(ParamSpec(name, g.default, g.minimum, g.maximum, doc, controller=law.name, gain=gain))
    return tuple(specs)


USER_PREFIXES = ("U_", "GRD_")


def gain_parameters(controller: str | ControlLaw) -> dict[str, str]:
    """``controller``'s gain name -> the parameter that holds it (k2 -> ATT_K2), as its law
    declares them (``fc.control.law_loader.parameter_names``)."""
    from fc.control.law_loader import load_law, parameter_names

    return parameter_names(load_law(controller))


def gains_for(values: dict[str, float], controller: str | ControlLaw) -> dict[str, float]:
    """The gains-dataclass overrides of ``controller`` in a set of parameter values."""
    return {gain: values[name] for gain, name in gain_parameters(controller).items()}


class ParamTable:
    """Current values; ``set`` validates (range, armed state, the caller's checks) and persists.

    With ``law`` (a user's, ``fc --controller FILE``), its parameters too (``user_law_specs``)."""

    def __init__(self, path: str | Path | None = None, law: ControlLaw | None = None) -> None:
        self.law = law
        extra = user_law_specs(law) if law is not None else ()
        by_name = {s.name: s for s in SPECS}
        by_name.update({s.name: s for s in extra})
        self.specs = tuple(by_name.values())
        self.by_name = by_name
        self.values = {s.name: float(s.default) for s in self.specs}
        self.path = None  # set after loading, so that loading does not rewrite the file line by line
        if path and Path(path).exists():
            self.load(Path(path))
        self.path = Path(path) if path else None

    def names(self) -> list[str]:
        return [s.name for s in self.specs]

    def __getitem__(self, name: str) -> float:
        return self.values[name]

    def index(self, name: str) -> int:
        return self.names().index(name)

    def controller(self) -> str | ControlLaw:
        """The law FC_CTRL selects: a built-in's name, or the user's law."""
        index = int(self.values["FC_CTRL"])
        return CONTROLLER_BY_INDEX[index] if index < len(CONTROLLER_BY_INDEX) else self.law

    def controller_name(self) -> str:
        c = self.controller()
        return c if isinstance(c, str) else c.name

    def gains_for(self, controller: str | ControlLaw) -> dict[str, float]:
        return gains_for(self.values, controller)

    def set(
        self, name: str, value: float, armed: bool, validate: Callable[[dict[str, float]], str | None] | None = None
    ) -> str | None:
        """Set ``name`` to ``value``; returns None, or the reason it was refused (old value kept)."""
        spec = self.by_name.get(name)
        if spec is None:
            return f"unknown parameter {name}"
        if not math.isfinite(value):
            return f"{name}: {value} is not a finite number"
        if spec.fixed and value != spec.default:
            return f"{name} is fixed at {spec.default:g} ({spec.doc}): ArduPilot's, for ground stations"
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
            if name not in self.by_name and name.startswith(USER_PREFIXES):
                continue  # a user's law's (or its guard's), saved by an fc that flew one: not this one's
            reason = self.set(name, value, armed=False) if name in self.by_name else f"unknown parameter {name}"
            if reason:
                raise ValueError(f"{path}:{number}: {reason}")
