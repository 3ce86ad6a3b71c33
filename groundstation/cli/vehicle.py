"""The commands that talk to a vehicle over MAVLink: status, arm, mode, takeoff, attitude, fly..."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from fc.process.inputs import positive_number, signing_key, system_id
from fc.process.modes import MODE_BY_NAME
from groundstation.cli.common import EXIT_DIVERGED, EXIT_OK, check_writable
from groundstation.cli.logs import cmd_record

VEHICLE_EPILOG = """\
A first flight (fc in one terminal, gcs in another; `env` because bash's own `fc` builtin
would answer a bare `fc`):
  env fc --udp 14550
  gcs demo                 # arm, take off to 2 m, hold roll 20 deg for 5 s, land
Or step by step: gcs status, gcs arm, gcs takeoff 2, gcs attitude --roll 20, gcs goto 10 0,
gcs land --wait. A mission: gcs mission fly missions/square.waypoints.
Each gcs command is a ground station that comes and goes: while armed, fc lands when no ground
station has sent a heartbeat for FS_GCS_TIMEOUT (5 s), so chain them quickly or raise it first
(gcs param set FS_GCS_TIMEOUT 60).
"""


def add_commands(sub) -> None:
    from groundstation.link.client import DEFAULT_CONNECT

    def add(name: str, help_text: str, handler) -> argparse.ArgumentParser:
        p = sub.add_parser(
            name,
            help=help_text,
            description=help_text[0].upper() + help_text[1:] + ".",  # capitalize() would lower MAVLink, GUIDED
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
        help="a live view at 10 Hz: mode, mission item, attitude, position and altitude against targets, loop, link,"
        " STATUSTEXT (Ctrl-C quits)",
    )
    p = add("arm", "arm the vehicle (pre-arm checks apply)", _cmd_arm)
    p.add_argument("--force", action="store_true", help="skip the pre-arm checks (param2 = 21196)")
    p = add("disarm", "disarm the vehicle (refused in the air unless --force)", _cmd_disarm)
    p.add_argument("--force", action="store_true")
    p = add("mode", f"switch mode: {', '.join(MODE_BY_NAME)} (or their numbers)", _cmd_mode)
    p.add_argument("name")
    p = add("takeoff", "climb to an altitude (m) in GUIDED", _cmd_takeoff)
    p.add_argument("altitude", type=float)
    p = add(
        "goto",
        "fly to a place (m north and east of the origin, LOCAL_POSITION_NED's frame) in GUIDED and hold it there",
        _cmd_goto,
    )
    p.description += (
        "\n\nSent as QGroundControl's \"Go to location\" and MAVProxy's `guided` send it (DO_REPOSITION),\n"
        "so fc's position loop flies there on its estimate. The vehicle must be armed (gcs takeoff\n"
        "first); a place beyond the fence (FENCE_RADIUS about home) is refused."
    )
    _place_arguments(p, "")
    p.add_argument(
        "--altitude",
        type=float,
        default=None,
        metavar="M",
        help="above home (default: where it is, once a takeoff's climb has ended)",
    )
    p.add_argument(
        "--no-wait",
        action="store_true",
        help="return once the vehicle has taken the place, not when it is there (within 1 m and 0.5 m of"
        " the altitude, and stopped): fc then lands after FS_GCS_TIMEOUT without a ground station",
    )
    p = add(
        "orbit",
        "circle a place (m north and east of the origin) at a radius and speed, facing its centre",
        _cmd_orbit,
    )
    p.description += (
        "\n\nSent as QGroundControl's Orbit and MAVSDK's do_orbit send it (DO_ORBIT): fc flies to the\n"
        "circle, then round it in CIRCLE. The vehicle must be armed (gcs takeoff first). gcs orbit\n"
        "watches for --watch seconds (or until --turns are flown); fc lands FS_GCS_TIMEOUT after it leaves."
    )
    _place_arguments(p, "the centre, ")
    p.add_argument("--radius", type=float, default=10.0, metavar="M", help="negative: counter-clockwise (default 10)")
    p.add_argument("--speed", type=positive_number, default=None, metavar="M/S", help="default: the vehicle's (1 m/s)")
    p.add_argument("--altitude", type=float, default=None, metavar="M", help="above home (default: where it is)")
    p.add_argument("--turns", type=positive_number, default=None, metavar="N", help="then hold (default: for ever)")
    p.add_argument("--watch", type=positive_number, default=30.0, metavar="S", help="how long to watch (default 30)")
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
    p = add("mission", "upload, download, clear or fly a mission (QGC WPL 110 or QGroundControl .plan)", _cmd_mission)
    p.description += (
        "\n\n  gcs mission upload FILE     the file's items become the vehicle's mission\n"
        "  gcs mission download [FILE] list the vehicle's mission; write it to FILE too (a .plan:\n"
        "                              with the vehicle's fence and rally points)\n"
        "  gcs mission clear           no mission, fence or rally points\n"
        "  gcs mission fly [FILE]      upload FILE (if given), arm (in GUIDED), fly it in AUTO and\n"
        "                              say each item as it starts, until it lands or holds at the end\n\n"
        "FILE is QGC WPL 110 (what MAVProxy's `wp save`, Mission Planner and QGroundControl's export\n"
        "write; its first item, 0, is home and is not flown) or, by its name, a QGroundControl *.plan,\n"
        "which goes up whole as QGroundControl sends it: its geofence (fc enforces it) and rally points too.\n"
        "Items in a global frame name latitude and longitude; fc's origin is 47.397742 N, 8.545594 E\n"
        "(PX4 SITL's home), and MAV_FRAME_LOCAL_NED (1) items name metres north and east of it.\n"
        "What fc flies: TAKEOFF, WAYPOINT, LOITER_TIME, LOITER_TURNS, LOITER_UNLIM, LAND,\n"
        "RETURN_TO_LAUNCH, DO_JUMP, DO_CHANGE_SPEED (docs/navigation.md); it refuses others at upload.\n"
        "An example: missions/square.waypoints."
    )
    p.add_argument("action", choices=("upload", "download", "clear", "fly"))
    p.add_argument("file", nargs="?", help="the mission file (upload: required; download: where to write it)")
    p.add_argument(
        "--watch",
        type=positive_number,
        default=None,
        metavar="S",
        help="fly: stop watching after S seconds (default: until the vehicle lands or holds at the end);"
        " fc lands FS_GCS_TIMEOUT after the last ground station leaves",
    )
    p = add("param", "list parameters, or get or set one", _cmd_param)
    p.add_argument("action", choices=("list", "get", "set"))
    p.add_argument("name", nargs="?")
    p.add_argument("value", nargs="?", type=float)
    p = add(
        "fly",
        "fly a scenario file over MAVLink (arm, take off, GUIDED setpoints, land) and print its metrics",
        _cmd_fly,
    )
    p.description += (
        "\n\nAgainst `fc --lockstep --gcs-sync 0.02` the same scenario flies the same flight every time, to\n"
        "the bit (fc waits for our answer to its TIMESYNC every 20 ms of its time); against a free\n"
        "`fc --lockstep` or in real time the setpoints land a frame or two apart from run to run."
    )
    p.add_argument(
        "scenario",
        help="scenario TOML file, as for gcs sim (see scenarios/); one with north and east channels is flown"
        " as position targets by fc's position loop",
    )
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
    p = add("record", "write every packet the vehicle sends to a tlog, until Ctrl-C or --duration", cmd_record)
    p.add_argument("file", help="tlog to append to")
    p.add_argument("--duration", type=positive_number, default=None, metavar="S")


def _place_arguments(p: argparse.ArgumentParser, what: str) -> None:
    """NORTH and EAST, in metres about the origin (LOCAL_POSITION_NED's frame)."""
    p.add_argument("north", type=float, help=f"{what}metres north of the origin")
    p.add_argument("east", type=float, help=f"{what}metres east of the origin")


def _finite_metres(args: argparse.Namespace, *names: str) -> None:
    for name in names:
        value = getattr(args, name)
        if value is not None and not math.isfinite(value):
            raise ValueError(f"{name} must be a finite number of metres")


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

        def f(v, unit):  # -0.04 reads as 0.0, not -0.0
            return "?" if v is None else f"{round(v, 1) + 0.0:.1f}{unit}"

        print(
            f"{state['mode']}, {'ARMED' if state['armed'] else 'disarmed'}, altitude {f(state['altitude_m'], ' m')}"
            f" (climb {f(state['climb_mps'], ' m/s')}), at {f(state['north_m'], ' m')} N {f(state['east_m'], ' m')} E,"
            f" roll {f(state['roll_deg'], ' deg')}, pitch {f(state['pitch_deg'], ' deg')},"
            f" yaw {f(state['yaw_deg'], ' deg')}"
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


def _cmd_goto(args: argparse.Namespace) -> int:
    from groundstation.link.client import fly_to

    _finite_metres(args, "north", "east", "altitude")
    fly_to(_vehicle(args), args.north, args.east, args.altitude, not args.no_wait)
    return EXIT_OK


def _cmd_orbit(args: argparse.Namespace) -> int:
    from groundstation.link.client import circle

    _finite_metres(args, "north", "east", "radius", "altitude")
    speed = math.nan if args.speed is None else args.speed
    turns = 0.0 if args.turns is None else args.turns
    circle(_vehicle(args), args.north, args.east, args.radius, speed, args.altitude, turns, args.watch)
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


def _cmd_mission(args: argparse.Namespace) -> int:
    from fc.process.missions import FENCE, MISSION, RALLY
    from groundstation.link import mission
    from groundstation.missionfile import PLAN_SUFFIX, describe, read_mission, write_mission

    if args.action == "upload" and args.file is None:
        raise ValueError("mission upload needs a FILE (QGC WPL 110, or a QGroundControl .plan)")
    if args.action == "clear" and args.file is not None:
        raise ValueError("mission clear takes no FILE")
    planned = read_mission(args.file) if args.action in ("upload", "fly") and args.file else None
    if args.action == "download" and args.file:
        check_writable(args.file)
    for note in planned.notes if planned else ():
        print(f"gcs mission: {args.file}: {note}", file=sys.stderr)
    v = _vehicle(args)
    if planned is not None:
        mission.upload(v, planned.items)
        for plan, kind in ((planned.fence, FENCE), (planned.rally, RALLY)):
            if plan is not None:  # a .plan goes up whole, as QGroundControl sends it: an empty fence clears
                mission.upload(v, plan, mission_type=kind)
    if args.action == "clear":  # all three, as QGroundControl's Plan > Clear
        for kind in (MISSION, FENCE, RALLY):
            mission.clear(v, kind)
        print("mission, fence and rally points cleared")
    elif args.action == "download":
        items = mission.download(v)
        for item in items[1:]:
            print(f"{item.seq:4d}  {describe(item)}")
        if args.file:
            whole = Path(args.file).suffix.lower() == PLAN_SUFFIX  # a .plan holds the fence and rally points too
            fence, rally = (mission.download(v, FENCE), mission.download(v, RALLY)) if whole else ((), ())
            write_mission(args.file, items, fence, rally)
            also = f", {len(fence)} fence items, {len(rally)} rally points" if whole else ""
            print(f"{len(items)} items (item 0 home){also} written to {args.file}")
        elif len(items) == 1:
            print("no mission")
    elif args.action == "fly":
        return EXIT_OK if mission.fly(v, args.watch) else EXIT_DIVERGED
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
            check_writable(path)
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

        title = f"{scenario.name} over MAVLink ({data.get('controller')})"
        plot_telemetry(v.recording, args.plot, title=title, position=scenario.flies_position)
    if args.json:
        print(json.dumps(data))
    else:
        from groundstation.report import flight_summary

        print(flight_summary(data))
    return EXIT_DIVERGED if data["diverged"] else EXIT_OK
