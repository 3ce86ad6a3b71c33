"""crazyflow (JAX, MuJoCo MJX) against our batched engine, on this machine: vehicle-steps per second.

crazyflow is not a dependency of quadsitl (jax, mujoco, flax, casadi and a newer scipy). Give it a
virtual environment of its own and run this file twice, once in each:

    python -m venv /tmp/cfvenv && /tmp/cfvenv/bin/pip install crazyflow
    /tmp/cfvenv/bin/python bench/bench_crazyflow.py --crazyflow   # prints crazyflow's figures
    python bench/bench_crazyflow.py                              # prints ours, with the ratio

What is compared: crazyflow's ``Sim`` with first-principles dynamics, its default attitude
controller in the loop (``Control.attitude``, Mellinger) and its RK4 or Euler integrator, float32
(JAX's default), at 1 kHz; ``N`` worlds of one drone, stepped ``steps`` times after one warm-up call
(the compile). Ours: ``sitl.batch`` through ``groundstation.campaign.engine.fly``, the proposed law
at 1 kHz with a 20 ms motor lag and a 5 m/s wind, float64, RK4, metrics as it flies, on one core
(crazyflow uses both). The figure is vehicle-steps per wall second, and per core.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

RESULT = Path(os.environ.get("TMPDIR", "/tmp")) / "quadsitl-crazyflow.json"
CORES = os.cpu_count() or 1


def crazyflow_rates(worlds: list[int], steps: int) -> list[dict]:
    import jax
    from crazyflow.sim import Sim
    from crazyflow.sim.integration import Integrator

    rows = []
    for integrator in (Integrator.rk4, Integrator.euler):
        for n in worlds:
            sim = Sim(n_worlds=n, n_drones=1, integrator=integrator, freq=1000, attitude_freq=1000)
            cmd = jax.numpy.zeros((n, 1, 4))
            cmd = cmd.at[..., 3].set(0.3)  # collective thrust (N), about the Crazyflie's weight
            sim.attitude_control(cmd)
            sim.step(steps)  # compiled here
            jax.block_until_ready(sim.data)
            start = time.perf_counter()
            sim.step(steps)
            jax.block_until_ready(sim.data)
            wall = time.perf_counter() - start
            rate = n * steps / wall
            rows.append({"integrator": str(integrator), "worlds": n, "rate": rate})
            print(f"crazyflow {integrator:>5}: {n:>7,} worlds  {rate / 1e6:6.2f} M vehicle-steps/s", flush=True)
    return rows


def our_rate(flights: int) -> float:
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from bench_campaign import engine_rate

    return max(engine_rate(1000.0, {"k2": 0.2}, flights) for _ in range(2))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--crazyflow", action="store_true", help="run crazyflow (in its own environment)")
    parser.add_argument("--worlds", default="1000,10000,100000", help="crazyflow's world counts")
    parser.add_argument("--steps", type=int, default=200, help="crazyflow steps per timed call")
    parser.add_argument("--flights", type=int, default=200, help="our batched flights")
    args = parser.parse_args()
    if args.crazyflow:
        rows = crazyflow_rates([int(w) for w in args.worlds.split(",")], args.steps)
        RESULT.write_text(json.dumps({"cores": CORES, "rows": rows}))
        print(f"written {RESULT}; now run this file with quadsitl's python")
        return
    if not RESULT.is_file():
        sys.exit(f"bench_crazyflow: no {RESULT}: run this file with --crazyflow in crazyflow's environment first")
    theirs = json.loads(RESULT.read_text())
    ours = our_rate(args.flights)
    print(f"\n{CORES} cores; vehicle-steps per second (per core in brackets)\n")
    print("| simulator | precision, integrator | worlds | rate | per core | ours per core / theirs |")
    print("| --- | --- | --- | --- | --- | --- |")
    m = ours / 1e6
    print(f"| quadsitl engine | float64, RK4, one core | {args.flights} | {m:.2f} M | {m:.2f} M | 1 |")
    for r in theirs["rows"]:
        per_core = r["rate"] / theirs["cores"]
        print(
            f"| crazyflow | float32, {r['integrator']}, {theirs['cores']} cores | {r['worlds']:,} |"
            f" {r['rate'] / 1e6:.2f} M | {per_core / 1e6:.2f} M | {ours / per_core:.2f} |"
        )


if __name__ == "__main__":
    main()
