"""What the position loop costs fc's tick: ``Autopilot.tick`` timed while it hovers in ALT_HOLD
(the law alone) and in LOITER (the navigator and the position loop over the law), on the plant
in lockstep in this process, the realistic profile (the EKF's estimate). Printed as microseconds a
tick and as a share of the 250 Hz period.

    python bench/bench_position_loop.py [--seconds 20]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from sitl.inprocess import InProcessVehicle


def tick_costs(mode: int, seconds: float) -> np.ndarray:
    v = InProcessVehicle("realistic", gcs_socket=False, seed=1)
    ap = v.autopilot
    v.run(3.0)  # the EKF converges
    v.take_off(3.0, settle_s=3.0)
    v.command(mavlink.MAV_CMD_DO_SET_MODE, 1, mode)
    v.run(1.0)
    costs: list[float] = []
    tick = ap.tick

    def timed(t: float) -> np.ndarray:
        start = time.perf_counter()
        out = tick(t)
        costs.append(time.perf_counter() - start)
        return out

    ap.tick = timed
    v.run(seconds)
    return np.array(costs)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parser.parse_args()
    period_us = 1e6 / 250.0
    rows = {name: tick_costs(mode, args.seconds) * 1e6 for name, mode in (("ALT_HOLD", 2), ("LOITER", 5))}
    print(f"{'mode':10s} {'median (us)':>12s} {'p99 (us)':>9s} {'share of 4 ms':>14s}")
    for name, us in rows.items():
        print(f"{name:10s} {np.median(us):12.1f} {np.percentile(us, 99):9.1f} {np.median(us) / period_us:14.1%}")
    extra = np.median(rows["LOITER"]) - np.median(rows["ALT_HOLD"])
    print(f"the position loop adds {extra:.1f} us a tick ({extra / period_us:.1%} of the period)")


if __name__ == "__main__":
    main()
