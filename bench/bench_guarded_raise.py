"""What fc's guard costs the batched engine on a user's law: the user's proposed law
(``bench/user_proposed.py``) on the 45 deg roll step at 4 kHz, guarded as campaigns fly a user's
law (its tick caught, so that a raise is a guard trip, and the trusted law's tick, both called
through their addresses, and the envelope checked every tick) and unguarded. Vehicle-steps per
second, the median of five runs of 100 flights, each pair alternated, and their ratio (target,
issue 24: at least 0.95 for the raise; the envelope's check is the guard's own cost).

    python bench/bench_guarded_raise.py
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from fc.control.guard import Envelope
from fc.model.vehicle import VehicleParams
from groundstation.campaign.engine import fly
from groundstation.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
RATE_HZ = 4000.0
FLIGHTS = 100
REPEATS = 5


def one_run(guard: Envelope | None) -> float:
    scenario = load_scenario(ROOT / "scenarios" / "roll-45-step.toml")
    law = str(ROOT / "bench" / "user_proposed.py")
    vehicle = VehicleParams()
    start = time.perf_counter()
    result = fly(scenario, law, vehicle, [vehicle] * FLIGHTS, RATE_HZ, guard=guard)
    return result.vehicle_steps / (time.perf_counter() - start)


if __name__ == "__main__":
    for guard in (Envelope(), None):  # compiled (or loaded) first
        one_run(guard)
    runs = {"guarded": [], "unguarded": []}
    for _ in range(REPEATS):
        runs["guarded"].append(one_run(Envelope()))
        runs["unguarded"].append(one_run(None))
    guarded, unguarded = (float(np.median(r)) for r in runs.values())
    print(f"guarded (caught tick, fallback, envelope): {guarded / 1e6:.2f} M vehicle-steps/s")
    print(f"unguarded: {unguarded / 1e6:.2f} M vehicle-steps/s")
    print(f"ratio {guarded / unguarded:.3f}")
