"""Real-time factor of the in-process lockstep path (plant RK4 + control tick + mixer).

    python bench/bench_sim.py [--repeats 5]

Flies the 20 s hover of scenarios/hover.toml at plant 1 kHz / control 1 kHz and at 4 kHz / 4 kHz,
and the same 20 s hover in RotorPy at 1 kHz when `rotorpy` is importable, and prints each as a
real-time factor (simulated seconds per wall second) and as a ratio to RotorPy. The paper's gains
are refused at 1 kHz (sampled-data bound on yaw), so the 1 kHz run uses k2 = 1; the per-step
work is the same code either way.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

from groundstation.scenario import load_scenario
from groundstation.sim import SimConfig, simulate

HOVER = Path(__file__).resolve().parents[1] / "scenarios" / "hover.toml"
CASES = (
    ("plant 1 kHz / control 1 kHz (k2 = 1)", SimConfig(rate_hz=1000.0, plant_rate_hz=1000.0, gains={"k2": 1.0})),
    ("plant 4 kHz / control 4 kHz (paper gains)", SimConfig(rate_hz=4000.0, plant_rate_hz=4000.0)),
)


def quadsitl_rtf(config: SimConfig, repeats: int) -> tuple[float, float]:
    scenario = load_scenario(HOVER)
    simulate(scenario, config)  # compile and warm up
    rtfs = [simulate(scenario, config).record.real_time_factor for _ in range(repeats)]
    return statistics.median(rtfs), scenario.duration * config.rate_hz


def rotorpy_rtf(duration: float = 20.0, rate: float = 1000.0) -> float | None:
    """RotorPy's own simulate() of a hover at ``rate``; None when rotorpy is not installed."""
    try:
        import numpy as np
        from rotorpy.controllers.quadrotor_control import SE3Control
        from rotorpy.environments import Environment
        from rotorpy.trajectories.hover_traj import HoverTraj
        from rotorpy.vehicles.crazyflie_params import quad_params
        from rotorpy.vehicles.multirotor import Multirotor
    except ImportError:
        return None
    env = Environment(
        vehicle=Multirotor(quad_params),
        controller=SE3Control(quad_params),
        trajectory=HoverTraj(),
        sim_rate=rate,
    )
    x0 = {
        "x": np.zeros(3),
        "v": np.zeros(3),
        "q": np.array([0, 0, 0, 1.0]),
        "w": np.zeros(3),
        "wind": np.zeros(3),
        "rotor_speeds": np.full(4, 1788.53),
    }
    env.vehicle.initial_state = x0
    start = time.perf_counter()
    env.run(t_final=duration, use_mocap=False, terminate=False, plot=False, animate_bool=False, verbose=False)
    return duration / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    peer = rotorpy_rtf()
    print(f"20 s hover, median of {args.repeats} runs after a warm-up")
    for label, config in CASES:
        rtf, ticks = quadsitl_rtf(config, args.repeats)
        per_tick_us = 20.0 / rtf / ticks * 1e6
        ratio = f", {rtf / peer:.0f}x RotorPy" if peer else ""
        print(f"  quadsitl {label}: {rtf:7.1f}x real time ({per_tick_us:.1f} us per control tick{ratio})")
    if peer:
        print(f"  RotorPy 1 kHz (SE3Control, Multirotor): {peer:7.2f}x real time")
    else:
        print("  RotorPy: not installed (pip install rotorpy) - no peer ratio")


if __name__ == "__main__":
    main()
