"""Resident memory of fc and sitl over an hour of flight (lockstep, so it takes minutes).

    python bench/bench_memory.py [--hours 1] [--real-time]

A ground station arms, takes off to 2 m, and streams a slowly swinging roll target (GUIDED) for the
whole flight; fc's and sitl's VmRSS are sampled as the flight goes. Target (issue 4): each under
150 MB after an hour, and no growth over time.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from gcs_script import ScriptedGcs, fc_process, mavlink


def rss_mb(pid: int) -> float:
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return math.nan


def children(pid: int) -> list[int]:
    with open(f"/proc/{pid}/task/{pid}/children") as f:
        return [int(p) for p in f.read().split()]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--hours", type=float, default=1.0)
    parser.add_argument("--real-time", action="store_true", help="fly in real time (an hour takes an hour)")
    args = parser.parse_args()
    flight_s = args.hours * 3600.0
    clock = () if args.real_time else ("--lockstep",)
    with fc_process(*clock, "--duration", str(flight_s + 30)) as (proc, port):
        g = ScriptedGcs(port)
        g.wait_for("HEARTBEAT", timeout=15)
        g.wait_for("STATUSTEXT", timeout=15, condition=lambda m: "plant connected" in m.text)
        sitl = children(proc.pid)[0]

        def heartbeat():
            g.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

        for _ in range(100):  # arm once the estimator is valid (wall-clock retries, lockstep is fast)
            heartbeat()
            g.command(400, 1)
            ack = g.wait_for("COMMAND_ACK", timeout=5)
            if ack.result == 0:
                break
            time.sleep(0.05)
        g.command(22, 0, 0, 0, 0, 0, 0, 2.0)
        samples = []
        t_vehicle = 0.0
        next_sample = 0.0
        while t_vehicle < flight_s:
            heartbeat()
            g.attitude_target(10.0 * math.sin(t_vehicle / 20.0))
            m = g.conn.recv_match(type="ATTITUDE", blocking=True, timeout=5)
            if m is None:
                raise SystemExit("fc stopped answering")
            while (more := g.conn.recv_match(type="ATTITUDE", blocking=False)) is not None:
                m = more
            t_vehicle = m.time_boot_ms / 1000.0
            if t_vehicle >= next_sample:
                samples.append((t_vehicle, rss_mb(proc.pid), rss_mb(sitl)))
                print(
                    f"t = {t_vehicle / 60:5.1f} min: fc {samples[-1][1]:6.1f} MB, sitl {samples[-1][2]:6.1f} MB",
                    flush=True,
                )
                next_sample += flight_s / 12
            time.sleep(0.01)
        samples.append((t_vehicle, rss_mb(proc.pid), rss_mb(sitl)))
        g.close()
    first, last = samples[1], samples[-1]  # after the first sample: start-up allocations done
    print(
        f"after {last[0] / 3600:.2f} h of flight: fc {last[1]:.1f} MB (growth {last[1] - first[1]:+.1f} MB since"
        f" t = {first[0] / 60:.0f} min), sitl {last[2]:.1f} MB (growth {last[2] - first[2]:+.1f} MB)"
    )


if __name__ == "__main__":
    main()
