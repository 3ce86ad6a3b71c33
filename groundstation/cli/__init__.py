"""``gcs``: the ground-station command line. Its parts: ``lab`` (sim, check-controller, paper,
calibrate, campaign), ``vehicle`` (the MAVLink commands) and ``logs`` (tlogs); ``common``."""

from __future__ import annotations

import argparse
import sys

from groundstation.cli import lab, logs, vehicle
from groundstation.cli.common import EXIT_BAD_INPUT, EXIT_DIVERGED


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="gcs",
        description="Ground station of quadsitl: fly the paper's quadcopter and its controllers.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    lab.add_commands(sub)
    vehicle.add_commands(sub)
    logs.add_commands(sub)
    lab.add_campaign(sub)
    return parser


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
