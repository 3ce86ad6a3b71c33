"""Runs of the paper reproduction: which flights, flown where (both cores), and what comes back.

Every run is an in-process ``gcs sim`` flight; a worker returns its JSON metrics and a decimated
trace for the figures (a few thousand points, so results stay small across processes).
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace

import numpy as np

from fc.control.gain_sets import gain_set
from fc.model.vehicle import VehicleParams
from groundstation.metrics import attitude_error_deg, response_channels
from groundstation.paper.numbers import CASES, CONTROLLERS, CORNERS, PAPER_SCENARIOS, SCENARIO_DIR
from groundstation.scenario import load_scenario
from groundstation.sim import DEFAULT_RATE_HZ, SimConfig, simulate

TRACE_POINTS = 3000
RATE_STUDY_RATES = (100.0, 250.0, 500.0, 1000.0, 2000.0, 4000.0)
RATE_STUDY_LAGS = (0.0, 0.02)
REALISTIC_MOTOR_LAG_S = 0.02
RATE_STUDY_DURATION_S = 12.0


@dataclass(frozen=True)
class RunSpec:
    study: str  # main | convergence | per-rotor | rate | corner
    scenario: str
    controller: str
    rate_hz: float = DEFAULT_RATE_HZ
    saturation: str = "prioritised"
    motor_tau: float = 0.0
    gains: str = "paper"
    check: bool = True
    duration: float | None = None
    trace: bool = True

    @property
    def label(self) -> str:
        extra = [f"{self.rate_hz:g} Hz"]
        if self.saturation != "prioritised":
            extra.append(self.saturation)
        if self.motor_tau:
            extra.append(f"lag {self.motor_tau * 1000:g} ms")
        if self.gains != "paper":
            extra.append(f"{self.gains} gains")
        return f"{self.study} {self.scenario} {self.controller} ({', '.join(extra)})"


@dataclass
class RunOutcome:
    spec: RunSpec
    result: dict  # SimResult.to_json()
    trace: dict[str, np.ndarray] = field(default_factory=dict)


def fly_spec(spec: RunSpec) -> RunOutcome:
    scenario = load_scenario(SCENARIO_DIR / f"{spec.scenario}.toml")
    if spec.duration is not None:
        scenario = replace(scenario, duration=spec.duration)
    config = SimConfig(
        controller=spec.controller,
        rate_hz=spec.rate_hz,
        vehicle=VehicleParams(motor_tau=spec.motor_tau),
        gains=gain_set(spec.gains, spec.controller) if spec.controller in CONTROLLERS else {},
        saturation=spec.saturation,
        check_gains=spec.check,
    )
    sim = simulate(scenario, config)
    trace: dict[str, np.ndarray] = {}
    if spec.trace:
        rec = sim.record
        step = max(1, len(rec.t) // TRACE_POINTS)
        resp = response_channels(rec.state[::step])
        trace = {
            "t": rec.t[::step],
            **resp,
            "rotors": rec.rotor_speeds[::step],
            "attitude": attitude_error_deg(rec.state[::step], rec.setpoints[::step]),
        }
        for name, ref in sim.references.items():
            trace[f"{name}_ref"] = ref[: len(rec.t)][::step]
        trace = {k: np.asarray(v, dtype=np.float32) for k, v in trace.items()}
    return RunOutcome(spec, sim.to_json(), trace)


def plan(
    scenarios: Iterable[str] = PAPER_SCENARIOS, controllers: Iterable[str] = CONTROLLERS, studies: bool = True
) -> list[RunSpec]:
    """Every run of ``gcs paper``. ``studies=False`` keeps only the main runs (for quick checks)."""
    scenarios, controllers = tuple(scenarios), tuple(controllers)
    specs = [RunSpec("main", s, c) for s in scenarios for c in controllers]
    if not studies:
        return specs
    specs += [
        RunSpec("convergence", s, c, rate_hz=2 * DEFAULT_RATE_HZ, trace=False) for s in scenarios for c in controllers
    ]
    steps = [f"step-{n}" for n in CASES if f"step-{n}" in scenarios]
    specs += [RunSpec("per-rotor", s, c, saturation="per-rotor", trace=False) for s in steps for c in controllers]
    specs += [
        RunSpec("rate", "step-1", c, rate_hz=r, motor_tau=lag, check=False, duration=RATE_STUDY_DURATION_S, trace=False)
        for c in controllers
        for r in RATE_STUDY_RATES
        for lag in RATE_STUDY_LAGS
    ]
    specs += [
        RunSpec(
            "rate-realtime",
            "step-1",
            c,
            rate_hz=r,
            motor_tau=REALISTIC_MOTOR_LAG_S,
            gains="realtime",
            duration=RATE_STUDY_DURATION_S,
            trace=False,
        )
        for c in controllers
        for r in (250.0, 500.0)
    ]
    specs += [RunSpec("corner", s, c) for s in CORNERS for c in controllers]
    return specs


def _warm_up(controllers: Iterable[str]) -> None:
    """Compile (or load) every controller's kernels once, before the workers fork."""
    scenario = replace(load_scenario(SCENARIO_DIR / "step-1.toml"), duration=0.01)
    for c in controllers:
        simulate(scenario, SimConfig(controller=c, check_gains=False))


def run_all(
    specs: list[RunSpec], jobs: int | None = None, progress: Callable[[str], None] | None = None
) -> list[RunOutcome]:
    """Fly every spec, ``jobs`` at a time (default: every core), printing a line per finished run."""
    progress = progress or (lambda line: print(line, file=sys.stderr, flush=True))
    jobs = jobs or os.cpu_count() or 1
    _warm_up(dict.fromkeys(s.controller for s in specs))
    outcomes: list[RunOutcome] = []
    start = time.perf_counter()
    # Longest first, so the last worker is not left alone with a long run.
    order = sorted(range(len(specs)), key=lambda i: -(specs[i].duration or 30.0) * specs[i].rate_hz)
    todo = [specs[i] for i in order]
    width = len(str(len(todo)))
    if jobs == 1:
        results: Iterable[RunOutcome] = map(fly_spec, todo)
        pool = None
    else:
        ctx = multiprocessing.get_context("fork" if sys.platform.startswith("linux") else "spawn")
        pool = ctx.Pool(jobs)
        results = pool.imap_unordered(fly_spec, todo, chunksize=1)
    try:
        for n, outcome in enumerate(results, 1):
            outcomes.append(outcome)
            r = outcome.result
            state = "DIVERGED" if r["diverged"] else f"{r['real_time_factor']:g}x real time"
            progress(
                f"[{n:{width}}/{len(todo)}] {outcome.spec.label}: {state} ({time.perf_counter() - start:.0f} s elapsed)"
            )
    finally:
        if pool is not None:
            pool.close()
            pool.join()
    return outcomes
