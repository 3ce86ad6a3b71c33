"""The commands of tlogs: record, replay (and refly), report."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from fc.process.inputs import signing_key, system_id
from groundstation.cli.common import EXIT_DIVERGED, EXIT_OK, check_writable


def add_commands(sub) -> None:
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


def cmd_record(args: argparse.Namespace) -> int:
    from groundstation.link.tlog import record

    check_writable(args.file)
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

        check_writable(args.plot)
        plot_telemetry(log.messages, args.plot, title=f"{args.file} ({data['controller'] or 'unknown controller'})")
    if args.json:
        print(json.dumps(data))
    else:
        from groundstation.report import flight_summary

        print(flight_summary(data))
        if log.bad_records:
            print(f"{log.bad_records} damaged records skipped")
    return EXIT_OK
