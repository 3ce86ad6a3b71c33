"""Campaign files (DESIGN.md, "Campaign files"): read, checked before any flight, and listed
flight by flight.

Every problem is a ``CampaignError`` that names the file and the key: an unknown key, a
missing scenario or vehicle file, a controller that does not exist or cannot fly at the rate, and
an impossible distribution (a level times a relative half-width of 1 or more would draw a
non-positive mass, inertia or coefficient).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from fc.control.contract import ControlLaw
from fc.control.controllers import controller_names, make_controller
from fc.control.gain_sets import GAIN_SETS, gain_set
from fc.control.gains import GainError
from fc.control.law_loader import LawError, load_law, tick_seconds
from fc.estimation.estimator import EST_EKF, ESTIMATOR_NAMES
from fc.model.vehicle import VehicleParams
from fc.process.inputs import read_toml
from fc.process.params import TICK_BUDGET_MS
from fc.process.profiles import load_profile
from groundstation.scenario import Scenario, ScenarioError, load_scenario


class CampaignError(ValueError):
    """A campaign file that cannot be flown; the message names the file and the key."""


RELATIVE = {
    # key -> the VehicleParams fields it scales (each drawn on its own)
    "mass": ("m",),
    "inertia": ("Jx", "Jy", "Jz"),
    "thrust_coefficient": ("kf",),
    "torque_coefficient": ("kM",),
    "arm_length": ("l",),
    "drag": ("ktx", "kty", "ktz", "krx", "kry", "krz"),
}
ABSOLUTE = ("motor_time_constant_s", "delay_s")
UNCERTAINTY_KEYS = (*RELATIVE, *ABSOLUTE)
WIND_KEYS = ("mean_mps", "turbulence", "gust_mps")
TURBULENCE = ("dryden", "none")
TOP_LEVEL = {
    "name": str,
    "description": str,
    "scenarios": list,
    "controllers": list,
    "levels": list,
    "samples": int,
    "seed": int,
    "rate_hz": (int, float),
    "plant_rate_hz": (int, float),
    "vehicle": str,
    "profile": str,
    "profile_timing": bool,
    "gain_set": str,
    "estimator": str,
    "uncertainty": dict,
    "wind": dict,
}
PROFILES = ("ideal", "realistic", "realistic-nogps")
"""``ideal``: the controllers fly on the truth. The others: on fc's estimator, fed with the
profile's sensor noise and biases (``groundstation.campaign.engine.sensing``)."""


@dataclass(frozen=True)
class Wind:
    mean_mps: float = 0.0
    turbulence: str = "none"
    gust_mps: float = 0.0


@dataclass(frozen=True)
class Flight:
    """One flight of a campaign: its index, and the cell and sample it belongs to."""

    index: int
    scenario: int
    controller: str
    level: float
    level_index: int
    sample: int


@dataclass(frozen=True)
class Campaign:
    path: Path
    name: str
    scenario_paths: tuple[Path, ...]
    scenarios: tuple[Scenario, ...]
    controllers: tuple[str, ...]  # the laws' names, as flights.parquet's controller column has them
    levels: tuple[float, ...]
    samples: int
    seed: int
    rate_hz: float
    plant_rate_hz: float
    vehicle: VehicleParams
    profile: str
    uncertainty: dict[str, float]
    wind: Wind
    laws: tuple[ControlLaw, ...] = ()  # in the order of controllers (a file's law pickles as its text)
    gain_set: str = "paper"  # fc.control.gain_sets: the built-in laws' gains ("realtime": fc's own)
    base_motor_tau_s: float = 0.0  # profile_timing: the profile's motor lag, under every draw
    base_delay_s: float = 0.0  # profile_timing: the profile's actuator latency, under every draw
    estimator: str = "ekf"  # what a sensing profile flies on: fc's EST_TYPE ("ekf" or "mahony")

    @property
    def band_floor(self) -> dict[str, float]:
        """Each channel's smallest success band: 3x fc's estimator's error at hover (0 on the truth;
        groundstation.campaign.bands)."""
        from groundstation.campaign.bands import estimator_band_floor

        return estimator_band_floor(self.profile, self.estimator)

    def law(self, controller: str) -> ControlLaw:
        return self.laws[self.controllers.index(controller)]

    def gains(self, controller: str) -> dict[str, float]:
        """The gain set's values for a built-in law (a user's law flies its own defaults)."""
        law = self.law(controller)
        return gain_set(self.gain_set, law.name) if law.builtin else {}

    @property
    def flight_count(self) -> int:
        return len(self.scenarios) * len(self.controllers) * len(self.levels) * self.samples

    def flight(self, index: int) -> Flight:
        """Flight ``index``: samples vary fastest, then levels, controllers, scenarios."""
        if not 0 <= index < self.flight_count:
            raise CampaignError(f"{self.path}: flight {index} is not in 0..{self.flight_count - 1}")
        rest, sample = divmod(index, self.samples)
        rest, level_index = divmod(rest, len(self.levels))
        scenario, controller = divmod(rest, len(self.controllers))
        return Flight(index, scenario, self.controllers[controller], self.levels[level_index], level_index, sample)

    def fingerprint(self) -> str:
        """Changes with anything that changes a flight (not with the name or the file's place)."""
        doc = {
            "scenarios": [p.read_text(encoding="utf-8") for p in self.scenario_paths],
            "controllers": [
                law.name if law.file_text is None else hashlib.sha256(law.file_text.encode()).hexdigest()
                for law in self.laws
            ],
            "levels": self.levels,
            "samples": self.samples,
            "seed": self.seed,
            "rate_hz": self.rate_hz,
            "plant_rate_hz": self.plant_rate_hz,
            "vehicle": self.vehicle.to_dict(),
            "profile": self.profile,
            "uncertainty": self.uncertainty,
            "wind": [self.wind.mean_mps, self.wind.turbulence, self.wind.gust_mps],
        }
        # only when set, so that the campaigns written before these keys keep their fingerprints
        if self.gain_set != "paper":
            doc["gain_set"] = self.gain_set
        if self.base_motor_tau_s or self.base_delay_s:
            doc["profile_timing"] = [self.base_motor_tau_s, self.base_delay_s]
        if self.profile != "ideal":  # what it flies on, and the bands that estimator allows, change its rows
            doc["estimator"] = self.estimator
            floor = self.band_floor
            if not any(scenario.flies_position for scenario in self.scenarios):  # as before position scenarios
                floor = {name: value for name, value in floor.items() if name not in ("north", "east")}
            doc["band_floor"] = floor
        return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()[:16]


def refuse_position_without_fix(scenario: Scenario, profile: str, estimator: str) -> None:
    """A ScenarioError when ``scenario`` gives north or east to a profile and estimator that have no
    horizontal position: fc refuses its position modes there (no GPS, or the complementary filter,
    which estimates none)."""
    if not scenario.flies_position:
        return
    p = load_profile(profile)
    if p.truth_to_controller:
        return
    if p.gps_rate_hz <= 0:
        why = f"profile {p.name} has no GPS"
    elif ESTIMATOR_NAMES[estimator] != EST_EKF:
        why = f'the {estimator} estimator has no horizontal position (fly estimator = "ekf")'
    else:
        return
    raise ScenarioError(f"{scenario.source}: [north] and [east] need a horizontal position, and {why}")


def load_campaign(path: str | Path) -> Campaign:
    path = Path(path)
    try:
        data = read_toml(path, "campaign")
    except ValueError as exc:
        raise CampaignError(str(exc)) from None

    def fail(key: str, msg: str) -> CampaignError:
        return CampaignError(f"{path}: {key}: {msg}")

    for key, value in data.items():
        if key not in TOP_LEVEL:
            raise fail(key, f"unknown key; expected one of {', '.join(TOP_LEVEL)}")
        expected = TOP_LEVEL[key]
        if expected is bool:
            if not isinstance(value, bool):
                raise fail(key, f"expected true or false, got {type(value).__name__}")
        elif not isinstance(value, expected) or isinstance(value, bool):
            raise fail(key, f"expected {_type_name(expected)}, got {type(value).__name__}")
    for key in ("scenarios", "controllers", "levels", "samples", "seed"):
        if key not in data:
            raise fail(key, "missing")
    base = path.parent
    scenario_paths, scenarios = [], []
    for i, name in enumerate(data["scenarios"]):
        if not isinstance(name, str):
            raise fail(f"scenarios[{i}]", "expected a file name")
        sp = (base / name).resolve()
        try:
            scenarios.append(load_scenario(sp))
        except ScenarioError as exc:
            raise fail(f"scenarios[{i}]", str(exc)) from None
        scenario_paths.append(sp)
    if not scenarios:
        raise fail("scenarios", "no scenario")
    if not data["controllers"]:
        raise fail("controllers", "no controller")
    laws = []
    for i, c in enumerate(data["controllers"]):
        if not isinstance(c, str):
            raise fail(f"controllers[{i}]", f"{c!r}: expected a name ({', '.join(controller_names())}) or a .py file")
        try:
            laws.append(load_law(c, base))
        except LawError as exc:
            raise fail(f"controllers[{i}]", str(exc)) from None
    controllers = tuple(law.name for law in laws)
    if len(set(controllers)) != len(controllers):
        twice = next(c for c in controllers if controllers.count(c) > 1)
        raise fail("controllers", f"two controllers are named {twice!r}; give one a NAME of its own")
    levels = tuple(data["levels"])
    if not levels or not all(_finite(v) and v >= 0 for v in levels):
        raise fail("levels", "expected a list of numbers, 0 or more")
    samples = data["samples"]
    if samples < 1:
        raise fail("samples", f"{samples} must be at least 1")
    rate = float(data.get("rate_hz", 4000.0))
    plant_rate = float(data.get("plant_rate_hz", rate))
    for key, value in (("rate_hz", rate), ("plant_rate_hz", plant_rate)):
        if not (_finite(value) and value > 0):
            raise fail(key, f"{value} must be a positive number")
    ratio = plant_rate / rate
    if ratio < 1 or abs(ratio - round(ratio)) > 1e-9:
        raise fail("plant_rate_hz", f"{plant_rate:g} must be a whole multiple of rate_hz {rate:g}")
    vehicle = VehicleParams()
    if data.get("vehicle"):
        try:
            vehicle = VehicleParams.from_toml((base / data["vehicle"]).resolve())
        except (ValueError, OSError) as exc:
            raise fail("vehicle", str(exc)) from None
    profile = data.get("profile", "ideal")
    if profile not in PROFILES:
        raise fail(
            "profile",
            f"{profile!r}: choose one of {', '.join(PROFILES)}",
        )
    chosen_set = data.get("gain_set", "paper")
    if chosen_set not in GAIN_SETS:
        raise fail("gain_set", f"{chosen_set!r}: choose one of {', '.join(GAIN_SETS)}")
    estimator = data.get("estimator", "ekf")
    if estimator not in ESTIMATOR_NAMES:
        raise fail("estimator", f"{estimator!r}: choose one of {', '.join(ESTIMATOR_NAMES)} (fc's EST_TYPE)")
    if "estimator" in data and profile == "ideal":
        raise fail("estimator", 'the ideal profile flies on the truth, not an estimator; set profile = "realistic"')
    for i, scenario in enumerate(scenarios):
        try:
            refuse_position_without_fix(scenario, profile, estimator)
        except ScenarioError as exc:
            raise fail(f"scenarios[{i}]", str(exc)) from None
    base_tau = base_delay = 0.0
    if data.get("profile_timing", False):
        if profile == "ideal":
            raise fail("profile_timing", 'the ideal profile has no lag or latency to fly; set profile = "realistic"')
        timing = load_profile(profile)
        base_tau = timing.motor_tau
        base_delay = timing.actuator_latency_frames / timing.imu_rate_hz
    uncertainty = _table(data.get("uncertainty", {}), UNCERTAINTY_KEYS, "uncertainty", fail)
    top = max(levels)
    for key, width in uncertainty.items():
        if not (_finite(width) and width >= 0):
            raise fail(f"uncertainty.{key}", f"{width} must be a number, 0 or more")
        if key in RELATIVE and top * width >= 1.0:
            raise fail(
                f"uncertainty.{key}",
                f"impossible distribution: level {top:g} x half-width {width:g} = {top * width:g} >= 1"
                f" would draw a non-positive {key.replace('_', ' ')}",
            )
    wind_table = data.get("wind", {})
    unknown = sorted(set(wind_table) - set(WIND_KEYS))
    if unknown:
        raise fail(f"wind.{unknown[0]}", f"unknown key; expected one of {', '.join(WIND_KEYS)}")
    wind = Wind(
        mean_mps=float(wind_table.get("mean_mps", 0.0)),
        turbulence=wind_table.get("turbulence", "dryden" if wind_table.get("mean_mps") else "none"),
        gust_mps=float(wind_table.get("gust_mps", 0.0)),
    )
    for key in ("mean_mps", "gust_mps"):
        value = getattr(wind, key)
        if not (_finite(value) and value >= 0):
            raise fail(f"wind.{key}", f"{value} must be a number, 0 or more")
    if wind.turbulence not in TURBULENCE:
        raise fail("wind.turbulence", f"{wind.turbulence!r} is not one of {', '.join(TURBULENCE)}")
    campaign = Campaign(
        path=path,
        name=data.get("name", path.stem),
        scenario_paths=tuple(scenario_paths),
        scenarios=tuple(scenarios),
        controllers=controllers,
        levels=tuple(float(v) for v in levels),
        samples=samples,
        seed=data["seed"],
        rate_hz=rate,
        plant_rate_hz=plant_rate,
        vehicle=vehicle,
        profile=profile,
        uncertainty=uncertainty,
        wind=wind,
        laws=tuple(laws),
        gain_set=chosen_set,
        base_motor_tau_s=base_tau,
        base_delay_s=base_delay,
        estimator=estimator,
    )
    for law in laws:  # with the gains the flights will fly (the gain set's, for a built-in law)
        try:
            make_controller(law, vehicle, rate, **campaign.gains(law.name)).check_rate(rate)
        except LawError as exc:
            raise fail("controllers", str(exc)) from None
        except (GainError, ValueError) as exc:
            raise fail("rate_hz", f"{law.name}: {exc}") from None
        seconds = None if law.builtin else tick_seconds(law)
        if seconds is not None and seconds * 1e3 > TICK_BUDGET_MS:
            ticks = ticks_of(campaign, law)
            raise fail(
                "controllers",
                f"{law.name}: its tick takes {seconds * 1e3:.1f} ms at hover (timed when it loaded), more than fc's"
                f" GRD_BUDGET_MS ({TICK_BUDGET_MS:g} ms), so fc's guard would trip it; its"
                f" {ticks:,} ticks would take {ticks * seconds / 3600:.1f} h on one core. Make it faster first",
            )
    return campaign


def ticks_of(campaign: Campaign, law: ControlLaw) -> int:
    """How many ticks the campaign flies ``law`` for: every flight of it, every control period."""
    per_law = campaign.flight_count // len(campaign.controllers)
    seconds = sum(s.duration for s in campaign.scenarios) / max(len(campaign.scenarios), 1)
    return round(per_law * seconds * campaign.rate_hz)


def _table(table: dict[str, Any], keys: tuple[str, ...], name: str, fail) -> dict[str, float]:
    unknown = sorted(set(table) - set(keys))
    if unknown:
        raise fail(f"{name}.{unknown[0]}", f"unknown key; expected one of {', '.join(keys)}")
    out = {}
    for key, value in table.items():
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise fail(f"{name}.{key}", f"expected a number, got {type(value).__name__}")
        out[key] = float(value)
    return out


def _finite(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _type_name(expected) -> str:
    names = {str: "text", list: "a list", int: "a whole number", float: "a number", dict: "a table"}
    if isinstance(expected, tuple):
        return "a number"
    return names.get(expected, expected.__name__)
