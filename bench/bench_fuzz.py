"""What fc does with each kind of bad datagram (groundstation.fuzz), kind by kind, while hovering.

    python bench/bench_fuzz.py [--per-kind 10000] [--seed 2026] [--markdown]

fc's autopilot flies the plant in this process (sitl.inprocess) and reads every datagram the
fuzzer sends to its real GCS socket, 100 per 4 ms frame. Per kind: how many were sent, what fc
did with them (its refusal counters, the replies it sent), and the worst altitude and tilt error
of the 2 m hover while they came. At the end: whether any parameter changed. This is the table
of docs/reliability.md.
"""

from __future__ import annotations

import argparse
import math
import socket
import time
from collections import Counter

from pymavlink import mavutil

from fc.process.refusals import REASONS
from fc.process.telemetry import STREAM_RATES_HZ
from groundstation.fuzz import Fuzzer
from sitl.inprocess import InProcessVehicle

mavlink = mavutil.mavlink
HOVER_M = 2.0
PER_FRAME = 100


def _heartbeat(v: InProcessVehicle) -> None:
    if v.t - getattr(v, "_hb", -10.0) >= 1.0:
        v._hb = v.t
        v.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)


def _hold(v: InProcessVehicle) -> None:
    """What a ground station in GUIDED sends at 50 Hz: level, at 2 m (so setpoints keep flowing)."""
    _heartbeat(v)
    if v.t - getattr(v, "_sp", -10.0) >= 0.02:
        v._sp = v.t
        v.mav.set_attitude_target_send(0, 1, 1, 0b111, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.5)
        v.mav.set_position_target_local_ned_send(0, 1, 1, 1, 0b110111111011, 0, 0, -HOVER_M, *[0] * 8)


def hover(v: InProcessVehicle) -> None:
    while not v.autopilot.armed:  # pre-arm waits for the estimator
        v.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
        v.run(0.2, _heartbeat)
    v.mav.command_long_send(1, 1, 22, 0, 0, 0, 0, 0, 0, 0, HOVER_M)
    v.run(HOVER_M / v.autopilot.params["TKOFF_SPEED"] + 1.0, _heartbeat)
    v.run(2.0, _hold)


def tilt_deg(x) -> float:
    _qw, qx, qy, _qz = x[6:10]
    return math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (qx * qx + qy * qy)))))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--per-kind", type=int, default=10_000)
    parser.add_argument("--seed", type=int, default=2026)
    parser.add_argument("--markdown", action="store_true", help="print the table as Markdown")
    args = parser.parse_args()
    v = InProcessVehicle(profile="realistic", seed=args.seed)
    client = mavutil.mavlink_connection(f"udpout:127.0.0.1:{v.gcs_port}", source_system=255, source_component=190)
    v.mav = client.mav
    fuzzer = Fuzzer(args.seed)
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    address = ("127.0.0.1", v.gcs_port)
    hover(v)
    params_before = dict(v.autopilot.params.values)
    rows = []
    start = time.perf_counter()
    for kind, make in fuzzer.kinds.items():
        refusals_before = {r: v.autopilot.refusals.total(r) for r in REASONS}
        sent_before = len(v.sent)
        worst = {"alt": 0.0, "tilt": 0.0}
        remaining = args.per_kind

        def send(v, make=make, worst=worst):
            nonlocal remaining
            _hold(v)
            for _ in range(min(PER_FRAME, remaining)):
                sock.sendto(make(), address)
            remaining -= min(PER_FRAME, remaining)
            worst["alt"] = max(worst["alt"], abs(-v.state[2] - HOVER_M))
            worst["tilt"] = max(worst["tilt"], tilt_deg(v.state))

        while remaining > 0:
            v.run(0.004, send)
        v.run(0.5, send)  # and the vehicle afterwards
        refused = {r: v.autopilot.refusals.total(r) - n for r, n in refusals_before.items()}
        replies = Counter(m.get_type() for m in v.sent[sent_before:])
        for stream in STREAM_RATES_HZ:  # the streams of the one table, whatever they are
            replies.pop(stream, None)
        rows.append((kind, args.per_kind, refused, replies, worst["alt"], worst["tilt"], v.autopilot.mode))
    wall = time.perf_counter() - start
    changed = sorted(k for k, val in v.autopilot.params.values.items() if params_before[k] != val)
    client.close()
    sock.close()
    v.close()

    sep = " | " if args.markdown else "  "
    header = ("kind", "sent", "what fc did (refusal counters; replies)", "max altitude error m", "max tilt deg")
    print(sep.join(header))
    if args.markdown:
        print(sep.join("---" for _ in header))
    for kind, n, refused, replies, alt, tilt, _mode in rows:
        did = ", ".join(f"{r} {c:,}" for r, c in refused.items() if c)
        said = ", ".join(f"{c:,} {name}" for name, c in replies.most_common() if name != "STATUSTEXT")
        texts = replies.get("STATUSTEXT", 0)
        what = "; ".join(p for p in (did or "ignored, uncounted", said, f"{texts} STATUSTEXT") if p)
        print(sep.join((kind, f"{n:,}", what, f"{alt:.3f}", f"{tilt:.2f}")))
    total = sum(r[1] for r in rows)
    print(
        f"\n{total:,} datagrams in {wall:.1f} s wall; mode at the end {rows[-1][6]}; "
        f"parameters changed: {', '.join(changed) if changed else 'none'}; "
        f"handler errors (RJ_ERROR): {sum(r[2]['RJ_ERROR'] for r in rows)}"
    )


if __name__ == "__main__":
    main()
