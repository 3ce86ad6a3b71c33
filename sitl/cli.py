"""``sitl``: the simulated plant as a process (``fc`` starts it for you)."""

from __future__ import annotations

import argparse
import signal
import sys

from fc.kernels import jit
from fc.model.battery import BatteryParams
from fc.process.inputs import add_fault_options, endpoint, positive_number
from fc.process.profiles import profile_names


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="sitl",
        description="Simulated quadcopter of quadsitl (the paper's Eq. 3-5, Table 1) as a MAVLink HIL"
        " plant: sends ODOMETRY (truth) and HIL_SENSOR frames to fc, applies HIL_ACTUATOR_CONTROLS."
        " fc starts it for you; run it by hand with `fc --no-sim`.",
    )
    p.add_argument(
        "--fc",
        type=endpoint,
        default=("127.0.0.1", 4560),
        metavar="HOST:PORT",
        help="fc's plant link (default 127.0.0.1:4560, what `fc --no-sim` listens on)",
    )
    p.add_argument(
        "--profile",
        default="realistic",
        metavar="NAME|FILE",
        help=f"{', '.join(profile_names())} or a TOML file; must match fc's (default realistic)",
    )
    p.add_argument("--lockstep", action="store_true", help="wait for fc's reply before each step (match fc)")
    p.add_argument("--speedup", type=positive_number, default=1.0, metavar="N")
    p.add_argument("--altitude", type=float, default=0.0, metavar="M", help="start hovering at M metres")
    p.add_argument("--no-ground", action="store_true", help="no ground plane")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--duration", type=positive_number, metavar="S")
    p.add_argument(
        "--battery-mah",
        type=positive_number,
        default=BatteryParams.capacity_mah,
        metavar="MAH",
        help=f"the pack's capacity (default {BatteryParams.capacity_mah:g} mAh, 3S; fc.model.battery)",
    )
    add_fault_options(p)
    p.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    jit.use("aot")  # a long-running process: compiled kernels without numba in memory (fc/kernels/jit.py)
    from fc.process.profiles import load_profile
    from sitl.faults import LinkFaults
    from sitl.server import PlantServer

    try:
        server = PlantServer(
            args.fc,
            load_profile(args.profile),
            lockstep=args.lockstep,
            speedup=args.speedup,
            ground=not args.no_ground,
            altitude=args.altitude,
            seed=args.seed,
            log=lambda line: print(line, file=sys.stderr, flush=True),
            faults=LinkFaults(args.drop, args.duplicate, args.reorder, args.delay_ms / 1000.0, args.fault_seed),
            battery=BatteryParams(capacity_mah=args.battery_mah),
            sensor_faults=args.sensor_faults,
        )
    except (ValueError, OSError) as exc:
        print(f"sitl: error: {exc}", file=sys.stderr)
        return 2

    def stop(signum, frame):
        server.stop = True

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, signal.SIG_IGN if args.child else stop)  # as a child, fc decides
    server.run(args.duration)
    return 0


if __name__ == "__main__":
    sys.exit(main())
