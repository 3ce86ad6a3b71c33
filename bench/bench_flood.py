"""A flood on the GCS port of a real-time fc that is hovering: does the vehicle notice?

    python bench/bench_flood.py [--rate 50000] [--seconds 10] [--profile realistic]

A ground station arms fc, takes off to 2 m and hovers (heartbeats at 5 Hz, no setpoints). Three
windows of ``--seconds`` each: quiet, under a flood of bad datagrams at ``--rate`` per second from
another process (groundstation.fuzz: random bytes, bad frames and values, other systems'
traffic), and quiet again. Per window: fc's own achieved loop rate (LOOP_HZ) against nominal,
its jitter p99, the worst altitude and tilt error of the hover, the telemetry that reached the
ground station (ATTITUDE per second), STATUSTEXT per second, fc's resident memory, and how
many datagrams fc read (GCS_RX). Target (issue 8): the loop within 1 % of nominal, the hover
within 0.3 m and 5 deg, telemetry flowing, and no memory growth. Loopback only.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from bench_memory import rss_mb
from gcs_script import LiveGcs, fc_process

from groundstation.fuzz import flood

HOVER_M = 2.0
NOMINAL_HZ = 250.0


def window(g: LiveGcs, seconds: float, pid: int) -> dict[str, float]:
    start = len(g.log)
    t0 = g.t
    rss0 = rss_mb(pid)
    g.run(lambda g: g.t >= t0 + seconds, timeout=seconds * 5 + 30)
    msgs = [(t, m) for t, m in g.log[start:]]
    kind = lambda name: [m for _, m in msgs if m.get_type() == name]  # noqa: E731
    named = lambda name: [m.value for m in kind("NAMED_VALUE_FLOAT") if m.name == name]  # noqa: E731
    rx = [m.value for m in kind("NAMED_VALUE_INT") if m.name == "GCS_RX"]
    att = kind("ATTITUDE")
    return {
        "loop_hz": min(named("LOOP_HZ")[1:] or [math.nan]),  # the first report may cover the window before
        "jitter_ms": max(named("JITTER_P99") or [math.nan]),
        "alt_err_m": max(abs(-m.z - HOVER_M) for m in kind("LOCAL_POSITION_NED")),
        "tilt_deg": max(math.degrees(math.acos(min(1.0, math.cos(m.roll) * math.cos(m.pitch)))) for m in att),
        "attitude_hz": len(att) / seconds,
        "statustext_hz": len(kind("STATUSTEXT")) / seconds,
        "rss_mb": rss_mb(pid),
        "rss_growth_mb": rss_mb(pid) - rss0,
        "gcs_rx": (rx[-1] - rx[0]) if len(rx) > 1 else math.nan,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rate", type=float, default=50_000.0, help="datagrams per second (default 50,000)")
    parser.add_argument("--seconds", type=float, default=10.0, help="length of each window (default 10)")
    parser.add_argument("--profile", default="realistic")
    args = parser.parse_args()
    with fc_process("--profile", args.profile) as (proc, port):
        g = LiveGcs(port)
        g.take_off(HOVER_M)
        g.run(lambda g: g.t > 0 and g.altitude() is not None and abs(g.altitude() - HOVER_M) < 0.05, timeout=30)
        address = next(iter(g.conn.clients))
        rows = [("quiet", window(g, args.seconds, proc.pid))]
        print(f"flooding {address[0]}:{address[1]} at {args.rate:,.0f} datagrams/s for {args.seconds:g} s", flush=True)
        with multiprocessing.get_context("spawn").Pool(1) as pool:
            sent = pool.apply_async(flood, (address, args.rate, args.seconds, 1))
            rows.append(("flood", window(g, args.seconds, proc.pid)))
            n = sent.get(timeout=args.seconds * 5 + 60)
        rows.append(("quiet again", window(g, args.seconds, proc.pid)))
        g.close()
    print(
        f"\nsent {n:,} datagrams ({n / args.seconds:,.0f}/s); profile {args.profile}; nominal loop {NOMINAL_HZ:g} Hz\n"
    )
    header = (
        "window", "loop Hz", "vs nominal", "jitter p99 ms", "max altitude error m", "max tilt deg",
        "ATTITUDE/s", "STATUSTEXT/s", "fc RSS MB", "RSS growth MB", "read by fc",
    )  # fmt: skip
    print(" | ".join(header))
    print(" | ".join("---" for _ in header))
    for name, r in rows:
        cells = (
            name,
            f"{r['loop_hz']:.1f}",
            f"{r['loop_hz'] / NOMINAL_HZ:.3f}",
            f"{r['jitter_ms']:.2f}",
            f"{r['alt_err_m']:.3f}",
            f"{r['tilt_deg']:.2f}",
            f"{r['attitude_hz']:.1f}",
            f"{r['statustext_hz']:.1f}",
            f"{r['rss_mb']:.1f}",
            f"{r['rss_growth_mb']:+.1f}",
            f"{r['gcs_rx']:,.0f}",
        )
        print(" | ".join(cells))


if __name__ == "__main__":
    main()
