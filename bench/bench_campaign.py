"""Speed of the batched engine (sitl.batch) against the gcs sim path, and of gcs campaign end to end.

    python bench/bench_campaign.py [--flights 200] [--workers 2] [--campaign-flights 3200]

1. The proposed law flies the 45 deg roll step with a 20 ms motor lag and a 5 m/s wind, at 1 kHz
   (fc's real-time gains, k2 = 0.2: the paper's k2 = 4 needs 1.54 kHz on the yaw axis) and at the
   paper's 4 kHz: batched (one call, many vehicles) and through the gcs sim path (sitl.lockstep.fly
   with fc.control.flight_controller, one flight per call). Vehicle-steps per second on one core, and
   their ratio. The engine's figure is the median of five runs.
2. fc's realistic profile (sensor noise, fc's estimator in the loop) at fc's 250 Hz control and
   1 kHz plant, against the same flights on the truth (target, issue 17: 2 M vehicle-steps/s).
3. The same law written as a user would (``bench/user_proposed.py``, on the controller contract
   with its views) against the built-in one, in the engine at 4 kHz: the user's law's speed as a
   fraction of the built-in's (target: at least 80 %).
4. gcs campaign end to end (Dask workers, draws, metrics, Parquet, summary, report) on a campaign
   of the proposed law at 4 kHz: vehicle-steps per second per worker.
5. A position scenario (the 10 m north step: fc's position loop over the law, north and east
   judged) against the roll step, the same law and air, at fc's 250 Hz over a 1 kHz plant and at
   1 kHz over 1 kHz (the loop runs every control tick): its speed as a fraction of the attitude
   scenario's (target, issue 23: at least 80 %). ``--only position`` runs this part alone.
6. ``--only first-run`` (not part of the default run): campaigns/fc-realistic.toml with numba's
   kernel cache emptied, then warm, ``--pairs`` times: the share of a first run spent compiling
   (target, issue 25: at most a third). It empties this checkout's kernel cache.
7. ``--only cold-sensing`` (not part of the default run): ``--campaign-flights`` at each of
   ``--rates`` (fc's 250 Hz over 1 kHz, 1 kHz, 2 kHz) on the truth and on fc's realistic sensing,
   each from numba's cache emptied, then warm: realistic over ideal end to end, as issue 25's user
   measured it (target: at least half, at any control rate). It empties the cache.

Targets (issue 10): 2 M vehicle-steps/s per core in the engine, 1.5 M per core end to end;
(issue 16) a user's law as heavy as the proposed one at 80 % of the built-in's speed or more;
(issue 23) a position scenario at 80 % of an attitude scenario's speed or more.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from fc.control.controllers import make_controller
from fc.control.flight_controller import FlightController
from fc.control.gains import GainError
from fc.model.signals import hover_state
from fc.model.vehicle import VehicleParams
from groundstation.campaign.engine import fly
from groundstation.scenario import load_scenario
from sitl.batch.layout import A_MEAN_N, AIR_SIZE
from sitl.lockstep import fly as fly_lockstep
from sitl.plant import Plant

ROOT = Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "roll-45-step.toml"
POSITION_SCENARIO = ROOT / "scenarios" / "north-10m-step.toml"
USER_LAW = ROOT / "bench" / "user_proposed.py"
WIND_MPS = 5.0
REPEATS = 5
"""The engine's figure is the median of this many runs: this VM's speed wanders by +-20 % from
one minute to the next."""


def engine_rate(
    rate: float,
    gains: dict,
    flights: int,
    law: str = "proposed",
    profile: str = "ideal",
    plant_rate: float | None = None,
    scenario: Path = SCENARIO,
) -> float:
    s = load_scenario(scenario)
    v = VehicleParams(motor_tau=0.02)
    air = np.zeros((flights, AIR_SIZE))
    air[:, A_MEAN_N] = WIND_MPS
    seeds = np.arange(flights, dtype=np.int64)
    options = {"gains": gains, "profile": profile, "plant_rate_hz": plant_rate}
    fly(s, law, v, [v], rate, air=air[:1], noise_seeds=seeds[:1], **options)  # compiled (or loaded) first
    rates = []
    for _ in range(REPEATS):
        start = time.perf_counter()
        result = fly(s, law, v, [v] * flights, rate, air=air, noise_seeds=seeds, **options)
        rates.append(result.vehicle_steps / (time.perf_counter() - start))
    return float(np.median(rates))


def user_law_ratio(flights: int) -> tuple[float, float]:
    """The built-in proposed law and the user's copy, alternated so that a slow minute of the VM
    weighs on both alike; the medians of REPEATS pairs."""
    built_in, user = [], []
    for _ in range(3):
        built_in.append(engine_rate(4000.0, {}, flights))
        user.append(engine_rate(4000.0, {}, flights, law=str(USER_LAW)))
    return float(np.median(built_in)), float(np.median(user))


def position_ratio(rate: float, plant_rate: float, flights: int) -> tuple[float, float]:
    """The roll step and the north step, alternated (a slow minute of the VM weighs on both); the
    medians of three pairs."""
    attitude, position = [], []
    for _ in range(3):
        attitude.append(engine_rate(rate, {"k2": 0.2}, flights, plant_rate=plant_rate))
        position.append(engine_rate(rate, {"k2": 0.2}, flights, plant_rate=plant_rate, scenario=POSITION_SCENARIO))
    return float(np.median(attitude)), float(np.median(position))


def report_position(flights: int) -> None:
    print("\n| control / plant rate | roll step (attitude) | north step (position loop) | position / attitude |")
    print("| --- | --- | --- | --- |")
    for rate, plant_rate in ((250.0, 1000.0), (1000.0, 1000.0)):
        attitude, position = position_ratio(rate, plant_rate, flights)
        print(f"| {rate:g} / {plant_rate:g} Hz | {attitude / 1e6:.2f} M vehicle-steps/s | {position / 1e6:.2f} M"
              f" | {100 * position / attitude:.0f} % |")  # fmt: skip


def sim_path_rate(rate: float, gains: dict, flights: int) -> float:
    s = load_scenario(SCENARIO)
    v = VehicleParams(motor_tau=0.02)
    setpoints = s.setpoints(rate)

    def one() -> int:
        fc = FlightController(make_controller("proposed", v, rate, **gains), v, rate)
        plant = Plant(v, rate, ground=False, state=hover_state(s.initial_altitude))
        plant._vp = v.as_array(wind=(WIND_MPS, 0.0, 0.0))  # the same air as the batched flights
        return len(fly_lockstep(plant, fc, setpoints).t)

    one()  # compiled (or loaded) before timing
    steps = 0
    start = time.perf_counter()
    for _ in range(flights):
        steps += one()
    return steps / (time.perf_counter() - start)


CAMPAIGN = """name = "bench"
scenarios = ["{scenario}"]
controllers = ["proposed"]
levels = [0.2]
samples = {samples}
seed = 3
rate_hz = 4000
[uncertainty]
mass = 1.0
inertia = 1.0
drag = 1.0
[wind]
mean_mps = 10.0
turbulence = "dryden"
gust_mps = 6.0
"""


def _paper_gains_fly(rate: float) -> bool:
    """Whether the proposed law's paper gains are stable sampled at ``rate`` (fc.control.gains)."""
    try:
        make_controller("proposed", VehicleParams(), rate).check_rate(rate)
    except GainError:
        return False
    return True


def campaign_rate(
    samples: int, workers: int, rate: float = 4000.0, profile: str = "ideal", plant_rate: float | None = None
) -> tuple[float, float, int]:
    """Vehicle-steps per second per worker of ``gcs campaign`` on the bench campaign, its wall time
    and its vehicle-steps. Where the paper's gains cannot fly the rate (fc.control.gains refuses
    them: under 1.54 kHz, PAPER_NOTES section 3) it flies fc's real-time gains; over a
    ``plant_rate`` plant when one is given."""
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.toml"
        top = f'rate_hz = {rate:g}\nprofile = "{profile}"'  # before the first table, where the keys are the campaign's
        if plant_rate is not None:
            top += f"\nplant_rate_hz = {plant_rate:g}"
        if not _paper_gains_fly(rate):
            top += '\ngain_set = "realtime"'
        path.write_text(CAMPAIGN.format(scenario=SCENARIO, samples=samples).replace("rate_hz = 4000", top))
        start = time.perf_counter()
        cmd = [sys.executable, "-m", "groundstation.cli", "campaign", str(path), "--out", str(Path(tmp) / "out")]
        out = subprocess.run(
            [*cmd, "--workers", str(workers), "--json"],
            capture_output=True,
            text=True,
            check=True,
        )
        wall = time.perf_counter() - start
        doc = json.loads(out.stdout)
    return doc["vehicle_steps"] / wall / workers, wall, doc["vehicle_steps"]


def report_sensing(flights: int, campaign_flights: int, workers: int) -> None:
    """Issue 25: fc's realistic profile (its EKF in the loop) against the same flights on the truth,
    in the engine at several control rates and end to end at 2 kHz (the paper's gains need 1.5 kHz
    or more), each pair alternated and each campaign run once before it is timed (numba's cache
    warm: the first run's compiling is another figure, docs/campaigns.md)."""
    print("\n| control / plant rate | truth (ideal) | realistic (fc's EKF) | realistic / ideal |")
    print("| --- | --- | --- | --- |")
    for rate, plant_rate, gains in ((250.0, 1000.0, {"k2": 0.2}), (1000.0, None, {"k2": 0.2}), (2000.0, None, {}),
                                    (4000.0, None, {})):  # fmt: skip
        ideal = engine_rate(rate, gains, flights, plant_rate=plant_rate)
        real = engine_rate(rate, gains, flights, profile="realistic", plant_rate=plant_rate)
        plant = f"{plant_rate:g}" if plant_rate else f"{rate:g}"
        print(f"| {rate:g} / {plant} Hz (engine, one core) | {ideal / 1e6:.2f} M vehicle-steps/s | {real / 1e6:.2f} M"
              f" | {real / ideal:.2f}x |")  # fmt: skip
    rates = {}
    for profile in ("ideal", "realistic"):
        campaign_rate(max(workers, campaign_flights // 20), workers, 2000.0, profile)  # compiled (or loaded) first
        rates[profile] = campaign_rate(campaign_flights, workers, 2000.0, profile)
    ideal, real = rates["ideal"], rates["realistic"]
    print(f"| 2000 Hz, gcs campaign end to end ({campaign_flights:,} flights, {workers} workers) |"
          f" {ideal[0] / 1e6:.2f} M per worker ({ideal[1]:.1f} s) | {real[0] / 1e6:.2f} M ({real[1]:.1f} s) |"
          f" {real[0] / ideal[0]:.2f}x |")  # fmt: skip


FIRST_RUN_CAMPAIGN = ROOT / "campaigns" / "fc-realistic.toml"


def first_run_pair(workers: int) -> tuple[float, float]:
    """Wall seconds of ``gcs campaign FIRST_RUN_CAMPAIGN`` with numba's kernel cache emptied, then
    again with it warm (the whole command each time, from a process of its own)."""
    import shutil

    from fc.kernels import jit

    walls = []
    for cold in (True, False):
        if cold:
            shutil.rmtree(jit.cache_root("jit"), ignore_errors=True)
        with tempfile.TemporaryDirectory() as tmp:
            cmd = [sys.executable, "-m", "groundstation.cli", "campaign", str(FIRST_RUN_CAMPAIGN), "--out", tmp]
            start = time.perf_counter()
            subprocess.run([*cmd, "--workers", str(workers)], capture_output=True, text=True, check=True)
            walls.append(time.perf_counter() - start)
    return walls[0], walls[1]


def report_cold_end_to_end(flights: int, workers: int, rates: list[tuple[float, float | None]]) -> None:
    """Issue 25, as its user tried it: the same campaign at each control (and plant) rate on the
    truth (ideal) and on fc's realistic sensing, each from numba's cache emptied, then each again
    warm: vehicle-steps per second per worker, and realistic over ideal, cold and warm."""
    import shutil

    from fc.kernels import jit

    print(f"\n{flights:,} flights, {workers} workers: ideal and realistic, numba's cache emptied, then warm")
    print("| control / plant rate | numba's cache | ideal | realistic | realistic / ideal |")
    print("| --- | --- | --- | --- | --- |")
    for rate, plant_rate in rates:
        for cold in (True, False):
            figures = {}
            for profile in ("ideal", "realistic"):
                if cold:
                    shutil.rmtree(jit.cache_root("jit"), ignore_errors=True)
                figures[profile] = campaign_rate(flights, workers, rate, profile, plant_rate)
            ideal, real = figures["ideal"], figures["realistic"]
            print(f"| {rate:g} / {plant_rate or rate:g} Hz | {'emptied' if cold else 'warm'} |"
                  f" {ideal[0] / 1e6:.2f} M per worker ({ideal[1]:.1f} s) |"
                  f" {real[0] / 1e6:.2f} M ({real[1]:.1f} s) | {real[0] / ideal[0]:.2f}x |", flush=True)  # fmt: skip


def _rates(text: str) -> list[tuple[float, float | None]]:
    """``250/1000,1000,2000`` -> [(250, 1000), (1000, None), (2000, None)]: control / plant rates."""
    out = []
    for item in text.split(","):
        control, _, plant = item.strip().partition("/")
        try:
            out.append((float(control), float(plant) if plant else None))
        except ValueError:
            raise argparse.ArgumentTypeError(f"{item!r}: want CONTROL or CONTROL/PLANT in Hz, as 250/1000") from None
    return out


def report_first_run(pairs: int, workers: int) -> None:
    """Issue 25: a first campaign's compiling, as a share of its wall time (cold minus warm over
    cold), pair by pair and of the pairs' means."""
    print(f"\n{FIRST_RUN_CAMPAIGN.relative_to(ROOT)}, {workers} workers: first run (numba's cache emptied), then again")
    print("| pair | first run | second run | compiling, share of the first run |")
    print("| --- | --- | --- | --- |")
    runs = []
    for i in range(pairs):
        cold, warm = first_run_pair(workers)
        runs.append((cold, warm))
        print(f"| {i + 1} | {cold:.1f} s | {warm:.1f} s | {100 * (cold - warm) / cold:.0f} % |", flush=True)
    cold, warm = (float(np.mean(column)) for column in zip(*runs, strict=True))
    print(f"| means | {cold:.1f} s | {warm:.1f} s | {100 * (cold - warm) / cold:.0f} % (target: at most 33 %) |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--flights", type=int, default=200, help="batched flights per rate (default 200)")
    parser.add_argument("--workers", type=int, default=2, help="gcs campaign workers (default 2)")
    parser.add_argument(
        "--campaign-flights",
        type=int,
        default=3200,
        help="flights of the end-to-end campaign (default 3200: 128 M vehicle-steps, about a minute,"
        " so that the cluster's start-up weighs as it does on a real campaign)",
    )
    parser.add_argument(
        "--only",
        choices=["position", "sensing", "first-run", "cold-sensing"],
        help="run one part alone: position (part 5), sensing (fc's realistic profile against the truth at"
        " 250 Hz-4 kHz, and a 2 kHz campaign end to end: issue 25), first-run (fc-realistic.toml with numba's"
        " kernel cache emptied, then warm, --pairs times: its compiling's share; it empties this checkout's"
        " kernel cache), cold-sensing (--campaign-flights at each of --rates on the truth and on fc's realistic"
        " sensing, each from numba's cache emptied, then warm: realistic over ideal end to end; it empties the cache)",
    )
    parser.add_argument("--pairs", type=int, default=2, help="first-run: cold and warm pairs (default 2)")
    parser.add_argument(
        "--rates",
        type=_rates,
        default=_rates("250/1000,1000,2000"),
        help="cold-sensing: control rates, each with its plant's after a slash (default 250/1000,1000,2000:"
        " fc's, 1 kHz, and the paper's gains at 2 kHz; under 1.5 kHz fc's real-time gains fly)",
    )
    args = parser.parse_args()
    if args.only == "first-run":
        report_first_run(args.pairs, args.workers)
        return
    if args.only == "cold-sensing":
        report_cold_end_to_end(args.campaign_flights, args.workers, args.rates)
        return
    if args.only == "sensing":
        print("the proposed law, 20 ms motor lag, 5 m/s wind (the campaign: level 0.2, Dryden turbulence, a gust)")
        report_sensing(args.flights, args.campaign_flights, args.workers)
        return
    if args.only == "position":
        print("the proposed law (k2 = 0.2), 20 ms motor lag, 5 m/s wind; one core")
        report_position(args.flights)
        return
    print("flights of the 45 deg roll step, proposed law, 20 ms motor lag, 5 m/s wind; one core\n")
    print("| control rate | batched engine | gcs sim path | ratio |")
    print("| --- | --- | --- | --- |")
    for rate, gains in ((1000.0, {"k2": 0.2}), (4000.0, {})):
        batched = engine_rate(rate, gains, args.flights)
        single = sim_path_rate(rate, gains, max(2, args.flights // 40))
        print(
            f"| {rate:g} Hz | {batched / 1e6:.2f} M vehicle-steps/s | {single / 1e6:.3f} M | {batched / single:.1f}x |"
        )
    realistic = engine_rate(250.0, {"k2": 0.2}, args.flights, profile="realistic", plant_rate=1000.0)
    ideal = engine_rate(250.0, {"k2": 0.2}, args.flights, plant_rate=1000.0)
    print(
        f"\nfc's realistic profile in the engine (noisy IMU, baro, GPS velocity, fc's estimator in the loop;"
        f" 250 Hz control, 1 kHz plant): {realistic / 1e6:.2f} M vehicle-steps/s; the same flights on the truth:"
        f" {ideal / 1e6:.2f} M; sensing at {100 * realistic / ideal:.0f} % of the ideal speed (target: 2 M)"
    )
    built_in, user = user_law_ratio(args.flights)
    print(
        f"\nthe proposed law at 4 kHz, built in: {built_in / 1e6:.2f} M vehicle-steps/s; written as a user's file"
        f" ({USER_LAW.relative_to(ROOT)}): {user / 1e6:.2f} M; the user's law at {100 * user / built_in:.0f} %"
        " of the built-in's speed"
    )
    per_worker, wall, steps = campaign_rate(args.campaign_flights, args.workers)
    print(
        f"\ngcs campaign end to end ({args.campaign_flights} flights at 4 kHz, {args.workers} workers, Dask, draws,"
        f" metrics, Parquet, report): {steps:,} vehicle-steps in {wall:.1f} s wall,"
        f" {per_worker / 1e6:.2f} M vehicle-steps/s per worker"
    )
    report_position(args.flights)


if __name__ == "__main__":
    main()
