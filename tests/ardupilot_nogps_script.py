"""ArduCopter's GUIDED_NOGPS pattern with pymavlink, as ArduPilot's guide and DroneKit's
``set_attitude_target`` example fly it, unchanged but for the port: connect, GUIDED_NOGPS, arm,
climb on SET_ATTITUDE_TARGET thrust (0.7, then 0.6 near the target) until the relative altitude
of GLOBAL_POSITION_INT reaches it, hold at thrust 0.5, roll, descend at 0.3, LAND, wait for the
disarm. One JSON line a step, for tests/test_dialects.py.

    python tests/ardupilot_nogps_script.py GCS_PORT TARGET_ALTITUDE
"""

from __future__ import annotations

import json
import math
import sys
import time

from pymavlink import mavutil

DEFAULT_TAKEOFF_THRUST = 0.7
SMOOTH_TAKEOFF_THRUST = 0.6


def say(**fields) -> None:
    print(json.dumps(fields), flush=True)


def to_quaternion(roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0) -> list[float]:
    """ZYX Euler angles (deg) as [w, x, y, z]."""
    t0, t1 = math.cos(math.radians(yaw * 0.5)), math.sin(math.radians(yaw * 0.5))
    t2, t3 = math.cos(math.radians(roll * 0.5)), math.sin(math.radians(roll * 0.5))
    t4, t5 = math.cos(math.radians(pitch * 0.5)), math.sin(math.radians(pitch * 0.5))
    return [
        t0 * t2 * t4 + t1 * t3 * t5,
        t0 * t3 * t4 - t1 * t2 * t5,
        t0 * t2 * t5 + t1 * t3 * t4,
        t1 * t2 * t4 - t0 * t3 * t5,
    ]


class Copter:
    def __init__(self, port: int) -> None:
        self.master = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}")
        self.master.wait_heartbeat(timeout=60)
        self.alt = 0.0
        self.roll = 0.0
        self.last_hb = 0.0

    def pump(self) -> None:
        """Read what came (the altitude, the roll) and keep the GCS heartbeat going, as a GCS does."""
        while True:
            m = self.master.recv_match(blocking=False)
            if m is None:
                break
            if m.get_type() == "GLOBAL_POSITION_INT":
                self.alt = m.relative_alt / 1000.0
            elif m.get_type() == "ATTITUDE":
                self.roll = math.degrees(m.roll)
        if time.monotonic() - self.last_hb > 1.0:
            self.last_hb = time.monotonic()
            self.master.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_GCS, mavutil.mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)

    def set_attitude(self, roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0, thrust: float = 0.5) -> None:
        self.master.mav.set_attitude_target_send(
            0,
            self.master.target_system,
            self.master.target_component,
            0b00000100,  # ignore the yaw rate: attitude, roll and pitch rates 0, thrust
            to_quaternion(roll, pitch, yaw),
            0,
            0,
            0,
            thrust,
        )

    def hold_for(self, seconds: float, **attitude) -> tuple[float, float, float, float]:
        """Stream one attitude at 10 Hz for ``seconds``: (altitude at start, at end, min roll, max roll)."""
        self.pump()
        start = self.alt
        rolls = []
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.set_attitude(**attitude)
            time.sleep(0.1)
            self.pump()
            rolls.append(self.roll)
        return start, self.alt, min(rolls), max(rolls)


def main(port: int, target: float) -> None:
    c = Copter(port)
    say(step="heartbeat", system=c.master.target_system, mode=c.master.flightmode)
    c.master.set_mode(c.master.mode_mapping()["GUIDED_NOGPS"])
    end = time.monotonic() + 60
    while not c.master.motors_armed():  # "while not vehicle.is_armable": retry until pre-arm passes
        if time.monotonic() > end:
            say(step="armed", result="timeout")
            return
        c.master.arducopter_arm()
        c.master.recv_match(type="HEARTBEAT", blocking=True, timeout=1.0)
    say(step="armed", mode=c.master.flightmode)
    start = time.monotonic()
    while True:  # arm_and_takeoff_nogps
        c.pump()
        if c.alt >= target * 0.95:
            break
        thrust = SMOOTH_TAKEOFF_THRUST if c.alt >= target * 0.6 else DEFAULT_TAKEOFF_THRUST
        c.set_attitude(thrust=thrust)
        time.sleep(0.1)
        if time.monotonic() - start > 60:
            say(step="climb", result="timeout", alt=c.alt)
            return
    say(step="climbed", alt=c.alt, seconds=time.monotonic() - start)
    a0, a1, _, _ = c.hold_for(3.0, thrust=0.5)
    say(step="hold", alt_start=a0, alt_end=a1)
    a0, a1, lo, hi = c.hold_for(3.0, roll=10.0, thrust=0.5)
    say(step="roll", alt_start=a0, alt_end=a1, roll_min=lo, roll_max=hi)
    a0, a1, _, _ = c.hold_for(2.0, thrust=0.3)
    say(step="descend", alt_start=a0, alt_end=a1)
    c.master.set_mode(c.master.mode_mapping()["LAND"])
    end = time.monotonic() + 60
    while time.monotonic() < end:
        c.pump()
        if not c.master.motors_armed():
            say(step="landed", alt=c.alt)
            break
        time.sleep(0.1)
    say(step="done")


if __name__ == "__main__":
    main(int(sys.argv[1]), float(sys.argv[2]))
