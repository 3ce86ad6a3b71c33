"""``fc``: the flight-controller process (MAVLink over UDP). Not built yet: see issue 4."""

from __future__ import annotations

import argparse
import sys

NOT_YET = (
    "fc: the MAVLink flight-controller process is not built yet (issue 4). Until it is, fly the"
    " same controller tick in process with:  gcs sim scenarios/roll-45-step.toml"
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="fc",
        description="Flight controller of quadsitl: runs the attitude/altitude loop at a fixed rate and"
        " talks MAVLink 2 over UDP to the simulated plant and to ground stations. Not built yet"
        " (issue 4); `gcs sim` flies the same tick in process meanwhile.",
    )
    parser.add_argument(
        "--udp",
        metavar="[HOST:]PORT",
        default="14550",
        help="where to send ground-station traffic (default 127.0.0.1:14550)",
    )
    parser.parse_args(argv)
    print(NOT_YET, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
