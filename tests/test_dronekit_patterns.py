"""DroneKit-Python's guided-mode patterns (its guided_set_speed_yaw example: simple_goto,
send_ned_velocity, goto_position_target_local_ned), sent with pymavlink as DroneKit sends them,
on fc's GCS port: GUIDED, arm, NAV_TAKEOFF, then each way of saying where to go."""

from __future__ import annotations

import math

from gcs_script import ScriptedGcs, fc_process, mavlink, wall_paced
from test_qgc_connect import _ack, _wait

from fc.model.frames import ned_to_geodetic

VELOCITY_MASK = 0b0000111111000111  # DroneKit's send_ned_velocity: velocities only
POSITION_MASK = 0b0000111111111000  # DroneKit's goto_position_target_local_ned: positions only


def _position(g: ScriptedGcs):
    return _wait(g, "LOCAL_POSITION_NED")


@wall_paced
def test_dronekits_simple_goto_send_ned_velocity_and_goto_position_target_local_ned_fly(tmp_path):
    # at 2x, not 4x: the script sends its velocity once a second of the vehicle's clock, and at 4x
    # a 0.5 s stall of a loaded CI machine was 2 s of vehicle time without it (8 m flown, not 12)
    with fc_process("--speedup", "2") as (_fc, port):
        g = ScriptedGcs(port)
        try:
            _wait(g, "HEARTBEAT", timeout=60)
            g.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4)  # vehicle.mode = VehicleMode("GUIDED")
            for _ in range(60):  # vehicle.armed = True, until is_armable
                g.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
                if _ack(g, mavlink.MAV_CMD_COMPONENT_ARM_DISARM).result == mavlink.MAV_RESULT_ACCEPTED:
                    break
                _wait(g, "HEARTBEAT", timeout=2.0)
            g.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 4.0)  # simple_takeoff(4)
            _wait(g, "GLOBAL_POSITION_INT", lambda m: m.relative_alt > 3800, timeout=30)
            # simple_goto(LocationGlobalRelative): MISSION_ITEM, current = 2, GLOBAL_RELATIVE_ALT
            lat, lon, _ = ned_to_geodetic(10.0, 5.0, 0.0)
            g.mav.mission_item_send(1, 1, 0, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_CMD_NAV_WAYPOINT,
                                    2, 0, 0, 0, 0, 0, lat, lon, 6.0)  # fmt: skip
            goto_ack = _wait(g, "MISSION_ACK")
            reached = _wait(g, "LOCAL_POSITION_NED", lambda m: math.hypot(m.x - 10, m.y - 5) < 1.5, timeout=40)
            _wait(g, "LOCAL_POSITION_NED", lambda m: math.hypot(m.vx, m.vy) < 0.2, timeout=40)  # there, at rest
            # send_ned_velocity(0, 2, 0, 4): the same message once a second for 4 s (2 m/s east)
            before = _position(g)
            t0 = before.time_boot_ms
            for second in range(4):  # once a second of the vehicle's clock, whatever the host's load
                g.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, VELOCITY_MASK,
                                                         0, 0, 0, 0, 2.0, 0, 0, 0, 0, 0, 0)  # fmt: skip
                _wait(g, "LOCAL_POSITION_NED", lambda m, s=second: m.time_boot_ms >= t0 + 1000 * (s + 1), timeout=10)
            # it stops GUID_TIMEOUT (3 s) after the last message, then holds
            after = _wait(g, "LOCAL_POSITION_NED", lambda m: m.time_boot_ms >= t0 + 10_000, timeout=20)
            # goto_position_target_local_ned(-5, -5, -5)
            g.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, POSITION_MASK,
                                                     -5.0, -5.0, -5.0, 0, 0, 0, 0, 0, 0, 0, 0)  # fmt: skip
            back = _wait(g, "LOCAL_POSITION_NED", lambda m: math.hypot(m.x + 5, m.y + 5) < 1.0, timeout=40)
            mode = _wait(g, "HEARTBEAT").custom_mode
        finally:
            g.close()
    assert goto_ack.type == mavlink.MAV_MISSION_ACCEPTED and -reached.z > 5.0
    moved_east = after.y - before.y
    # 2 m/s from the first message to GUID_TIMEOUT (3 s) after the last (at 3 s), as ArduCopter flies it:
    # 12 m, less the speeding up and plus the stopping (each 0.7 m at MPC_ACC_HOR)
    assert 10.5 < moved_east < 13.5 and abs(after.x - before.x) < 1.0, (moved_east, after.x - before.x)
    assert abs(after.vy) < 0.3  # stopped after GUID_TIMEOUT
    assert abs(back.z + 5.0) < 0.5 and mode == 4  # still GUIDED: an ArduCopter position target holds
