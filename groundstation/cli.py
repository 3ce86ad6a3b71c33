"""``gcs``: the ground-station command line."""

from __future__ import annotations

import argparse
import json
import math
import sys

from fc.controllers import controller_names
from fc.mixer import SATURATION_POLICIES
from fc.vehicle import VehicleParams

EXIT_OK, EXIT_DIVERGED, EXIT_BAD_INPUT = 0, 1, 2

SIM_EPILOG = """\
examples:
  gcs sim scenarios/roll-45-step.toml
  gcs sim scenarios/roll-45-step.toml --json
  gcs sim scenarios/roll-45-step.toml --plot roll.png --trace roll.csv
  gcs sim scenarios/roll-45-step.toml --rate 500 --gain k2=0.5      # a slower loop needs a softer k2
  gcs sim scenarios/roll-45-step.toml --rate 500 --unchecked         # see the paper's gains fail

The paper's gains (k1 = k2 = k3 = k4 = 4) are continuous-time: on the yaw axis they need a
control rate above 1538 Hz (k2 dt / Jz < 2). A slower --rate with those gains is refused with the
reason; --unchecked flies it anyway so you can watch it diverge.

exit status: 0 flew, 1 flew and diverged (reported with time and cause), 2 bad input.
"""


def _gain(text: str) -> tuple[str, float]:
    name, sep, value = text.partition("=")
    try:
        number = float(value)
    except ValueError:
        number = math.nan
    if not sep or not name or not math.isfinite(number):
        raise argparse.ArgumentTypeError(f"expected NAME=NUMBER (e.g. k2=1.5), got '{text}'")
    return name.strip(), number


def _rate(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"expected a positive rate in Hz, got '{text}'")
    return value


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gcs",
        description="Ground station of quadsitl: fly the paper's quadcopter and its controllers.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    sim = sub.add_parser(
        "sim",
        help="fly a scenario file in process (no network), print metrics",
        description="Fly a scenario file in process: the plant and the flight controller in lockstep,"
        " no network, deterministic. Prints a table per channel (or JSON) with the wall time"
        " and real-time factor.",
        epilog=SIM_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sim.add_argument("scenario", help="scenario TOML file (see scenarios/ and DESIGN.md)")
    sim.add_argument(
        "--controller", default="proposed", choices=controller_names(), help="control law (default: proposed)"
    )
    sim.add_argument("--rate", type=_rate, default=None, metavar="HZ", help="control loop rate in Hz (default: 4000)")
    sim.add_argument(
        "--plant-rate",
        type=_rate,
        default=None,
        metavar="HZ",
        help="physics rate in Hz, a whole multiple of --rate (default: --rate, at least 1000)",
    )
    sim.add_argument(
        "--gain",
        type=_gain,
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="override a controller gain, e.g. k2=1.5 (repeatable); proposed: k1 k2 k3 k4",
    )
    sim.add_argument("--vehicle", metavar="FILE", help="TOML file overriding Table 1 (e.g. vehicles/jz-corrected.toml)")
    sim.add_argument(
        "--saturation",
        choices=tuple(SATURATION_POLICIES),
        default="prioritised",
        help="mixer policy when the rotors saturate (default: prioritised: thrust, then roll/pitch, then yaw)",
    )
    sim.add_argument("--ground", action="store_true", help="add a flat ground at z = 0 (off: the paper's runs)")
    sim.add_argument(
        "--unchecked", action="store_true", help="fly even if the gains break the sampled-data bound at this rate"
    )
    sim.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    sim.add_argument("--trace", metavar="CSV", help="write every control tick to a CSV file")
    sim.add_argument("--plot", metavar="PNG", help="write a plot of the flight to a PNG file")
    sim.set_defaults(handler=_cmd_sim)

    paper = sub.add_parser(
        "paper",
        help="reproduce the paper's Tables 2-4 and Figures 3-8, and go beyond them",
        description="Fly every scenario of the paper with every controller (in process, on every core),"
        " and write the tables beside the paper's numbers, the figures, a verdict on each of the paper's"
        " claims, a convergence check at twice the rate, the mixer's saturation policies, a sampled-data"
        " study (100 Hz to 4 kHz, with and without motor lag) and corner poses (a flip through pitch 90 deg).",
        epilog="example:\n  gcs paper --out docs      # writes docs/paper-reproduction.md and docs/paper-figures/",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    paper.add_argument("--out", required=True, metavar="DIR", help="folder for the report, figures and JSON")
    paper.add_argument("--json", action="store_true", help="also print every run's metrics and the tables as JSON")
    paper.add_argument("--jobs", type=int, default=None, metavar="N", help="parallel flights (default: every core)")
    paper.set_defaults(handler=_cmd_paper)

    calibrate = sub.add_parser(
        "calibrate",
        help="fit Nonlinear1's LQR weights and Nonlinear3's gamma to the paper's Table 2",
        description="Fit the three numbers the paper does not give (Nonlinear1's attitude and altitude LQR"
        " weights, Nonlinear3's gamma) to Table 2's settling times, and write them to"
        " fc/data/calibration.toml with the targets and what was reached.",
    )
    calibrate.set_defaults(handler=_cmd_calibrate)
    return parser


def _cmd_paper(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    from groundstation.paper import SCENARIO_DIR
    from groundstation.paper_document import write_reproduction
    from groundstation.reproduction import plan, run_all

    if args.jobs is not None and args.jobs < 1:
        raise ValueError(f"--jobs {args.jobs} must be at least 1")
    if not SCENARIO_DIR.is_dir():
        raise ValueError(f"the paper's scenarios are not at {SCENARIO_DIR}; run from a checkout (pip install -e .)")
    out = Path(args.out)
    _check_writable(str(out / ".write-test"))
    (out / ".write-test").unlink()
    start = time.perf_counter()
    outcomes = run_all(plan(), jobs=args.jobs)
    data = write_reproduction(outcomes, out, time.perf_counter() - start, f"gcs paper --out {args.out}")
    print(
        f"written: {out / 'paper-reproduction.md'}, {out / 'paper-figures'}/, {out / 'paper-results.json'}"
        f" ({time.perf_counter() - start:.0f} s)",
        file=sys.stderr,
    )
    if args.json:
        print(json.dumps(data))
    return EXIT_OK


def _cmd_calibrate(args: argparse.Namespace) -> int:
    from groundstation.calibrate import calibrate

    calibrate()
    return EXIT_OK


def _cmd_sim(args: argparse.Namespace) -> int:
    from groundstation.scenario import load_scenario
    from groundstation.sim import DEFAULT_RATE_HZ, SimConfig, simulate

    scenario = load_scenario(args.scenario)
    vehicle = VehicleParams.from_toml(args.vehicle) if args.vehicle else VehicleParams()
    config = SimConfig(
        controller=args.controller,
        rate_hz=args.rate or DEFAULT_RATE_HZ,
        plant_rate_hz=args.plant_rate,
        vehicle=vehicle,
        gains=dict(args.gain),
        saturation=args.saturation,
        ground=args.ground,
        check_gains=not args.unchecked,
    )
    for path in (args.trace, args.plot):
        if path:
            _check_writable(path)
    result = simulate(scenario, config)
    if args.trace:
        from groundstation.sim import write_trace

        write_trace(result, args.trace)
    if args.plot:
        from groundstation.plots import plot_flight

        plot_flight(result, args.plot)
    if args.json:
        print(json.dumps(result.to_json()))
    else:
        from groundstation.report import sim_summary

        print(sim_summary(result))
        for what, path in (("trace", args.trace), ("plot", args.plot)):
            if path:
                print(f"{what} written to {path}")
    return EXIT_DIVERGED if result.record.diverged else EXIT_OK


def _check_writable(path: str) -> None:
    """Fail before a long run, not after it, when an output file cannot be written."""
    import os

    try:
        parent = os.path.dirname(path)
        if parent and not os.path.isdir(parent) and path.endswith(".write-test"):
            os.makedirs(parent, exist_ok=True)
        with open(path, "a", encoding="utf-8"):
            pass
    except OSError as exc:
        raise ValueError(f"cannot write {path}: {exc.strerror}") from None


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.handler(args)
    except ValueError as exc:  # ScenarioError, GainError, bad vehicle file, bad rates
        print(f"gcs {args.command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
