"""Loop health of the real-time fc: achieved rate, period jitter (p99) and overruns, idle and
under a ground-station flood, as fc itself reports them (NAMED_VALUE_FLOAT LOOP_HZ, JITTER_P99,
OVERRUNS; SYS_STATUS load); and the lockstep speed over UDP.

    python bench/bench_loop.py [--seconds 30] [--flood 5000]
    python bench/bench_loop.py --controller examples/controllers/cascade.py [--seconds 30]
    python bench/bench_loop.py --position [--seconds 30]

With ``--position``: the hover's loop health in ALT_HOLD, where no position loop runs, and in
LOITER, where it does (target, issue 23: no measurable jitter added).

Targets (issue 4): jitter p99 <= 0.5 ms and no overruns at the default rate, idle and under
5,000 messages/s; lockstep >= 20x real time for a 20 s flight.

With ``--controller LAW``: the loop's health while it hovers, armed, with the built-in proposed law
and then with LAW (compiled just in time in fc, under the guard, with the trusted law ticking
beside it), side by side (target, issue 16: the user's law's jitter within the built-in's).

The peer: a bare 250 Hz loop (no MAVLink, no plant, the same wait: select, then spin the last
0.5 ms; the same statistics, fc.process.loop_health) runs in its own process through the same windows.
What it suffers is the host's doing, not fc's; the two are printed side by side.
"""

from __future__ import annotations

import argparse
import math
import os
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from gcs_script import ScriptedGcs, fc_process, mavlink

SETTLE_S = 10.0
"""The jitter window holds 2000 ticks (8 s at 250 Hz): let start-up leave it before measuring."""


def steal_ms() -> float:
    """CPU time the hypervisor took from this VM since boot (ms): ticks it delays, no guest can fix."""
    with open("/proc/stat") as f:
        fields = f.readline().split()
    return int(fields[8]) * 1000.0 / os.sysconf("SC_CLK_TCK") if len(fields) > 8 else 0.0


def reference_loop(seconds: float, rate_hz: float = 250.0) -> None:
    """The peer loop: print "monotonic_time jitter_p99_ms overruns" once a second."""
    import gc
    import select

    from fc.process.app import SPIN_S
    from fc.process.loop_health import LoopHealth

    gc.freeze()
    gc.disable()
    health = LoopHealth(rate_hz)
    period = 1.0 / rate_hz
    start = next_tick = time.monotonic()
    next_report = start + 1.0
    while next_tick - start < seconds:
        while (remaining := next_tick - time.monotonic()) > 0:
            if remaining > SPIN_S:
                select.select([], [], [], remaining - SPIN_S)
        now = time.monotonic()
        health.record(now, 0.0, now - next_tick)
        next_tick += period
        if now - next_tick > period:
            next_tick = now + period
        if now >= next_report:
            print(f"{now:.6f} {health.jitter_p99_ms():.4f} {health.overruns}", flush=True)
            next_report += 1.0


def peer_window(lines: list[str], start: float, end: float) -> tuple[float, int]:
    """The peer's worst jitter p99 and its overruns between ``start`` and ``end`` (monotonic)."""
    rows = [tuple(map(float, line.split())) for line in lines]
    inside = [r for r in rows if start <= r[0] <= end]
    before = [r for r in rows if r[0] < start]
    if not inside:
        return math.nan, 0
    return max(r[1] for r in inside), int(inside[-1][2] - (before[-1][2] if before else 0))


def watch(g: ScriptedGcs, seconds: float) -> dict[str, float]:
    """fc's own loop-health reports over ``seconds`` (the worst of each; overruns counted in the window)."""
    worst = {"LOOP_HZ_MIN": float("inf"), "JITTER_P99": 0.0, "OVERRUNS": 0.0, "LOAD": 0.0}
    overruns_at_start = None
    steal_at_start = steal_ms()
    end = time.monotonic() + seconds
    last_hb = 0.0
    while time.monotonic() < end:
        if time.monotonic() - last_hb > 1.0:
            g.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            last_hb = time.monotonic()
        m = g.conn.recv_match(type=["NAMED_VALUE_FLOAT", "SYS_STATUS"], blocking=True, timeout=0.5)
        if m is None:
            continue
        if m.get_type() == "SYS_STATUS":
            worst["LOAD"] = max(worst["LOAD"], m.load / 10.0)
        elif m.name == "LOOP_HZ" and m.value > 0:
            worst["LOOP_HZ_MIN"] = min(worst["LOOP_HZ_MIN"], m.value)
        elif m.name == "JITTER_P99":
            worst[m.name] = max(worst[m.name], m.value)
        elif m.name == "OVERRUNS":
            overruns_at_start = m.value if overruns_at_start is None else overruns_at_start
            worst["OVERRUNS"] = m.value - overruns_at_start
    worst["STEAL_MS"] = steal_ms() - steal_at_start
    worst["WINDOW"] = (end - seconds, end)
    return worst


def flood(address: tuple[str, int], rate: float, seconds: float, stop: threading.Event) -> int:
    """Send ``rate`` heartbeats and ignored setpoints per second to fc's GCS port."""
    sender = mavlink.MAVLink(None, srcSystem=254, srcComponent=190)
    packets = [
        mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 0, 3).pack(sender),
        mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 0, [1, 0, 0, 0], 0, 0, 0, 0.5).pack(sender),
    ]
    sent = 0
    batch = 50
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        start = time.monotonic()
        while not stop.is_set() and time.monotonic() - start < seconds:
            for _ in range(batch):
                s.sendto(packets[sent % 2], address)
                sent += 1
            wait = start + sent / rate - time.monotonic()
            if wait > 0:
                time.sleep(wait)
    return sent


def lockstep_factor(flight_s: float = 20.0) -> float:
    """Wall time of a lockstep flight of ``flight_s`` vehicle seconds, from the plant's first frame."""
    proc = subprocess.Popen(
        [sys.executable, "-m", "fc.cli", "--lockstep", "--duration", str(flight_s), "--udp", "127.0.0.1:9"],
        stdout=subprocess.PIPE,
        text=True,
    )
    start = None
    for line in proc.stdout:
        if "plant connected" in line:
            start = time.monotonic()
    proc.wait()
    return flight_s / (time.monotonic() - start)


def first_heartbeat_s() -> float:
    """From starting ``fc --udp PORT`` to its first HEARTBEAT on PORT."""
    port_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    port_sock.bind(("127.0.0.1", 0))
    port_sock.settimeout(10)
    start = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, "-m", "fc.cli", "--udp", str(port_sock.getsockname()[1])],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    parser = mavlink.MAVLink(None)
    try:
        while True:
            data, _ = port_sock.recvfrom(65535)
            if any(m.get_type() == "HEARTBEAT" for m in parser.parse_buffer(data) or []):
                return time.monotonic() - start
    finally:
        proc.terminate()
        proc.wait()
        port_sock.close()


def hovering_health(controller: str | None, seconds: float, mode: int = 4) -> dict[str, float]:
    """fc's loop health over ``seconds`` while it hovers at 2 m, armed, flying ``controller``: taken
    off in GUIDED (which holds its position), then in ArduCopter mode ``mode``."""
    extra = ("--controller", controller) if controller else ()
    with fc_process(*extra) as (_proc, port):
        g = ScriptedGcs(port)
        g.wait_for("HEARTBEAT", timeout=120)
        g.wait_for("STATUSTEXT", timeout=120, condition=lambda m: "plant connected" in m.text)
        end = time.monotonic() + 60
        while time.monotonic() < end:
            g.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            g.command(400, 1)
            ack = g.conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.5)
            if ack is not None and ack.command == 400 and ack.result == mavlink.MAV_RESULT_ACCEPTED:
                break
        else:
            raise RuntimeError("fc did not arm within 60 s")
        g.command(176, 1, 4)  # GUIDED
        g.command(22, 0, 0, 0, 0, 0, 0, 2.0)  # take off to 2 m
        watch(g, SETTLE_S)  # the climb, and the jitter window filling with armed ticks
        if mode != 4:
            g.command(176, 1, mode)
            watch(g, SETTLE_S)  # the window filled with the mode's ticks
        health = watch(g, seconds)
        g.close()
    return health


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--flood", type=float, default=5000.0, help="messages per second")
    parser.add_argument("--priority", type=int, default=0, help="fc --priority (SCHED_FIFO; 0: normal)")
    parser.add_argument("--reference-loop", type=float, metavar="S", help=argparse.SUPPRESS)
    parser.add_argument("--controller", metavar="LAW", help="compare LAW's hovering loop health with the built-in's")
    parser.add_argument(
        "--position",
        action="store_true",
        help="compare the hover's loop health in ALT_HOLD (no position loop) and LOITER (the position loop on)",
    )
    args = parser.parse_args()
    if args.reference_loop:
        reference_loop(args.reference_loop)
        return
    if args.position:
        for label, mode in (("ALT_HOLD, no position loop", 2), ("LOITER, the position loop", 5)):
            h = hovering_health(None, args.seconds, mode)
            print(
                f"hovering armed, {args.seconds:g} s, {label}: loop {h['LOOP_HZ_MIN']:.1f} Hz at worst, jitter p99"
                f" {h['JITTER_P99']:.3f} ms at worst, overruns {h['OVERRUNS']:.0f}, load {h['LOAD']:.0f} %,"
                f" host steal {h['STEAL_MS']:.0f} ms"
            )
        return
    if args.controller:
        for label, law in (("built-in proposed", None), (args.controller, args.controller)):
            h = hovering_health(law, args.seconds)
            print(
                f"hovering armed, {args.seconds:g} s, {label}: loop {h['LOOP_HZ_MIN']:.1f} Hz at worst, jitter p99"
                f" {h['JITTER_P99']:.3f} ms at worst, overruns {h['OVERRUNS']:.0f}, load {h['LOAD']:.0f} %,"
                f" host steal {h['STEAL_MS']:.0f} ms"
            )
        return
    extra = ("--priority", str(args.priority)) if args.priority else ()
    peer_lines: list[str] = []
    with fc_process(*extra) as (_proc, port):
        g = ScriptedGcs(port)
        g.wait_for("HEARTBEAT", timeout=15)
        g.wait_for("STATUSTEXT", timeout=15, condition=lambda m: "plant connected" in m.text)
        fc_address = next(iter(g.conn.clients))  # udpin: the address fc sends from
        peer = subprocess.Popen(
            [sys.executable, __file__, "--reference-loop", str(SETTLE_S + 2 * args.seconds + 5)],
            stdout=subprocess.PIPE,
            text=True,
            env={**os.environ, "QUADSITL_KERNELS": "aot"},  # fc's constants without loading numba
        )
        reader = threading.Thread(target=lambda: peer_lines.extend(peer.stdout), daemon=True)
        reader.start()
        watch(g, SETTLE_S)  # start-up: the plant child, the estimator converging; the window fills
        idle = watch(g, args.seconds)
        stop = threading.Event()
        box: list[int] = []
        thread = threading.Thread(target=lambda: box.append(flood(fc_address, args.flood, args.seconds, stop)))
        thread.start()
        loaded = watch(g, args.seconds)
        stop.set()
        thread.join()
        g.close()
        peer.terminate()
        peer.wait()
        reader.join(timeout=5)
    rate = 250.0
    print(f"scheduling: {'SCHED_FIFO priority ' + str(args.priority) if args.priority else 'normal'}")
    for label, r in (("idle", idle), (f"flood {box[0] / args.seconds:.0f} msg/s", loaded)):
        peer_jitter, peer_overruns = peer_window(peer_lines, *r["WINDOW"])
        print(
            f"real time, {args.seconds:g} s {label}: loop {r['LOOP_HZ_MIN']:.1f} Hz at worst"
            f" ({r['LOOP_HZ_MIN'] / rate:.3f}x nominal), jitter p99 {r['JITTER_P99']:.3f} ms at worst,"
            f" overruns {r['OVERRUNS']:.0f}, load {r['LOAD']:.0f} %, host steal {r['STEAL_MS']:.0f} ms;"
            f" the bare peer loop: jitter p99 {peer_jitter:.3f} ms at worst, overruns {peer_overruns}"
        )
    print(f"lockstep over UDP, 20 s flight (realistic profile): {lockstep_factor():.1f}x real time")
    times = sorted(first_heartbeat_s() for _ in range(3))
    print(f"fc --udp PORT to the first HEARTBEAT on PORT: {times[1]:.2f} s (median of 3; worst {times[-1]:.2f} s)")


if __name__ == "__main__":
    main()
