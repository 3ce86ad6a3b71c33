"""Delay margins: the budget the robust laws' gains are derived from (docs/findings.md, "Robust laws").

The robustness study (docs/robustness-discussion.md) found the paper's inner loop, ``k2 / J =
533 1/s`` in roll, without phase margin for two or three ticks of actuator delay. The robust laws
choose their gains from a stated budget instead of by trial:

- the rotors lag by at most ``MOTOR_LAG_BUDGET_S`` (the larger of the study's level-0.3 draw,
  0.3 x 50 ms, and the ``realistic`` profile's 20 ms);
- the sampling costs ``SAMPLING_DELAY_S``: at fc's 250 Hz, one frame of actuator latency and half
  a period of zero-order hold (the study's 4 kHz costs less);
- on top, the loop must tolerate ``DELAY_MARGIN_FACTOR`` times the largest actuator delay the study
  draws at level 0.3 (``DELAY_BUDGET_S``; ``tests/test_robust_laws.py`` reads it from
  ``campaigns/robustness.toml``), with at least ``PHASE_MARGIN_MIN`` of phase margin.

The loops are linear, per axis, broken at the actuator: ``L(s) = C(s) P(s) A(s)`` with ``A(s) =
e^{-s D} / (1 + tau s)``. The delay margin is ``min_i PM_i / w_i`` over the gain crossovers.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

MOTOR_LAG_BUDGET_S = 0.02
SAMPLING_DELAY_S = 1.5 / 250.0
DELAY_BUDGET_S = 0.003
DELAY_MARGIN_FACTOR = 2.0
PHASE_MARGIN_MIN = math.radians(45.0)
_W = np.logspace(-2, 4, 60001)


@dataclass(frozen=True)
class Margins:
    delay_margin_s: float
    phase_margin_rad: float
    crossover_rad_s: float

    @property
    def phase_margin_deg(self) -> float:
        return math.degrees(self.phase_margin_rad)


def margins(
    loop: Callable[[np.ndarray], np.ndarray], delay_s: float = SAMPLING_DELAY_S, motor_lag_s: float = MOTOR_LAG_BUDGET_S
) -> Margins:
    """The margins of ``loop(s) A(s)`` (``loop`` takes ``s = j w``) with the budget's actuator."""
    s = 1j * _W
    response = loop(s) * np.exp(-s * delay_s) / (1.0 + motor_lag_s * s)
    magnitude = np.abs(response)
    crossings = np.nonzero(np.diff(np.sign(magnitude - 1.0)))[0]
    if crossings.size == 0:
        return Margins(math.inf, math.pi, 0.0)
    phase = np.unwrap(np.angle(response))
    best = Margins(math.inf, math.pi, 0.0)
    for i in crossings:
        pm = math.pi + phase[i]
        pm = (pm + math.pi) % (2.0 * math.pi) - math.pi
        dm = pm / _W[i] if pm > 0.0 else 0.0
        if dm < best.delay_margin_s:
            best = Margins(dm, pm, float(_W[i]))
    return best


def meets_budget(m: Margins) -> bool:
    return m.delay_margin_s >= DELAY_MARGIN_FACTOR * DELAY_BUDGET_S and m.phase_margin_rad >= PHASE_MARGIN_MIN


def quaternion_loop(inner: float, k1: float) -> Callable[[np.ndarray], np.ndarray]:
    """The paper's attitude loop (Eq. 16-22) per axis, with ``k2 = J inner``: the torque
    ``-(k2 + k1 J / 2) Omega - (k1 k2 / 2) int Omega`` on ``J s Omega``, over ``J``."""
    return lambda s: ((inner + 0.5 * k1) * s + 0.5 * inner * k1) / (s * s)


def pd_loop(kp: float, kd: float) -> Callable[[np.ndarray], np.ndarray]:
    """A PD law on a double integrator (INDI's outer loops, whose inner loop is the actuator)."""
    return lambda s: (kd * s + kp) / (s * s)


def largest_inner_bandwidth(k1: float, low: float = 1.0, high: float = 2000.0) -> float:
    """The largest inner-loop rate ``k2 / J`` (1/s) of ``quaternion_loop`` that meets the budget
    (bisection: the margins fall as the bandwidth rises)."""
    if not meets_budget(margins(quaternion_loop(low, k1))):
        raise ValueError(f"no inner bandwidth above {low:g} 1/s meets the delay budget with k1 = {k1:g}")
    for _ in range(60):
        mid = math.sqrt(low * high)
        if meets_budget(margins(quaternion_loop(mid, k1))):
            low = mid
        else:
            high = mid
    return low


def report() -> str:
    """The budget and the margins of the robust laws' default gains, and of the paper's."""
    from fc.control.controllers import indi, proposed_robust
    from fc.model.vehicle import VehicleParams

    v = VehicleParams()
    lines = [
        f"budget: motor lag {MOTOR_LAG_BUDGET_S * 1e3:g} ms, sampling {SAMPLING_DELAY_S * 1e3:g} ms;"
        f" required: delay margin >= {DELAY_MARGIN_FACTOR:g} x {DELAY_BUDGET_S * 1e3:g} ms,"
        f" phase margin >= {math.degrees(PHASE_MARGIN_MIN):g} deg",
        f"{'loop':<42} {'crossover':>10} {'PM deg':>7} {'DM ms':>7}",
    ]
    rows = [
        ("proposed (paper) roll, k2/Jx = 533", quaternion_loop(4.0 / v.Jx, 4.0)),
        ("proposed (paper) yaw, k2/Jz = 3077", quaternion_loop(4.0 / v.Jz, 4.0)),
    ]
    pr = proposed_robust.GAINS
    rows.append(("proposed-robust, every axis", quaternion_loop(pr["inner"].default, pr["k1"].default)))
    ig = indi.GAINS
    rows.append(("indi roll/pitch", pd_loop(ig["att_p"].default, ig["att_d"].default)))
    rows.append(("indi yaw", pd_loop(ig["yaw_p"].default, ig["yaw_d"].default)))
    rows.append(("indi vertical", pd_loop(ig["z_p"].default, ig["z_d"].default)))
    for label, loop in rows:
        m = margins(loop)
        flag = "meets" if meets_budget(m) else "fails"
        lines.append(
            f"{label:<42} {m.crossover_rad_s:>8.1f}/s {m.phase_margin_deg:>7.1f} {m.delay_margin_s * 1e3:>7.2f}  {flag}"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    print(report())
