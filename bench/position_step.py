"""A 10 m position step of the nominal vehicle in GUIDED (SET_POSITION_TARGET_LOCAL_NED), flown by
fc's autopilot and position loop on the plant in lockstep: rise (10-90 %), overshoot and 2 %
settling, on the truth (ideal) and on the EKF (realistic). docs/navigation.md keeps the figures.

    python bench/position_step.py
"""

from __future__ import annotations

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from sitl.inprocess import InProcessVehicle

STEP_M = 10.0


def step_figures(profile: str, seed: int = 1) -> tuple[float, float, float]:
    v = InProcessVehicle(profile, gcs_socket=False, seed=seed)
    ap = v.autopilot
    v.run(3.0)  # the EKF converges
    v.take_off(5.0, settle_s=3.0)
    start, t0 = v.state[0], v.t
    target = mavlink.MAVLink_set_position_target_local_ned_message(
        0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b110111111000, start + STEP_M, v.state[1], -5.0, 0, 0, 0, 0, 0, 0, 0, 0
    )
    ap.handle(target, v.t)
    rows: list = []
    v.on_tick = lambda t: rows.append((t - t0, v.state[0] - start))
    v.run(20.0)
    t, north = np.array(rows).T
    rise = t[np.argmax(north >= 0.9 * STEP_M)] - t[np.argmax(north >= 0.1 * STEP_M)]
    overshoot = max(north.max() - STEP_M, 0.0) / STEP_M * 100.0
    outside = np.nonzero(np.abs(north - STEP_M) > 0.02 * STEP_M)[0]
    return rise, overshoot, t[outside[-1]] if len(outside) else 0.0


if __name__ == "__main__":
    print(f"{'profile':12s} {'rise (s)':>9s} {'overshoot (%)':>14s} {'settling 2 % (s)':>17s}")
    for profile in ("ideal", "realistic"):
        rise, overshoot, settling = step_figures(profile)
        print(f"{profile:12s} {rise:9.2f} {overshoot:14.1f} {settling:17.2f}")
