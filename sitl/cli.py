"""``sitl``: the plant process (HIL MAVLink server). Not built yet: see issue 4."""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="sitl",
        description="Simulated plant of quadsitl as a process speaking MAVLink HIL messages (fc starts"
        " it for you). Not built yet (issue 4); `gcs sim` runs the same plant in process meanwhile.",
    )
    parser.parse_args(argv)
    print("sitl: the plant process is not built yet (issue 4); use `gcs sim SCENARIO.toml`.", file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main())
