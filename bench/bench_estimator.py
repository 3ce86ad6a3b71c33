"""How wrong fc's attitude estimate gets in a sustained tilt, as fc itself reports it.

    python bench/bench_estimator.py [--profile realistic] [--hold 20] [--rolls 5 10 20 30]

For each roll target a lockstep flight (``--gcs-sync``, so it is repeatable) arms, takes off to
2 m, switches to GUIDED and streams the roll target for ``--hold`` seconds. fc reports EST_ATT,
the angle between its estimate and the plant's truth (NAMED_VALUE_FLOAT, asked for at 20 Hz);
the table shows it, and the estimated roll, at times into the hold. An accelerometer sees thrust
and drag, not gravity, while the vehicle accelerates sideways, which it does for as long as it
is tilted: this vehicle has no horizontal position loop.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from gcs_script import SYNC_S, ScriptedGcs, fc_process

ARM, TAKEOFF, SET_MODE, SET_INTERVAL = 400, 22, 176, 511
NAMED_VALUE_FLOAT_ID, GUIDED = 251, 4
CLIMB_S = 4.0
AT_S = (1, 2, 3, 5, 10, 15, 20)


def hold(profile: str, roll: float, hold_s: float) -> tuple[list, list, float]:
    """(estimated roll series, EST_ATT series, vehicle time the hold began)."""
    with fc_process("--lockstep", "--gcs-sync", str(SYNC_S), "--profile", profile) as (_, port):
        g = ScriptedGcs(port)
        state = {"phase": "arm", "t": 0.0, "tried": -1.0}

        def step(g: ScriptedGcs, t: float) -> None:
            if state["phase"] == "arm":
                if t - state["tried"] >= 0.2:
                    g.command(ARM, 1)
                    g.command(SET_INTERVAL, NAMED_VALUE_FLOAT_ID, 50_000)
                    state["tried"] = t
                if any(a.result == 0 for a in g.acks(ARM)):
                    g.command(TAKEOFF, 0, 0, 0, 0, 0, 0, 2.0)
                    state.update(phase="climb", t=t)
            elif state["phase"] == "climb" and t - state["t"] > CLIMB_S:
                g.command(SET_MODE, 1, GUIDED)
                state.update(phase="hold", t=t)
            elif state["phase"] == "hold":
                g.attitude_target(roll)

        g.fly(2.0 + CLIMB_S + hold_s + 1.0, step, timeout=300)
        roll_est = [(t, math.degrees(r)) for t, r in g.series("ATTITUDE", "roll")]
        errors = [
            (m.time_boot_ms / 1000, m.value)
            for _, m in g.log
            if m.get_type() == "NAMED_VALUE_FLOAT" and m.name == "EST_ATT"
        ]
        g.close()
    return roll_est, errors, state["t"]


def at(series: list, t: float) -> float:
    return min(series, key=lambda p: abs(p[0] - t))[1] if series else math.nan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--profile", default="realistic")
    parser.add_argument("--hold", type=float, default=20.0, metavar="S")
    parser.add_argument("--rolls", type=float, nargs="+", default=[5.0, 10.0, 20.0, 30.0], metavar="DEG")
    args = parser.parse_args()
    times = [s for s in AT_S if s <= args.hold]
    print(f"profile {args.profile}: estimate error EST_ATT (deg) and estimated roll, s into the hold")
    print("| roll target | " + " | ".join(f"t + {s} s" for s in times) + " |")
    print("| --- |" + " --- |" * len(times))
    for roll in args.rolls:
        est, err, t0 = hold(args.profile, roll, args.hold)
        if not err:
            raise SystemExit(f"no EST_ATT from fc: the {args.profile} profile flies on the truth")
        cells = [f"{at(err, t0 + s):.1f} (roll {at(est, t0 + s):.1f})" for s in times]
        print(f"| {roll:g} deg | " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
