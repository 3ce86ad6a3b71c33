"""Loop health of the real-time fc: achieved rate, period jitter (p99) and overruns, idle and
under a ground-station flood, as fc itself reports them (NAMED_VALUE_FLOAT LOOP_HZ, JITTER_P99,
OVERRUNS; SYS_STATUS load); and the lockstep speed over UDP.

    python bench/bench_loop.py [--seconds 30] [--flood 5000]

Targets (issue 4): jitter p99 <= 0.5 ms and no overruns at the default rate, idle and under
5,000 messages/s; lockstep >= 20x real time for a 20 s flight.
"""

from __future__ import annotations

import argparse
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seconds", type=float, default=30.0)
    parser.add_argument("--flood", type=float, default=5000.0, help="messages per second")
    parser.add_argument("--priority", type=int, default=0, help="fc --priority (SCHED_FIFO; 0: normal)")
    args = parser.parse_args()
    extra = ("--priority", str(args.priority)) if args.priority else ()
    with fc_process(*extra) as (_proc, port):
        g = ScriptedGcs(port)
        g.wait_for("HEARTBEAT", timeout=15)
        g.wait_for("STATUSTEXT", timeout=15, condition=lambda m: "plant connected" in m.text)
        fc_address = next(iter(g.conn.clients))  # udpin: the address fc sends from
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
    rate = 250.0
    print(f"scheduling: {'SCHED_FIFO priority ' + str(args.priority) if args.priority else 'normal'}")
    for label, r in (("idle", idle), (f"flood {box[0] / args.seconds:.0f} msg/s", loaded)):
        print(
            f"real time, {args.seconds:g} s {label}: loop {r['LOOP_HZ_MIN']:.1f} Hz at worst"
            f" ({r['LOOP_HZ_MIN'] / rate:.3f}x nominal), jitter p99 {r['JITTER_P99']:.3f} ms at worst,"
            f" overruns {r['OVERRUNS']:.0f}, load {r['LOAD']:.0f} %, host steal {r['STEAL_MS']:.0f} ms"
        )
    print(f"lockstep over UDP, 20 s flight (realistic profile): {lockstep_factor():.1f}x real time")
    times = sorted(first_heartbeat_s() for _ in range(3))
    print(f"fc --udp PORT to the first HEARTBEAT on PORT: {times[1]:.2f} s (median of 3; worst {times[-1]:.2f} s)")


if __name__ == "__main__":
    main()
