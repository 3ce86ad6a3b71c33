"""The lab's commands: gcs sim, check-controller, paper, calibrate and campaign (no MAVLink)."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from fc.control.controllers import controller_names
from fc.control.mixer import SATURATION_POLICIES
from fc.model.vehicle import VehicleParams
from fc.process.inputs import controller_argument, positive_number
from fc.process.profiles import profile_names
from groundstation.cli.common import EXIT_DIVERGED, EXIT_OK, check_writable

SIM_EPILOG = """\
examples:
  gcs sim scenarios/roll-45-step.toml
  gcs sim scenarios/roll-45-step.toml --json
  gcs sim scenarios/roll-45-step.toml --plot roll.png --trace roll.csv
  gcs sim scenarios/roll-45-step.toml --rate 500 --gain k2=0.5      # a slower loop needs a softer k2
  gcs sim scenarios/roll-45-step.toml --rate 500 --unchecked         # see the paper's gains fail

  gcs sim scenarios/roll-45-step.toml --profile realistic --seed 3   # what fc flies, in process
  gcs sim scenarios/roll-45-step.toml --params fc.params --json      # fc's parameter file
  gcs sim scenarios/north-10m-step.toml --profile ideal              # a place: fc's position loop

The paper's gains (k1 = k2 = k3 = k4 = 4) are continuous-time: on the yaw axis they need a
control rate above 1538 Hz (k2 dt / Jz < 2). A slower --rate with those gains is refused with the
reason; --unchecked flies it anyway so you can watch it diverge.

With --profile or --params, gcs sim flies what fc flies instead: fc's autopilot with fc's
parameters (defaults, then --params FILE, then --controller, --rate, --gain), on its estimator
in the realistic profiles, against sitl's plant with the profile's sensors, motor lag and
latency, seeded by --seed. The flight is gcs fly's (arm, take off, GUIDED, settle, the
scenario's setpoints as MAVLink messages) and is judged as gcs fly judges it, from the
telemetry; the same flight as `gcs fly` against `fc --lockstep` with the same profile, seed and
parameters, without the wire. --trace then holds the truth and the autopilot's setpoint. A
scenario with north and east channels (metres from its start) flies only this way: fc's
position loop makes its tilt.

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


def add_commands(sub) -> None:
    """sim, check-controller, paper and calibrate."""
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
        "--controller",
        default=None,
        type=controller_argument,
        metavar="NAME|FILE",
        help=f"control law: {', '.join(controller_names())}, a .py file of your own, or package.module[:NAME]"
        " (docs/controllers.md; default: proposed; with --params, the file's FC_CTRL)",
    )
    sim.add_argument(
        "--rate", type=positive_number, default=None, metavar="HZ", help="control loop rate in Hz (default: 4000)"
    )
    sim.add_argument(
        "--plant-rate",
        type=positive_number,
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
    fc_mode = sim.add_argument_group("fly what fc flies (see below)")
    fc_mode.add_argument(
        "--profile",
        metavar="NAME|FILE",
        help=f"sensor and actuator timing, as fc --profile: {', '.join(profile_names())}",
    )
    fc_mode.add_argument("--params", metavar="FILE", help="fc's parameter file (NAME VALUE lines); read, not written")
    fc_mode.add_argument("--seed", type=int, default=None, help="sensor noise seed, as fc --seed (default 0)")
    fc_mode.add_argument(
        "--start-altitude", type=positive_number, default=None, metavar="M", help="as gcs fly (default 2 m)"
    )
    fc_mode.add_argument("--tlog", metavar="FILE", help="write the simulated MAVLink link to a tlog, as gcs fly --tlog")
    sim.set_defaults(handler=_cmd_sim)

    check = sub.add_parser(
        "check-controller",
        help="fly a control law through every path (in process, batched, fc over MAVLink) and compare",
        description="Fly one scenario with a control law (a name, a .py file, package.module[:NAME]) in"
        " process (gcs sim), in the batched engine of campaigns, in fc's autopilot in process (gcs sim"
        " --profile ideal) and in `fc --lockstep --controller LAW` over MAVLink (gcs fly), and print"
        " the four sets of metrics side by side. In process and batched must agree to 1e-9; fc over"
        " MAVLink and in process to 1 % on the commanded channels. Exit 0 when both agree, 1 when"
        " one does not, 2 for a law that cannot fly (docs/controllers.md).",
    )
    check.add_argument("controller", metavar="LAW", help="a law: a name, a .py file, or package.module[:NAME]")
    check.add_argument(
        "--scenario", metavar="FILE", help="scenario TOML file (default: a 20 deg roll step and a 2 m climb, 8 s)"
    )
    check.add_argument(
        "--rate",
        type=positive_number,
        default=4000.0,
        metavar="HZ",
        help="control rate of the in-process and batched flights (default 4000; fc flies its FC_RATE_HZ)",
    )
    check.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    check.set_defaults(handler=_cmd_check_controller)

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
    paper.add_argument(
        "--controller",
        type=controller_argument,
        action="append",
        default=[],
        metavar="FILE",
        help="a law of yours (a .py file, package.module[:NAME]) flown beside the paper's four in every"
        " table and figure (repeatable; docs/controllers.md)",
    )
    paper.set_defaults(handler=_cmd_paper)

    calibrate = sub.add_parser(
        "calibrate",
        help="fit Nonlinear1's LQR weights and Nonlinear3's gamma to the paper's Table 2",
        description="Fit the three numbers the paper does not give (Nonlinear1's attitude and altitude LQR"
        " weights, Nonlinear3's gamma) to Table 2's settling times, and write them to"
        " fc/data/calibration.toml with the targets and what was reached.",
    )
    calibrate.set_defaults(handler=_cmd_calibrate)


def add_campaign(sub) -> None:
    campaign = sub.add_parser(
        "campaign",
        help="many flights under model error and wind, batched, on a Dask cluster (local by default)",
        description="Fly every scenario x controller x uncertainty level x sample of a campaign file"
        " (DESIGN.md, 'Campaign files'): each flight draws the plant's truth and its air, the"
        " controllers keep the nominal vehicle. Writes DIR/flights.parquet (one row per flight),"
        " DIR/summary.json and DIR/robustness.md with its figures.",
        epilog="examples:\n"
        "  gcs campaign campaigns/robustness.toml --out docs/robustness\n"
        "  gcs campaign campaigns/robustness.toml --out results --workers 1 --resume\n"
        "  gcs campaign campaigns/robustness.toml --scheduler tcp://10.0.0.5:8786 --out results\n"
        "  gcs campaign campaigns/robustness.toml --flight 4711 --plot f.png --trace f.csv\n"
        "  gcs campaign campaigns/position-gusts.toml --out results   # fc's position loop over each law\n"
        "docs/campaigns.md: the file format, the results, clusters. A scenario with north or east\n"
        "flies fc's position loop (docs/navigation.md).",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    campaign.add_argument("file", help="campaign TOML file (see campaigns/)")
    campaign.add_argument("--out", metavar="DIR", help="folder for the results (refused if another campaign's)")
    campaign.add_argument(
        "--workers", type=int, default=None, metavar="N", help="local Dask workers (default: one per core)"
    )
    campaign.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="run on an existing Dask cluster (tcp://HOST:8786) whose workers have quadsitl",
    )
    campaign.add_argument("--resume", action="store_true", help="skip the batches already written to DIR")
    campaign.add_argument(
        "--batch-timeout",
        type=positive_number,
        default=None,
        metavar="S",
        help="stop a batch still flying after S seconds (a tick that never returns) and fly on without it"
        " (default: five times what the batch should take on a slow worker, at least 60 s)",
    )
    campaign.add_argument("--json", action="store_true", help="print the summary (or the flight) as JSON")
    campaign.add_argument("--flight", type=int, default=None, metavar="ID", help="fly this one flight again, alone")
    campaign.add_argument("--plot", metavar="PNG", help="with --flight: a plot of it")
    campaign.add_argument("--trace", metavar="CSV", help="with --flight: every control tick of it")
    campaign.set_defaults(handler=_cmd_campaign)


def _cmd_paper(args: argparse.Namespace) -> int:

    from fc.control.law_loader import load_law
    from groundstation.paper.document import write_reproduction
    from groundstation.paper.numbers import SCENARIO_DIR
    from groundstation.paper.reproduction import plan, run_all

    if args.jobs is not None and args.jobs < 1:
        raise ValueError(f"--jobs {args.jobs} must be at least 1")
    if not SCENARIO_DIR.is_dir():
        raise ValueError(f"the paper's scenarios are not at {SCENARIO_DIR}; run from a checkout (pip install -e .)")
    out = Path(args.out)
    check_writable(str(out / ".write-test"))
    (out / ".write-test").unlink()
    start = time.perf_counter()
    from groundstation.paper.numbers import CONTROLLERS

    extra = [load_law(c).spec for c in args.controller]  # a law that cannot fly: one line, exit 2, now
    outcomes = run_all(plan(controllers=(*CONTROLLERS, *extra)), jobs=args.jobs)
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
    from groundstation.paper.calibrate import calibrate

    calibrate()
    return EXIT_OK


def _cmd_check_controller(args: argparse.Namespace) -> int:
    from groundstation.check_controller import check_controller, format_table

    def say(line: str) -> None:
        print(f"gcs check-controller: {line}", file=sys.stderr, flush=True)

    result = check_controller(args.controller, args.scenario, args.rate, say=say)
    print(json.dumps(result.to_json()) if args.json else format_table(result))
    return EXIT_OK if result.ok else EXIT_DIVERGED


def _cmd_sim(args: argparse.Namespace) -> int:
    from groundstation.scenario import load_scenario
    from groundstation.sim import DEFAULT_RATE_HZ, SimConfig, simulate

    scenario = load_scenario(args.scenario)
    vehicle = VehicleParams.from_toml(args.vehicle) if args.vehicle else VehicleParams()
    if args.profile is not None or args.params is not None:
        return _cmd_sim_fc(args, scenario, vehicle)
    for flag, given in (
        ("--seed", args.seed is not None),
        ("--start-altitude", args.start_altitude),
        ("--tlog", args.tlog),
    ):
        if given:
            raise ValueError(f"{flag} goes with --profile or --params (flying what fc flies)")
    config = SimConfig(
        controller=args.controller or "proposed",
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
            check_writable(path)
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


def _cmd_sim_fc(args: argparse.Namespace, scenario, vehicle: VehicleParams) -> int:
    """gcs sim --profile / --params: fc's autopilot and sitl's plant, in process."""
    from groundstation.sim import FcSimConfig, simulate_fc, write_table

    for flag, given in (
        ("--plant-rate", args.plant_rate is not None),
        ("--saturation", args.saturation != "prioritised"),
        ("--ground", args.ground),
        ("--unchecked", args.unchecked),
    ):
        if given:
            raise ValueError(
                f"{flag} does not go with --profile/--params: fc flies the profile's physics rate, with its own checks"
            )
    from fc.process.profiles import load_profile

    profile = load_profile(args.profile or "ideal")  # a bad name or file: one line, before anything flies
    for path in (args.trace, args.plot, args.tlog):
        if path:
            check_writable(path)
    config = FcSimConfig(
        profile=args.profile or "ideal",
        seed=args.seed or 0,
        params=args.params,
        controller=args.controller,
        rate_hz=args.rate,
        gains=dict(args.gain),
        vehicle=vehicle,
        start_altitude=args.start_altitude,
    )
    say = (lambda line: print(line, file=sys.stderr)) if args.json else print
    result = simulate_fc(scenario, config, say=say)
    data = result.report
    if args.trace:
        write_table(result.trace, args.trace)
    if args.tlog:
        from fc.process.link import tlog_record

        with open(args.tlog, "ab") as f:
            f.writelines(tlog_record(m.get_msgbuf(), stamp) for stamp, m in result.recording)
    if args.plot:
        from groundstation.plots import plot_telemetry

        title = f"{scenario.name}: gcs sim, profile {profile.name} ({data.get('controller')})"
        plot_telemetry(result.recording, args.plot, title=title, position=scenario.flies_position)
    if args.json:
        print(json.dumps(data))
    else:
        from groundstation.report import flight_summary

        print(flight_summary(data))
        for what, path in (("trace", args.trace), ("plot", args.plot), ("tlog", args.tlog)):
            if path:
                print(f"{what} written to {path}")
    return EXIT_DIVERGED if data["diverged"] else EXIT_OK


def _cmd_campaign(args: argparse.Namespace) -> int:
    from groundstation.campaign.command import campaign_command

    if (args.plot or args.trace) and args.flight is None:
        raise ValueError("--plot and --trace go with --flight ID")
    return campaign_command(args)
