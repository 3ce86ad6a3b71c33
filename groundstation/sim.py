"""Fly a scenario in process (``gcs sim``): scenario -> setpoints -> lockstep run -> metrics.

The JSON of ``SimResult.to_json()`` is DESIGN.md's "Machine-readable output"; keep its names.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fc.control.controllers import make_controller
from fc.control.flight_controller import FlightController
from fc.model.signals import hover_state
from fc.model.vehicle import VehicleParams
from groundstation.metrics import flight_metrics, response_channels
from groundstation.scenario import Scenario
from sitl.lockstep import FlightRecord, fly, substeps
from sitl.plant import Plant

DEFAULT_RATE_HZ = 4000.0
"""Control rate of in-process runs: the paper's gains need > 1538 Hz on the yaw axis
(fc.control.gains), and at 4 kHz halving dt no longer changes the figures (PAPER_NOTES section 3)."""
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
    controller: str = ""  # the law's name (config.controller may be a file or module:NAME)

    def to_json(self) -> dict:
        rec = self.record
        reason = rec.diverged_reason
        if reason is not None:
            reason = f"{reason} at t = {rec.diverged_at:.3f} s"
        return {
            "controller": self.controller or self.config.controller,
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
    scenario.refuse_position("gcs sim without --profile (the paper's loop)")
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
    return SimResult(scenario, config, record, references, metrics, controller.name)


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
    refs = [result.references[c][:n] for c in ("roll", "pitch", "yaw", "altitude")]
    return _trace_columns(rec.t, rec.state, refs, rec.rotor_speeds, rec.command)


def _trace_columns(t, state, references, rotor_speeds, commands) -> np.ndarray:
    """TRACE_COLUMNS: the response (from the truth ``state``), its four references, the state, the
    rotor speeds and their commands."""
    resp = response_channels(state)
    return np.column_stack(
        [t, *(resp[c] for c in ("roll", "pitch", "yaw", "altitude")), *references, state, rotor_speeds, commands]
    )


def write_trace(result: SimResult, path: str) -> None:
    """CSV with a header row; readable by numpy, pandas and spreadsheets."""
    write_table(trace_table(result), path)


# ---- gcs sim --profile / --params: what fc flies, in process ----------------------------------


@dataclass(frozen=True)
class FcSimConfig:
    """``gcs sim`` flying fc's autopilot (its parameters, its gain set, its estimator) against
    sitl's plant (its profile's sensors, motor lag and latency), in lockstep in this process."""

    profile: str = "ideal"
    seed: int = 0
    params: str | None = None  # fc's parameter file; read, never written
    controller: str | None = None  # sets FC_CTRL, as fc --controller does
    rate_hz: float | None = None  # sets FC_RATE_HZ, as fc --rate does
    gains: dict[str, float] = field(default_factory=dict)  # the controller's gain names (k2), set as parameters
    vehicle: VehicleParams = field(default_factory=VehicleParams)
    start_altitude: float | None = None  # as gcs fly --start-altitude


@dataclass
class FcSimResult:
    report: dict  # gcs fly --json's names, and the profile, seed and parameters
    recording: list  # (unix time, message) both ways, a tlog's worth
    trace: np.ndarray  # one row per control tick, TRACE_COLUMNS


def fc_parameters(config: FcSimConfig):
    """fc's parameter table for ``config``: its defaults, the file, then the command line's values,
    as ``fc --controller`` makes it (a user's law adds its parameters and flies under the guard)."""
    from fc.control.law_loader import load_law
    from fc.process.params import CONTROLLER_BY_INDEX, ParamTable, gain_parameters

    if config.params is not None and not Path(config.params).is_file():
        raise ValueError(f"{config.params}: no such parameter file")
    builtin = config.controller is None or config.controller in CONTROLLER_BY_INDEX
    law = None if builtin else load_law(config.controller)
    table = ParamTable(config.params, law)
    table.path = None  # gcs sim reads fc's file; only fc writes it
    controller = table.controller() if config.controller is None else (law or config.controller)
    values: list[tuple[str, float]] = []
    if config.controller is not None:
        index = len(CONTROLLER_BY_INDEX) if law is not None else CONTROLLER_BY_INDEX.index(config.controller)
        values.append(("FC_CTRL", float(index)))
    if config.rate_hz is not None:
        values.append(("FC_RATE_HZ", float(config.rate_hz)))
    names = gain_parameters(controller)
    for gain, value in config.gains.items():
        if gain not in names:
            known = ", ".join(sorted(names))
            name = controller if isinstance(controller, str) else controller.name
            raise ValueError(f"{name} has no gain '{gain}' that fc takes as a parameter; its gains: {known}")
        values.append((names[gain], float(value)))
    for name, value in values:
        reason = table.set(name, value, armed=False)
        if reason:
            raise ValueError(reason)
    return table


def simulate_fc(scenario: Scenario, config: FcSimConfig, say=lambda line: None) -> FcSimResult:
    """Fly ``scenario`` as ``gcs fly`` flies it against ``fc --lockstep --profile P --seed S
    --params F``: the same autopilot, plant, sensors, messages and judging, with no wire."""
    from fc.model.frames import quats_to_euler
    from groundstation.link.fly import fly_scenario
    from groundstation.link.simulated_vehicle import SimulatedVehicle
    from sitl.inprocess import InProcessVehicle

    table = fc_parameters(config)
    core = InProcessVehicle(
        profile=config.profile, seed=config.seed, params=table, vehicle=config.vehicle, gcs_socket=False
    )
    rows: list[np.ndarray] = []
    ap, plant = core.autopilot, core.plant.plant

    def record(t: float) -> None:
        rows.append(np.concatenate(([t], plant.body, ap.setpoint, plant.rotor_speeds, ap.command)))

    core.on_tick = record
    v = SimulatedVehicle(core)
    report = fly_scenario(v, scenario, config.start_altitude, land=False, say=say)
    report.update(
        {
            "path": "fc",
            "profile": core.profile.name,
            "seed": config.seed,
            "params_file": config.params,
            "vehicle_time_s": round(core.t, 3),
        }
    )
    if not rows:
        return FcSimResult(report, v.recording or [], np.zeros((0, len(TRACE_COLUMNS))))
    raw = np.array(rows)  # t, truth 13, the autopilot's setpoint 13, rotor speeds 4, commands 4
    t, state, sp = raw[:, 0], raw[:, 1:14], raw[:, 14:27]
    ref = np.degrees(quats_to_euler(np.ascontiguousarray(sp[:, 0:4])))
    ref[:, 2] = np.degrees(np.unwrap(np.radians(ref[:, 2])))
    refs = [ref[:, 0], ref[:, 1], ref[:, 2], sp[:, 10]]
    return FcSimResult(report, v.recording or [], _trace_columns(t, state, refs, raw[:, 27:31], raw[:, 31:35]))


def write_table(table: np.ndarray, path: str) -> None:
    """A TRACE_COLUMNS table as CSV with a header row."""
    np.savetxt(path, table, delimiter=",", header=",".join(TRACE_COLUMNS), comments="", fmt="%.9g")
