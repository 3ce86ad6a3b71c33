"""``gcs``: the ground-station command line."""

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
from fc.process.inputs import controller_argument, positive_number, signing_key, system_id
from fc.process.profiles import profile_names

EXIT_OK, EXIT_DIVERGED, EXIT_BAD_INPUT = 0, 1, 2

SIM_EPILOG = """\
examples:
  gcs sim scenarios/roll-45-step.toml
  gcs sim scenarios/roll-45-step.toml --json
  gcs sim scenarios/roll-45-step.toml --plot roll.png --trace roll.csv
  gcs sim scenarios/roll-45-step.toml --rate 500 --gain k2=0.5      # a slower loop needs a softer k2
  gcs sim scenarios/roll-45-step.toml --rate 500 --unchecked         # see the paper's gains fail

  gcs sim scenarios/roll-45-step.toml --profile realistic --seed 3   # what fc flies, in process
  gcs sim scenarios/roll-45-step.toml --params fc.params --json      # fc's parameter file

The paper's gains (k1 = k2 = k3 = k4 = 4) are continuous-time: on the yaw axis they need a
control rate above 1538 Hz (k2 dt / Jz < 2). A slower --rate with those gains is refused with the
reason; --unchecked flies it anyway so you can watch it diverge.

With --profile or --params, gcs sim flies what fc flies instead: fc's autopilot with fc's
parameters (defaults, then --params FILE, then --controller, --rate, --gain), on its estimator
in the realistic profiles, against sitl's plant with the profile's sensors, motor lag and
latency, seeded by --seed. The flight is gcs fly's (arm, take off, GUIDED, settle, the
scenario's setpoints as MAVLink messages) and is judged as gcs fly judges it, from the
telemetry; the same flight as `gcs fly` against `fc --lockstep` with the same profile, seed and
parameters, without the wire. --trace then holds the truth and the autopilot's setpoint.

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
    _vehicle_commands(sub)
    _log_commands(sub)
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
        "docs/campaigns.md: the file format, the results, clusters.",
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
    campaign.add_argument("--json", action="store_true", help="print the summary (or the flight) as JSON")
    campaign.add_argument("--flight", type=int, default=None, metavar="ID", help="fly this one flight again, alone")
    campaign.add_argument("--plot", metavar="PNG", help="with --flight: a plot of it")
    campaign.add_argument("--trace", metavar="CSV", help="with --flight: every control tick of it")
    campaign.set_defaults(handler=_cmd_campaign)
    return parser


VEHICLE_EPILOG = """\
A first flight (fc in one terminal, gcs in another; `env` because bash's own `fc` builtin
would answer a bare `fc`):
  env fc --udp 14550
  gcs demo                 # arm, take off to 2 m, hold roll 20 deg for 5 s, land
Or step by step: gcs status, gcs arm, gcs takeoff 2, gcs attitude --roll 20, gcs land --wait.
Each gcs command is a ground station that comes and goes: while armed, fc lands when no ground
station has sent a heartbeat for FS_GCS_TIMEOUT (5 s), so chain them quickly or raise it first
(gcs param set FS_GCS_TIMEOUT 60).
"""


def _vehicle_commands(sub) -> None:
    from groundstation.link.client import DEFAULT_CONNECT

    def add(name: str, help_text: str, handler) -> argparse.ArgumentParser:
        p = sub.add_parser(
            name,
            help=help_text,
            description=help_text.capitalize() + ".",
            epilog=VEHICLE_EPILOG,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        p.add_argument(
            "--connect",
            default=DEFAULT_CONNECT,
            metavar="URL",
            help=f"where to listen for the vehicle (default {DEFAULT_CONNECT}, as QGroundControl)",
        )
        p.add_argument(
            "--timeout", type=positive_number, default=10.0, metavar="S", help="how long to wait for the vehicle"
        )
        p.add_argument(
            "--sysid",
            type=system_id,
            default=None,
            metavar="N",
            help="the vehicle's MAVLink system id, of several on one port (fc --instance K is K + 1;"
            " default: the first heard)",
        )
        if name != "record":
            p.add_argument(
                "--signing-key",
                type=signing_key,
                default=None,
                metavar="KEY",
                help="MAVLink 2 signing, as fc --signing-key (64 hex digits, a passphrase, or @FILE)",
            )
        p.set_defaults(handler=handler)
        return p

    p = add("status", "print the vehicle's mode, arming state, attitude and altitude", _cmd_status)
    p.add_argument("--json", action="store_true")
    p.add_argument(
        "--watch",
        action="store_true",
        help="a live view at 10 Hz: mode, attitude and altitude against targets, loop, link, STATUSTEXT (Ctrl-C quits)",
    )
    p = add("arm", "arm the vehicle (pre-arm checks apply)", _cmd_arm)
    p.add_argument("--force", action="store_true", help="skip the pre-arm checks (param2 = 21196)")
    p = add("disarm", "disarm the vehicle (refused in the air unless --force)", _cmd_disarm)
    p.add_argument("--force", action="store_true")
    p = add("mode", "switch mode: ALT_HOLD, GUIDED, GUIDED_NOGPS, LAND (or their numbers)", _cmd_mode)
    p.add_argument("name")
    p = add("takeoff", "climb to an altitude (m) in GUIDED", _cmd_takeoff)
    p.add_argument("altitude", type=float)
    p = add("land", "land, and disarm on touchdown", _cmd_land)
    p.add_argument("--wait", action="store_true", help="wait until the vehicle has disarmed")
    p = add(
        "attitude",
        "stream an attitude target (deg) in GUIDED for a while; ALT_HOLD follows when it stops",
        _cmd_attitude,
    )
    for axis in ("roll", "pitch", "yaw"):
        p.add_argument(f"--{axis}", type=float, default=0.0, metavar="DEG")
    p.add_argument("--duration", type=positive_number, default=5.0, metavar="S")
    p.add_argument("--altitude", type=float, default=None, metavar="M", help="also hold this altitude")
    p = add("altitude", "stream an altitude setpoint (m) in GUIDED for a while", _cmd_altitude)
    p.add_argument("metres", type=float)
    p.add_argument("--duration", type=positive_number, default=5.0, metavar="S")
    p = add("demo", "a first flight in one session: arm, take off, hold a roll target, land", _cmd_demo)
    p.add_argument("--altitude", type=positive_number, default=2.0, metavar="M")
    p.add_argument("--roll", type=float, default=20.0, metavar="DEG")
    p.add_argument("--hold", type=positive_number, default=5.0, metavar="S")
    p = add("param", "list parameters, or get or set one", _cmd_param)
    p.add_argument("action", choices=("list", "get", "set"))
    p.add_argument("name", nargs="?")
    p.add_argument("value", nargs="?", type=float)
    p = add(
        "fly",
        "fly a scenario file over MAVLink (arm, take off, GUIDED setpoints, land) and print its metrics",
        _cmd_fly,
    )
    p.add_argument("scenario", help="scenario TOML file, as for gcs sim (see scenarios/)")
    p.add_argument(
        "--start-altitude",
        type=positive_number,
        default=None,
        metavar="M",
        help="where the scenario starts when its initial_altitude is 0, which is the ground here (default 2 m)",
    )
    p.add_argument("--no-land", action="store_true", help="stay in the air (ALT_HOLD takes over) after the scenario")
    p.add_argument("--tlog", metavar="FILE", help="also write everything sent and received to this tlog")
    p.add_argument(
        "--plot", metavar="PNG", help="draw the flight: attitude and altitude against targets, rotors, modes"
    )
    p.add_argument("--json", action="store_true", help="print one JSON object (the names of gcs sim --json)")
    p = add("record", "write every packet the vehicle sends to a tlog, until Ctrl-C or --duration", _cmd_record)
    p.add_argument("file", help="tlog to append to")
    p.add_argument("--duration", type=positive_number, default=None, metavar="S")


def _log_commands(sub) -> None:
    replay = sub.add_parser(
        "replay",
        help="send a tlog's packets to a ground station again, at the recorded pace",
        description="Send a tlog's packets, unchanged, to a ground station (QGroundControl, MAVProxy,"
        " another gcs) at the pace they were recorded, divided by --speed.",
    )
    replay.add_argument("file", help="tlog (fc --tlog, gcs record, gcs fly --tlog, QGroundControl)")
    replay.add_argument(
        "--out", default="udpout:127.0.0.1:14550", metavar="URL", help="where to send (default udpout:127.0.0.1:14550)"
    )
    replay.add_argument(
        "--speed", type=float, default=1.0, metavar="X", help="pace: X times the recorded speed; 0 = at once"
    )
    replay.add_argument(
        "--refly",
        action="store_true",
        help="instead: fly the ground station's recorded setpoints again against a running fc (--connect),"
        " and print both flights' metrics side by side",
    )
    replay.add_argument(
        "--connect",
        default=None,
        metavar="URL",
        help="with --refly: where the vehicle is (default udpin:0.0.0.0:14550)",
    )
    replay.add_argument("--timeout", type=float, default=10.0, metavar="S", help="with --refly: wait for the vehicle")
    replay.add_argument("--signing-key", type=signing_key, default=None, metavar="KEY", help="with --refly")
    replay.add_argument("--sysid", type=system_id, default=None, metavar="N", help="with --refly: its system id")
    replay.add_argument("--json", action="store_true", help="with --refly: print both reports as JSON")
    replay.set_defaults(handler=_cmd_replay)
    report = sub.add_parser(
        "report",
        help="metrics of a recorded flight: modes, events, and how it tracked its targets",
        description="Read a tlog and print its modes, events and, per channel, how the vehicle's"
        " ATTITUDE and LOCAL_POSITION_NED tracked the ATTITUDE_TARGET and POSITION_TARGET_LOCAL_NED it"
        " reported (held between reports), over the time it was armed or over --from/--to.",
    )
    report.add_argument("file", help="tlog")
    report.add_argument("--from", dest="start", type=float, default=None, metavar="S", help="vehicle time (s)")
    report.add_argument("--to", dest="end", type=float, default=None, metavar="S", help="vehicle time (s)")
    report.add_argument("--json", action="store_true", help="print one JSON object")
    report.add_argument(
        "--plot", metavar="PNG", help="draw attitude and altitude against their targets, rotors, modes and events"
    )
    report.set_defaults(handler=_cmd_report)


def _vehicle(args: argparse.Namespace):
    from groundstation.link.client import Vehicle

    return Vehicle(args.connect, args.timeout, args.signing_key, args.sysid)


def _cmd_status(args: argparse.Namespace) -> int:
    if args.watch:
        from groundstation.link.watch import watch

        return watch(_vehicle(args))
    state = _vehicle(args).state()
    if args.json:
        print(json.dumps(state))
    else:

        def f(v, unit):
            return "?" if v is None else f"{v:.1f}{unit}"

        print(
            f"{state['mode']}, {'ARMED' if state['armed'] else 'disarmed'}, altitude {f(state['altitude_m'], ' m')}"
            f" (climb {f(state['climb_mps'], ' m/s')}), roll {f(state['roll_deg'], ' deg')},"
            f" pitch {f(state['pitch_deg'], ' deg')}, yaw {f(state['yaw_deg'], ' deg')}"
        )
    return EXIT_OK


def _cmd_arm(args: argparse.Namespace) -> int:
    v = _vehicle(args)
    v.command(400, 1, 21196 if args.force else 0)
    print("armed")
    return EXIT_OK


def _cmd_disarm(args: argparse.Namespace) -> int:
    _vehicle(args).command(400, 0, 21196 if args.force else 0)
    print("disarmed")
    return EXIT_OK


def _cmd_mode(args: argparse.Namespace) -> int:
    _vehicle(args).set_mode(args.name)
    print(f"mode {args.name.upper()}")
    return EXIT_OK


def _cmd_takeoff(args: argparse.Namespace) -> int:
    v = _vehicle(args)
    v.command(22, 0, 0, 0, 0, 0, 0, args.altitude)
    print(f"taking off to {args.altitude:g} m")
    return EXIT_OK


def _cmd_land(args: argparse.Namespace) -> int:
    from groundstation.link.client import land_and_wait

    v = _vehicle(args)
    if args.wait:
        land_and_wait(v)  # a vehicle still armed after 120 s: exit status 1, with the reason
    else:
        v.command(21)
        print("landing")
    return EXIT_OK


def _guided(v) -> None:
    state = v.state()
    if state["mode"] not in ("GUIDED", "GUIDED_NOGPS"):
        v.set_mode("GUIDED")


def _cmd_attitude(args: argparse.Namespace) -> int:
    for axis in ("roll", "pitch", "yaw"):
        if not math.isfinite(getattr(args, axis)):
            raise ValueError(f"--{axis} must be a finite number of degrees")
    v = _vehicle(args)
    _guided(v)
    v.stream_attitude(args.roll, args.pitch, args.yaw, args.duration, altitude=args.altitude)
    state = v.state()
    print(
        f"streamed roll {args.roll:g}, pitch {args.pitch:g}, yaw {args.yaw:g} deg for {args.duration:g} s;"
        f" now roll {state['roll_deg']:.1f}, pitch {state['pitch_deg']:.1f} deg ({state['mode']} follows)"
    )
    return EXIT_OK


def _cmd_altitude(args: argparse.Namespace) -> int:
    if not math.isfinite(args.metres):
        raise ValueError("altitude must be a finite number of metres")
    v = _vehicle(args)
    _guided(v)
    end = time.monotonic() + args.duration
    while time.monotonic() < end:
        v.send_altitude(args.metres)
        v.pump(0.05)
    print(f"altitude now {v.state()['altitude_m']:.2f} m (setpoint {args.metres:g} m)")
    return EXIT_OK


def _cmd_demo(args: argparse.Namespace) -> int:
    from groundstation.link.client import demo

    if not (math.isfinite(args.roll) and abs(args.roll) < 90):
        raise ValueError("--roll must be between -90 and 90 degrees")
    result = demo(_vehicle(args), args.altitude, args.roll, args.hold)
    print(f"flew to {result['altitude_m']:.2f} m and held roll {result['roll_deg']:.1f} deg")
    return EXIT_OK


def _cmd_param(args: argparse.Namespace) -> int:
    v = _vehicle(args)
    if args.action == "list":
        for name, value in v.params().items():
            print(f"{name:<16} {value:g}")
    elif args.name is None or (args.action == "set" and args.value is None):
        raise ValueError(f"param {args.action} needs a NAME" + (" and a VALUE" if args.action == "set" else ""))
    elif args.action == "get":
        values = v.params()
        if args.name not in values:
            raise ValueError(f"unknown parameter {args.name}")
        print(f"{args.name} {values[args.name]:g}")
    else:
        print(f"{args.name} {v.set_param(args.name, args.value):g}")
    return EXIT_OK


def _cmd_fly(args: argparse.Namespace) -> int:
    from groundstation.link.fly import fly_scenario
    from groundstation.scenario import load_scenario

    scenario = load_scenario(args.scenario)
    for path in (args.tlog, args.plot):
        if path:
            _check_writable(path)
    v = _vehicle(args)
    say = (lambda line: print(line, file=sys.stderr)) if args.json else print
    try:
        data = fly_scenario(v, scenario, args.start_altitude, land=not args.no_land, say=say)
    finally:
        if args.tlog and v.recording:
            from fc.process.link import tlog_record

            with open(args.tlog, "ab") as f:
                f.writelines(tlog_record(m.get_msgbuf(), stamp) for stamp, m in v.recording)
    if args.plot:
        from groundstation.plots import plot_telemetry

        plot_telemetry(v.recording, args.plot, title=f"{scenario.name} over MAVLink ({data.get('controller')})")
    if args.json:
        print(json.dumps(data))
    else:
        from groundstation.report import flight_summary

        print(flight_summary(data))
    return EXIT_DIVERGED if data["diverged"] else EXIT_OK


def _cmd_record(args: argparse.Namespace) -> int:
    from groundstation.link.tlog import record

    _check_writable(args.file)
    print(f"recording {args.connect} to {args.file} (Ctrl-C stops)", file=sys.stderr)
    count = record(args.connect, args.file, args.duration, say=lambda line: print(line, file=sys.stderr))
    print(f"{count} packets written to {args.file}")
    return EXIT_OK if count else EXIT_DIVERGED


def _cmd_replay(args: argparse.Namespace) -> int:
    from groundstation.link.tlog import read_tlog, replay

    log = read_tlog(args.file)
    if args.refly:
        return _refly(args, log)
    span = log.raw[-1][0] - log.raw[0][0]
    pace = "at once" if args.speed == 0 else f"over {span / args.speed:.0f} s" if args.speed > 0 else ""
    print(f"replaying {len(log.raw)} packets ({span:.0f} s recorded) to {args.out} {pace}", file=sys.stderr)
    sent = replay(log, args.out, args.speed, say=lambda line: print(line, file=sys.stderr))
    print(f"{sent} packets sent" + (f"; {log.bad_records} damaged records skipped" if log.bad_records else ""))
    return EXIT_OK


def _refly(args: argparse.Namespace, log) -> int:
    from groundstation.link.client import DEFAULT_CONNECT, Vehicle
    from groundstation.link.refly import recorded_setpoints, refly
    from groundstation.report import side_by_side

    recorded_setpoints(log.messages, args.file)  # a log with nothing to fly is an error before connecting
    v = Vehicle(args.connect or DEFAULT_CONNECT, args.timeout, args.signing_key, args.sysid)
    say = (lambda line: print(line, file=sys.stderr)) if args.json else print
    before, after = refly(v, log.messages, Path(args.file).stem, say=say)
    if args.json:
        print(json.dumps({"recorded": before, "again": after}))
    else:
        print(side_by_side(before, after))
    return EXIT_DIVERGED if after["diverged"] else EXIT_OK


def _cmd_report(args: argparse.Namespace) -> int:
    from groundstation.link.tlog import flight_report, read_tlog

    log = read_tlog(args.file)
    window = None
    if args.start is not None or args.end is not None:
        window = (args.start if args.start is not None else -math.inf, args.end if args.end is not None else math.inf)
        if not window[0] < window[1]:
            raise ValueError(f"--from {args.start} must be before --to {args.end}")
    data = {"file": args.file, **flight_report(log.messages, window), "bad_records": log.bad_records}
    if args.plot:
        from groundstation.plots import plot_telemetry

        _check_writable(args.plot)
        plot_telemetry(log.messages, args.plot, title=f"{args.file} ({data['controller'] or 'unknown controller'})")
    if args.json:
        print(json.dumps(data))
    else:
        from groundstation.report import flight_summary

        print(flight_summary(data))
        if log.bad_records:
            print(f"{log.bad_records} damaged records skipped")
    return EXIT_OK


def _cmd_paper(args: argparse.Namespace) -> int:
    import time
    from pathlib import Path

    from fc.control.law_loader import load_law
    from groundstation.paper.document import write_reproduction
    from groundstation.paper.numbers import SCENARIO_DIR
    from groundstation.paper.reproduction import plan, run_all

    if args.jobs is not None and args.jobs < 1:
        raise ValueError(f"--jobs {args.jobs} must be at least 1")
    if not SCENARIO_DIR.is_dir():
        raise ValueError(f"the paper's scenarios are not at {SCENARIO_DIR}; run from a checkout (pip install -e .)")
    out = Path(args.out)
    _check_writable(str(out / ".write-test"))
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
            _check_writable(path)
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
        plot_telemetry(result.recording, args.plot, title=title)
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
    except RuntimeError as exc:  # VehicleError: not heard, or refused
        print(f"gcs {args.command}: {exc}", file=sys.stderr)
        return EXIT_DIVERGED
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
