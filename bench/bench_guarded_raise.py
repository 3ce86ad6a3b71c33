"""What it costs the batched engine that a guarded law's raise is a guard trip: the user's
proposed law (``bench/user_proposed.py``) flown guarded on the 45 deg roll step at 4 kHz, with its
tick called (so numba's try/except catches a raise: what campaigns fly) and inlined (as before,
when a raise ended the batch). Vehicle-steps per second, median of five runs of 100 flights, and
their ratio (target, issue 24: at least 0.95).

    python bench/bench_guarded_raise.py
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

import groundstation.campaign.engine as engine
from fc.control.guard import Envelope
from fc.model.vehicle import VehicleParams
from groundstation.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
RATE_HZ = 4000.0
FLIGHTS = 100


def steps_per_second(called: bool) -> float:
    scenario = load_scenario(ROOT / "scenarios" / "roll-45-step.toml")
    law = str(ROOT / "bench" / "user_proposed.py")
    vehicle = VehicleParams()
    real = engine.engine_tick
    engine.engine_tick = real if called else (lambda law, called=False: real(law, False))
    try:
        engine.fly(scenario, law, vehicle, [vehicle], RATE_HZ, guard=Envelope())  # compiled (or loaded) first
        times = []
        for _ in range(5):
            start = time.perf_counter()
            engine.fly(scenario, law, vehicle, [vehicle] * FLIGHTS, RATE_HZ, guard=Envelope())
            times.append(time.perf_counter() - start)
    finally:
        engine.engine_tick = real
    return FLIGHTS * round(scenario.duration * RATE_HZ) / float(np.median(times))


if __name__ == "__main__":
    inlined, called = steps_per_second(False), steps_per_second(True)
    print(f"guarded, tick inlined (a raise ends the batch): {inlined / 1e6:.2f} M vehicle-steps/s")
    print(f"guarded, tick called (a raise is a guard trip): {called / 1e6:.2f} M vehicle-steps/s")
    print(f"ratio {called / inlined:.3f}")
