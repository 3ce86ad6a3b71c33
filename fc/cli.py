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

modes (ArduCopter numbers): ALT_HOLD 2, GUIDED 4, LAND 9, GUIDED_NOGPS 20.
failsafes: setpoints silent for FS_SP_TIMEOUT (1 s) -> ALT_HOLD; GCS heartbeats silent for
FS_GCS_TIMEOUT (5 s) while armed -> LAND. Timeouts count vehicle time.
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

    plant_port = args.plant_port if args.plant_port is not None else (4560 if args.no_sim else 0)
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
