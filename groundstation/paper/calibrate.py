"""``gcs calibrate``: fit the reference controllers' free parameters to the paper, and record them.

[48]'s Q/R and [52]'s Gamma are not in the paper, so three numbers are fitted, each to one cell
of Table 2 (settling time, step scenarios), and every other cell of the reproduction is then a
prediction:

- Nonlinear1 ``q_att`` (the attitude LQR weight) to case 1, roll: 0.63 s;
- Nonlinear1 ``q_alt`` (the altitude LQR weight) to case 3, altitude: 7.67 s;
- Nonlinear3 ``gamma`` (its auxiliary-system gain) to case 1, roll: 0.69 s.

Each fit scans a log grid, takes the first bracket (from the gentle end) where the settling
time crosses the target, and bisects in log space. The result is written to
``fc/data/calibration.toml`` with the targets, the reached values and the settings used.
"""

from __future__ import annotations

import datetime
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fc.control.calibration import CALIBRATION_FILE
from groundstation.paper.numbers import PAPER_NUMBERS, SCENARIO_DIR
from groundstation.scenario import load_scenario
from groundstation.sim import DEFAULT_RATE_HZ, SimConfig, simulate


@dataclass(frozen=True)
class Fit:
    controller: str
    parameter: str
    case: int
    channel: str
    lo: float
    hi: float

    @property
    def target(self) -> float:
        return PAPER_NUMBERS.cell("table2", self.case, self.controller, self.channel)


FITS = (
    Fit("nonlinear1", "q_att", 1, "roll", 1.0, 1e6),
    Fit("nonlinear1", "q_alt", 3, "altitude", 1e-3, 10.0),
    Fit("nonlinear3", "gamma", 1, "roll", 1.0, 100.0),
)


def settling(fit: Fit, value: float, fixed: dict[str, float], rate_hz: float) -> float:
    scenario = load_scenario(SCENARIO_DIR / f"step-{fit.case}.toml")
    config = SimConfig(controller=fit.controller, rate_hz=rate_hz, gains={**fixed, fit.parameter: value})
    result = simulate(scenario, config)
    t = result.metrics[fit.channel]["settling_time"]
    return math.inf if t is None or result.record.diverged else t


def fit_parameter(
    evaluate: Callable[[float], float],
    target: float,
    lo: float,
    hi: float,
    grid: int = 13,
    iterations: int = 18,
    log: Callable[[str], None] = print,
) -> tuple[float, float]:
    """``(value, reached)`` with ``evaluate(value) ~ target``, searched in log space in [lo, hi]."""
    xs = np.geomspace(lo, hi, grid)
    ys = [evaluate(float(x)) for x in xs]
    for x, y in zip(xs, ys, strict=True):
        log(f"    scan {x:12.5g} -> {y:.4f} s")
    for i in range(grid - 1):
        if (ys[i] - target) * (ys[i + 1] - target) <= 0:
            a, b, ya = math.log(xs[i]), math.log(xs[i + 1]), ys[i]
            break
    else:
        raise RuntimeError(f"no value in [{lo:g}, {hi:g}] reaches {target} s (scan: {ys})")
    best = (float(xs[i]), ys[i])
    for _ in range(iterations):
        mid = 0.5 * (a + b)
        y = evaluate(math.exp(mid))
        if abs(y - target) < abs(best[1] - target):
            best = (math.exp(mid), y)
        if (ya - target) * (y - target) <= 0:
            b = mid
        else:
            a, ya = mid, y
    return best


def calibrate(
    rate_hz: float = DEFAULT_RATE_HZ, path: Path = CALIBRATION_FILE, log: Callable[[str], None] = print
) -> dict[str, dict[str, float]]:
    values: dict[str, dict[str, float]] = {}
    reached: dict[tuple[str, str], float] = {}
    for fit in FITS:
        log(f"fitting {fit.controller}.{fit.parameter} to Table 2 case {fit.case} {fit.channel} = {fit.target} s")
        fixed = values.get(fit.controller, {})
        value, got = fit_parameter(
            lambda v, fit=fit, fixed=fixed: settling(fit, v, fixed, rate_hz), fit.target, fit.lo, fit.hi, log=log
        )
        log(f"  {fit.controller}.{fit.parameter} = {value:.6g} -> {got:.4f} s (paper {fit.target} s)")
        values.setdefault(fit.controller, {})[fit.parameter] = value
        reached[(fit.controller, fit.parameter)] = got
    lines = [
        f"# Written by `gcs calibrate` on {datetime.date.today().isoformat()}: control {rate_hz:g} Hz, plant"
        f" {rate_hz:g} Hz, prioritised mixer, Table 1 vehicle.",
        "# Each value is fitted to one settling time of the paper's Table 2; every other cell of the",
        "# reproduction is a prediction. Do not edit by hand: run `gcs calibrate` again.",
    ]
    for controller, params in values.items():
        lines += ["", f"[{controller}]"]
        lines += [f"{name} = {value!r}" for name, value in params.items()]
    lines += ["", "[fitted]  # what each value was fitted to, and what it reached"]
    for fit in FITS:
        got = reached[(fit.controller, fit.parameter)]
        lines.append(
            f'"{fit.controller}.{fit.parameter}" = {{ case = {fit.case}, channel = "{fit.channel}",'
            f" paper_s = {fit.target!r}, reached_s = {round(got, 5)!r} }}"
        )
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    log(f"written to {path}")
    return values
