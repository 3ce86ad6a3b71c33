"""One batch of flights: a scenario and a controller, many truths and airs, through ``sitl.batch``.

Everything the kernel needs that is the same for the whole batch (setpoints, references, the
judging of each channel, the controller's gains and the nominal model) comes from the same
places ``gcs sim`` takes it from: the scenario, ``groundstation.metrics.judging`` and the
controller object of ``fc.control.controllers.make_controller`` (whose law's tick the engine inlines).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from fc.control.contract import ControlLaw
from fc.control.controllers import make_controller
from fc.control.envelope import CLIMB_RATE_MAX_MPS, carrot_reach
from fc.control.guard import Envelope
from fc.control.law_loader import engine_tick
from fc.control.mixer import SATURATION_POLICIES
from fc.model.signals import hover_state
from fc.model.vehicle import VehicleParams
from fc.navigation.position_control import PositionGains, gain_array
from fc.process.profiles import load_profile
from groundstation.campaign.spec import refuse_position_without_fix
from groundstation.metrics import FIXED_BAND, Judging, attitude_error_deg, judging, response_channels
from groundstation.scenario import Scenario
from sitl.batch import Autopilot, Course, Fleet, Results, fly_batch
from sitl.batch.layout import (
    AIR_SIZE,
    CHANNELS,
    DIVERGED_REASONS,
    GUARD_REASONS,
    JUDGE_SIZE,
    METRICS,
    STATUS_SIZE,
)
from sitl.batch.sensing import sense_array
from sitl.lockstep import substeps
from sitl.plant import PLANT_STATE_SIZE


def channel_judging(
    scenario: Scenario,
    rate_hz: float,
    setpoints: np.ndarray | None = None,
    band_floor: dict[str, float] | None = None,
) -> tuple[np.ndarray, dict[str, Judging]]:
    """Each channel's reference (``CHANNELS`` order, (7, n): deg, m; the geodesic attitude error's
    is 0; north and east from the start point) and its judging, for a flight that starts hovering
    at the scenario's altitude; each band at least ``band_floor``'s
    (``groundstation.campaign.bands``). North and east are judged in a position scenario only."""
    setpoints = scenario.setpoints(rate_hz) if setpoints is None else setpoints
    n = setpoints.shape[0]
    refs = scenario.references(rate_hz)
    if scenario.flies_position:
        places = scenario.position_references(rate_hz)
        refs["north"], refs["east"] = (places[:, 0],), (places[:, 1],)
    t = np.arange(n) / rate_hz
    x0 = hover_state(scenario.initial_altitude)[None, :]
    y0 = {name: float(v[0]) for name, v in response_channels(x0).items()}
    y0["attitude"] = float(attitude_error_deg(x0, setpoints[:1])[0])
    y0["north"], y0["east"] = float(x0[0, 0]), float(x0[0, 1])
    references = np.zeros((len(CHANNELS), n))
    judgings = {}
    for i, name in enumerate(CHANNELS):
        if name in refs:
            references[i] = refs[name][0]
        floor = (band_floor or {}).get(name, 0.0)
        judgings[name] = judging(t, references[i], y0[name], FIXED_BAND[name], floor)
    return references, judgings


@dataclass
class BatchResult:
    metrics: np.ndarray  # (B, channels, metrics)
    status: np.ndarray  # (B, STATUS_SIZE): DIVERGED_* code, when, plant steps flown, GUARD_* code, when
    vehicle_steps: int
    trace: np.ndarray | None = None  # (n, 21) of vehicle 0 when asked: plant state, then the command

    def vehicle_steps_of(self, b: int) -> int:
        """Plant steps flown by vehicle ``b`` (fewer than planned when it diverged)."""
        return int(self.status[b, 2])

    def diverged_reason(self, b: int) -> str | None:
        code = int(self.status[b, 0])
        if code == 0:
            return None
        return f"{DIVERGED_REASONS[code]} at t = {self.status[b, 1]:.3f} s"

    def guard_trip(self, b: int) -> tuple[str, float] | None:
        """Why and when (s) the guard handed vehicle ``b`` to the fallback law, or None."""
        code = int(self.status[b, 3])
        return None if code == 0 else (GUARD_REASONS[code], float(self.status[b, 4]))

    def channel(self, b: int, name: str) -> dict[str, float | None]:
        values = self.metrics[b, CHANNELS.index(name)]
        return {m: (None if math.isnan(v) else float(v)) for m, v in zip(METRICS, values, strict=True)}


FALLBACK = "proposed"
"""The trusted law under a user's law in a campaign: memoryless, so that starting it at the trip
(the engine keeps no second memory warm) flies as fc's guard, which ticks it all along."""


def fallback_controller(nominal: VehicleParams, rate_hz: float):
    """The fallback law with the paper's gains, or the ``realtime`` set where those cannot fly."""
    from fc.control.gain_sets import gain_set
    from fc.control.gains import GainError

    trusted = make_controller(FALLBACK, nominal, rate_hz)
    try:
        trusted.check_rate(rate_hz)
    except GainError:
        trusted = make_controller(FALLBACK, nominal, rate_hz, **gain_set("realtime", FALLBACK))
        trusted.check_rate(rate_hz)
    return trusted


def sensing(profile_name: str, rate_hz: float, estimator: str = "ekf") -> np.ndarray:
    """The engine's sensors for the timing profile ``profile_name`` and fc's ``estimator``
    (``sitl.batch.sensing.sense_array``)."""
    return sense_array(load_profile(profile_name), rate_hz, estimator)


def fly(
    scenario: Scenario,
    controller_name: str | ControlLaw,
    nominal: VehicleParams,
    truths: list[VehicleParams],
    rate_hz: float,
    plant_rate_hz: float | None = None,
    delays_s: np.ndarray | None = None,
    air: np.ndarray | None = None,
    noise_seeds: np.ndarray | None = None,
    saturation: str = "prioritised",
    climb_rate_max: float = CLIMB_RATE_MAX_MPS,
    gains: dict[str, float] | None = None,
    trace: bool = False,
    profile: str = "ideal",
    guard: Envelope | None = None,
    estimator: str = "ekf",
    band_floor: dict[str, float] | None = None,
    status: np.ndarray | None = None,
    position_gains: dict[str, float] | None = None,
) -> BatchResult:
    """Fly ``scenario`` once per truth; the controller flies on ``nominal`` (with ``gains``), on
    the truth (``ideal``) or on fc's ``estimator`` fed by the profile's sensors (``sensing``). With
    ``guard``, under fc's guard with that envelope (``fc.control.guard``; no time budget), the
    ``fallback_controller`` taking over when it trips. ``band_floor``: each channel's smallest
    band (``groundstation.campaign.bands``). ``status`` (B, STATUS_SIZE): where the flights' status
    rows go, each as its flight ends (a watched batch's file, ``groundstation.campaign.watch``).
    A position scenario flies fc's position loop (``fc.navigation.position_control``) with PX4's
    defaults, or ``position_gains`` (PositionGains' fields), over the law."""
    b = len(truths)
    plant_rate_hz = plant_rate_hz or rate_hz
    steps = substeps(rate_hz, plant_rate_hz)
    controller = make_controller(controller_name, nominal, rate_hz, **(gains or {}))
    controller.check_rate(rate_hz)
    setpoints = np.ascontiguousarray(scenario.setpoints(rate_hz))
    x0 = hover_state(scenario.initial_altitude)
    references, judgings = channel_judging(scenario, rate_hz, setpoints, band_floor)
    judge = np.zeros((len(CHANNELS), JUDGE_SIZE))
    for i, j in enumerate(judgings.values()):
        judge[i] = [j.band, j.t_move, 1.0 if j.overshoot else 0.0, j.direction, j.final, j.step]
    truth_vp = np.ascontiguousarray(np.stack([v.as_array() for v in truths]))
    delays = np.zeros(b) if delays_s is None else np.asarray(delays_s, dtype=float)
    delay_ticks = np.round(delays * rate_hz).astype(np.int64)
    air = np.zeros((b, AIR_SIZE)) if air is None else np.ascontiguousarray(air, dtype=float)
    seeds = np.zeros(b, dtype=np.int64) if noise_seeds is None else np.asarray(noise_seeds, dtype=np.int64)
    if seeds.shape != (b,) or ((seeds < 0) | (seeds >= 2**32)).any():
        raise ValueError(f"noise_seeds must be {b} integers, one a vehicle, each in [0, 2^32) (sitl.batch.noise)")
    out = np.empty((b, len(CHANNELS), len(METRICS)))
    status = np.empty((b, STATUS_SIZE)) if status is None else status
    path = np.full((setpoints.shape[0] if trace else 0, PLANT_STATE_SIZE + 4), np.nan)
    tau = controller.climb_time_constant
    guard_array, fallback = None, None
    if guard is not None:
        trusted = fallback_controller(nominal, rate_hz)
        guard_array = np.array([1.0, guard.tilt_max_deg, guard.rate_max_dps, guard.altitude_error_max_m, guard.hold_s])
        fallback = (engine_tick(trusted.law), trusted.gain_array)
        tau = max(tau, trusted.climb_time_constant)  # as GuardedController's
    autopilot = Autopilot(
        engine_tick(controller.law, caught=guard is not None),
        controller.law.memory_size,
        controller.gain_array,
        nominal.as_array(),
        SATURATION_POLICIES[saturation],
        carrot_reach(climb_rate_max, tau),
        nominal.hover_rotor_speed,
        guard_array,
        fallback,
    )
    course = Course(setpoints, references, judge, float(rate_hz), steps, x0)
    if scenario.flies_position:
        refuse_position_without_fix(scenario, profile, estimator)
        course = course._replace(places=scenario.position_references(rate_hz))
        loop_gains = replace(PositionGains(), **(position_gains or {}))
        autopilot = autopilot._replace(position_gains=gain_array(loop_gains, nominal.g))
    fleet = Fleet(truth_vp, delay_ticks, air, seeds)
    flown = fly_batch(autopilot, course, fleet, sensing(profile, rate_hz, estimator), Results(out, status, path))
    return BatchResult(out, status, int(flown), path if trace else None)
