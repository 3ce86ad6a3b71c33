"""Fly a scenario in process (``gcs sim``): scenario -> setpoints -> lockstep run -> metrics.

The JSON of ``SimResult.to_json()`` is DESIGN.md's "Machine-readable output"; keep its names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fc.controllers import make_controller
from fc.flight_controller import FlightController
from fc.signals import hover_state
from fc.vehicle import VehicleParams
from groundstation.metrics import flight_metrics, response_channels
from groundstation.scenario import Scenario
from sitl.lockstep import FlightRecord, fly, substeps
from sitl.plant import Plant

DEFAULT_RATE_HZ = 4000.0
"""Control rate of in-process runs: the paper's gains need > 1538 Hz on the yaw axis
(fc.gains), and at 4 kHz halving dt no longer changes the figures (PAPER_NOTES section 3)."""
MIN_PLANT_RATE_HZ = 1000.0


def default_plant_rate(control_rate_hz: float) -> float:
    """The smallest whole multiple of the control rate that is at least 1 kHz."""
    return control_rate_hz * max(1, math.ceil(MIN_PLANT_RATE_HZ / control_rate_hz - 1e-9))


@dataclass(frozen=True)
class SimConfig:
    controller: str = "proposed"
    rate_hz: float = DEFAULT_RATE_HZ
    plant_rate_hz: float | None = None
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    gains: dict[str, float] = field(default_factory=dict)
    saturation: str = "prioritised"
    ground: bool = False
    check_gains: bool = True

    @property
    def effective_plant_rate_hz(self) -> float:
        return self.plant_rate_hz if self.plant_rate_hz is not None else default_plant_rate(self.rate_hz)


@dataclass
class SimResult:
    scenario: Scenario
    config: SimConfig
    record: FlightRecord
    references: dict[str, np.ndarray]
    metrics: dict[str, dict]

    def to_json(self) -> dict:
        rec = self.record
        reason = rec.diverged_reason
        if reason is not None:
            reason = f"{reason} at t = {rec.diverged_at:.3f} s"
        return {
            "controller": self.config.controller,
            "scenario": self.scenario.name,
            "rate_hz": self.config.rate_hz,
            "plant_rate_hz": self.config.effective_plant_rate_hz,
            "duration_s": self.scenario.duration,
            "wall_time_s": round(rec.wall_time_s, 4),
            "real_time_factor": round(rec.duration_s / rec.wall_time_s, 2) if rec.wall_time_s > 0 else None,
            "diverged": rec.diverged,
            "diverged_reason": reason,
            "diverged_at_s": rec.diverged_at,
            "saturation": self.config.saturation,
            "gains_checked": self.config.check_gains,
            "vehicle": self.config.vehicle.to_dict(),
            "channels": self.metrics,
        }


def simulate(scenario: Scenario, config: SimConfig | None = None) -> SimResult:
    """Fly ``scenario`` with ``config``; bad settings raise ``ValueError`` before anything flies."""
    config = config or SimConfig()
    if not (config.rate_hz > 0 and math.isfinite(config.rate_hz)):
        raise ValueError(f"control rate {config.rate_hz} Hz must be a finite positive number")
    plant_rate = config.effective_plant_rate_hz
    substeps(config.rate_hz, plant_rate)
    controller = make_controller(config.controller, config.vehicle, config.rate_hz, **config.gains)
    fc = FlightController(controller, config.vehicle, config.rate_hz, config.saturation, check=config.check_gains)
    plant = Plant(config.vehicle, plant_rate, ground=config.ground, state=hover_state(scenario.initial_altitude))
    refs = scenario.references(config.rate_hz)
    record = fly(plant, fc, scenario.setpoints(config.rate_hz))
    references = {name: refs[name][0] for name in refs}
    metrics = flight_metrics(record.t, record.state, references, record.setpoints)
    return SimResult(scenario, config, record, references, metrics)


TRACE_COLUMNS = (
    "t",
    "roll_deg",
    "pitch_deg",
    "yaw_deg",
    "altitude_m",
    "roll_ref_deg",
    "pitch_ref_deg",
    "yaw_ref_deg",
    "altitude_ref_m",
    "x_m",
    "y_m",
    "z_m",
    "vx_mps",
    "vy_mps",
    "vz_mps",
    "qw",
    "qx",
    "qy",
    "qz",
    "p_rps",
    "q_rps",
    "r_rps",
    "w1_rps",
    "w2_rps",
    "w3_rps",
    "w4_rps",
    "w1_cmd_rps",
    "w2_cmd_rps",
    "w3_cmd_rps",
    "w4_cmd_rps",
)


def trace_table(result: SimResult) -> np.ndarray:
    """The run as an (n, len(TRACE_COLUMNS)) table, one row per control tick."""
    rec = result.record
    n = len(rec.t)
    resp = response_channels(rec.state)
    names = ("roll", "pitch", "yaw", "altitude")
    return np.column_stack(
        [
            rec.t,
            *(resp[c] for c in names),
            *(result.references[c][:n] for c in names),
            rec.state,
            rec.rotor_speeds,
            rec.command,
        ]
    )


def write_trace(result: SimResult, path: str) -> None:
    """CSV with a header row; readable by numpy, pandas and spreadsheets."""
    np.savetxt(path, trace_table(result), delimiter=",", header=",".join(TRACE_COLUMNS), comments="", fmt="%.9g")
