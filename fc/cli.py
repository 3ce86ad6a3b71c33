"""``fc``: the flight-controller process (MAVLink 2 over UDP)."""

from __future__ import annotations

import argparse
import sys

from fc.control.controllers import controller_names
from fc.kernels import jit
from fc.process.inputs import (
    FAULT_OPTIONS,
    add_fault_options,
    controller_argument,
    endpoint,
    positive_number,
    signing_key,
)
from fc.process.profiles import profile_names

EPILOG = """\
what it does:
  Runs the attitude/altitude loop at a fixed rate (FC_RATE_HZ, default 250 Hz), starts the
  simulated plant (`sitl`) as a child process on a free loopback port, and talks MAVLink 2 to
  ground stations: it sends to 127.0.0.1:14550 from its own port (it does not bind 14550, so
  QGroundControl or MAVProxy can) and answers anyone who writes to it. That port is on
  loopback unless --udp/--out name a remote ground station or --listen says otherwise.

first flight (bash and zsh answer a bare `fc` with their history builtin: use env, or python -m fc):
  env fc --udp 14550
  gcs demo                                     # in a second terminal: arm, take off, roll 20 deg, land
  mavproxy.py --master udpin:0.0.0.0:14550     # or any MAVLink ground station

two links, two dialects (docs/sitl.md, "Dialects"), as PX4's SITL:
  GCS link (--udp, 14550): ArduCopter's (--dialect): modes ALT_HOLD 2, AUTO 3, GUIDED 4,
    LOITER 5, RTL 6, CIRCLE 7, LAND 9, POSHOLD 16, BRAKE 17, GUIDED_NOGPS 20 (the position modes need a
    position estimate: the truth with --profile ideal, the EKF's GPS with realistic);
    SET_ATTITUDE_TARGET thrust is a climb rate (0.5 holds) unless GUID_OPTIONS has bit 3 (8).
    MAVProxy, QGroundControl, pymavlink.
  offboard API link (--api, 14540 + instance): PX4's: OFFBOARD, ALTCTL, POSCTL, ORBIT, AUTO.LAND,
    AUTO.LOITER, AUTO.TAKEOFF, AUTO.RTL, AUTO.MISSION; thrust is the collective thrust over its
    maximum. MAVSDK's examples (udpin://0.0.0.0:14540) connect here as to PX4's SITL.
  An altitude setpoint stream, while fresh, commands the vertical axis; else the thrust field.

several vehicles: fc --instance N: system id N + 1, offboard API port 14540 + N, the GCS port
shared (14550); `gcs --sysid N+1 ...` picks one.
failsafes: setpoints silent for FS_SP_TIMEOUT (1 s) -> ALT_HOLD; GCS heartbeats silent for
FS_GCS_TIMEOUT (5 s) while armed -> LAND (FS_GCS_ENABLE 1: RTL); above FENCE_ALT_MAX (100 m)
-> RTL, or LAND without a position (FENCE_ACTION); the battery below BATT_LOW_VOLT (10.5 V)
for BATT_LOW_TIMER (10 s) -> LAND (BATT_FS_LOW_ACT; 2: RTL).
Timeouts count vehicle time.
"""


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="fc",
        description="Flight controller of quadsitl: the paper's attitude/altitude controllers at a fixed"
        " rate, with a simulated quadcopter, speaking MAVLink 2 over UDP.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument(
        "--udp",
        type=endpoint,
        default=("127.0.0.1", 14550),
        metavar="[HOST:]PORT",
        help="ground station to send telemetry to (default 127.0.0.1:14550)",
    )
    p.add_argument(
        "--out",
        type=endpoint,
        action="append",
        default=[],
        metavar="HOST:PORT",
        help="another ground station (repeatable)",
    )
    p.add_argument(
        "--dialect",
        choices=("ardupilot", "px4"),
        default="ardupilot",
        help="the GCS link's mode numbers and thrust meaning (default ardupilot: ArduCopter's, which"
        " MAVProxy, QGroundControl and MAVSDK read as such); the offboard API link is always px4",
    )
    p.add_argument(
        "--api",
        type=endpoint,
        metavar="[HOST:]PORT",
        help="the offboard API link's peer, in PX4's dialect, where MAVSDK listens (default"
        " 127.0.0.1:14540 + instance)",
    )
    p.add_argument("--no-api", action="store_true", help="no offboard API link")
    p.add_argument(
        "--instance",
        type=int,
        default=0,
        metavar="N",
        help="vehicle N of several on this host (0-253): system id N + 1, offboard API port 14540 + N,"
        " --no-sim plant port 4560 + N; the GCS port is shared (default 0)",
    )
    p.add_argument(
        "--listen",
        metavar="ADDRESS",
        help="address of the GCS link's socket (default 127.0.0.1, or 0.0.0.0 when --udp/--out name a"
        " remote ground station); fc says so when it is not loopback",
    )
    p.add_argument(
        "--controller",
        type=controller_argument,
        metavar="NAME|FILE",
        help=f"control law: {', '.join(controller_names())} (sets FC_CTRL; default proposed), or a .py file of"
        " your own or package.module[:NAME], flown under the guard of a built-in law (docs/controllers.md)",
    )
    p.add_argument(
        "--rate", type=positive_number, metavar="HZ", help="control loop rate (sets FC_RATE_HZ; default 250)"
    )
    p.add_argument(
        "--profile",
        default="realistic",
        metavar="NAME|FILE",
        help=f"sensor and actuator timing: {', '.join(profile_names())} or a TOML file (default realistic)",
    )
    p.add_argument(
        "--lockstep",
        action="store_true",
        help="the plant's clock drives the loop: deterministic, as fast as the machine allows",
    )
    p.add_argument(
        "--speedup", type=positive_number, default=1.0, metavar="N", help="run N times faster than real time"
    )
    p.add_argument("--no-sim", action="store_true", help="do not start the plant; wait for `sitl` on --plant-port")
    p.add_argument(
        "--plant-port",
        type=int,
        default=None,
        metavar="PORT",
        help="plant link port (default: a free one; 4560 with --no-sim)",
    )
    p.add_argument("--params", metavar="FILE", help="parameter file to load and to save changes to (NAME VALUE lines)")
    p.add_argument("--tlog", metavar="FILE", help="record the GCS link in the standard tlog format")
    p.add_argument(
        "--signing-key",
        type=signing_key,
        metavar="KEY",
        help="MAVLink 2 signing on the GCS link: sign everything, ignore what is not signed with KEY"
        " (64 hex digits, or a passphrase hashed as MAVProxy's `signing setup` does; @FILE reads it"
        " from a file, out of sight of ps)",
    )
    p.add_argument("--duration", type=positive_number, metavar="S", help="stop after S seconds of vehicle time")
    p.add_argument(
        "--altitude",
        type=float,
        default=0.0,
        metavar="M",
        help="start the simulated vehicle hovering at M metres (default: on the ground)",
    )
    p.add_argument("--seed", type=int, default=0, help="sensor noise seed of the simulated plant")
    p.add_argument(
        "--battery-mah",
        type=positive_number,
        default=None,
        metavar="MAH",
        help="the simulated 3S pack's capacity (default 2200 mAh: about 24 min of hover; sets BATT_CAPACITY)",
    )
    p.add_argument(
        "--gcs-sync",
        type=positive_number,
        metavar="S",
        help="with --lockstep: every S seconds of vehicle time, wait until a ground station echoes a"
        " TIMESYNC stamped with vehicle time (scripted, repeatable flights)",
    )
    p.add_argument(
        "--priority",
        type=int,
        default=0,
        metavar="N",
        help="real time: run the loop at SCHED_FIFO priority N (1-99; needs root or CAP_SYS_NICE); keeps"
        " the tick on time when the machine is busy",
    )
    add_fault_options(p)
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    jit.use("aot")  # a long-running process: compiled kernels without numba in memory (fc/kernels/jit.py)
    from fc.process.app import FcError, FcOptions, FlightControllerProcess, install_signal_handlers

    if not 0 <= args.instance <= 253:
        print(f"fc: error: --instance {args.instance} must be in 0-253 (system ids 1-254)", file=sys.stderr)
        return 2
    if args.api is not None and args.no_api:
        print("fc: error: --api and --no-api contradict each other", file=sys.stderr)
        return 2
    plant_port = args.plant_port if args.plant_port is not None else (4560 + args.instance if args.no_sim else 0)
    api = None if args.no_api else (args.api or ("127.0.0.1", 14540 + args.instance))
    options = FcOptions(
        udp=args.udp,
        out=args.out,
        controller=args.controller,
        rate_hz=args.rate,
        profile=args.profile,
        lockstep=args.lockstep,
        speedup=args.speedup,
        sim=not args.no_sim,
        plant_port=plant_port,
        params=args.params,
        tlog=args.tlog,
        duration=args.duration,
        altitude=args.altitude,
        seed=args.seed,
        gcs_sync=args.gcs_sync,
        priority=args.priority,
        signing_key=args.signing_key,
        listen=args.listen,
        faults={name: getattr(args, name) for name in FAULT_OPTIONS},
        dialect=args.dialect,
        api=api,
        instance=args.instance,
        battery_mah=args.battery_mah,
    )
    if not 0 <= args.priority <= 99:
        print(f"fc: error: --priority {args.priority} must be in 1-99 (0: normal scheduling)", file=sys.stderr)
        return 2
    if args.gcs_sync and not args.lockstep:
        print("fc: error: --gcs-sync needs --lockstep", file=sys.stderr)
        return 2
    try:
        process = FlightControllerProcess(options)
        install_signal_handlers(process)
        return process.run()
    except (FcError, ValueError, OSError) as exc:
        print(f"fc: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
