"""The position loop and the navigator (fc.navigation) flown by the autopilot on the plant, in
lockstep in process: position steps, holds, GUIDED targets in their frames, go-to, RTL, missions
by the mission protocol, and what is refused."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mavlink

from fc.model.frames import euler_to_quat, geodetic_to_ned, ned_to_geodetic, quat_product, quat_to_euler
from fc.model.vehicle import P_WIND_E
from fc.navigation.position_control import sqrt_controller, tilt_of
from fc.process.dialects import DIALECTS
from fc.process.modes import ALT_HOLD, AUTO, CIRCLE, GUIDED, LOITER, RTL
from sitl.inprocess import InProcessVehicle

POSITION_ONLY = 0b110111111000  # x, y, z
VELOCITY_ONLY = 0b110111000111  # vx, vy, vz
NAN = math.nan


def _command(v: InProcessVehicle, command: int, *params: float) -> int:
    p = list(params) + [0.0] * (7 - len(params))
    v.autopilot.handle(mavlink.MAVLink_command_long_message(1, 1, command, 0, *p), v.t)
    return v.autopilot.replies.pop().result


def _airborne(profile: str = "ideal", altitude: float = 5.0, dialect: str = "ardupilot") -> InProcessVehicle:
    v = InProcessVehicle(profile, gcs_socket=False, seed=1, dialect=dialect)
    v.run(3.0)  # the EKF converges (ideal: the truth)
    assert _command(v, mavlink.MAV_CMD_DO_SET_MODE, 1, GUIDED) == mavlink.MAV_RESULT_ACCEPTED
    assert _command(v, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    assert _command(v, mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, altitude) == mavlink.MAV_RESULT_ACCEPTED
    v.run(altitude / v.autopilot.params["TKOFF_SPEED"] + 2.0)
    return v


def _target(v: InProcessVehicle, frame: int, mask: int, x=0.0, y=0.0, z=0.0, vx=0.0, vy=0.0, vz=0.0, yaw=0.0):
    v.autopilot.handle(
        mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, frame, mask, x, y, z, vx, vy, vz, 0, 0, 0,
                                                              yaw, 0),
        v.t,
    )  # fmt: skip


def _reposition(v: InProcessVehicle, north: float, east: float, altitude: float, yaw_deg: float = NAN) -> int:
    """MAVSDK's goto_location: DO_REPOSITION as COMMAND_INT, frame GLOBAL (AMSL), no heading."""
    lat, lon, amsl = ned_to_geodetic(north, east, -altitude)
    command = mavlink.MAVLink_command_int_message(
        1, 1, mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_CMD_DO_REPOSITION, 0, 0, -1, 1, 0, yaw_deg,
        round(lat * 1e7), round(lon * 1e7), amsl,
    )  # fmt: skip
    v.autopilot.handle(command, v.t)
    return v.autopilot.replies.pop().result


def _track(v: InProcessVehicle, seconds: float) -> np.ndarray:
    """[t, north, east, altitude] of the truth at each tick."""
    rows: list = []
    v.on_tick = lambda t: rows.append((t, v.state[0], v.state[1], -v.state[2]))
    v.run(seconds)
    v.on_tick = None
    return np.array(rows)


def test_the_sqrt_controller_meets_the_line_and_the_tilt_gives_the_acceleration():
    p, a = 0.95, 3.0
    edge = a / p**2
    assert sqrt_controller(edge, p, a) == pytest.approx(p * edge)
    assert sqrt_controller(edge * 1.0001, p, a) == pytest.approx(p * edge, rel=1e-3)  # continuous
    assert sqrt_controller(-50.0, p, a) == pytest.approx(-math.sqrt(2 * a * (50.0 - edge / 2)))
    g = 9.81

    def tilt(a_north: float, a_east: float, yaw: float) -> np.ndarray:
        q = quat_product(*euler_to_quat(0.0, 0.0, yaw), *tilt_of(a_north, a_east, math.cos(yaw), math.sin(yaw), g))
        return np.array(quat_to_euler(np.array(q)))

    roll, pitch, yaw = tilt(2.0, 0.0, 0.0)  # forward at heading north: nose down
    assert pitch == pytest.approx(-math.atan(2.0 / g)) and roll == pytest.approx(0.0) and yaw == 0.0
    roll, pitch, _ = tilt(0.0, 2.0, 0.0)  # east at heading north: roll right
    assert roll == pytest.approx(math.atan(2.0 / g)) and pitch == pytest.approx(0.0, abs=1e-12)
    roll, pitch, yaw = tilt(0.0, 2.0, math.pi / 2)  # east at heading east: nose down
    assert pitch == pytest.approx(-math.atan(2.0 / g)) and roll == pytest.approx(0.0, abs=1e-12)
    assert yaw == pytest.approx(math.pi / 2)
    # both at once, at a heading between: the module's atan formulas, roll after pitch
    a_n, a_e, yaw = 3.0, -4.0, math.radians(30.0)
    forward, right = math.cos(yaw) * a_n + math.sin(yaw) * a_e, -math.sin(yaw) * a_n + math.cos(yaw) * a_e
    pitch = math.atan(-forward / g)
    assert tilt(a_n, a_e, yaw) == pytest.approx([math.atan(right * math.cos(pitch) / g), pitch, yaw], abs=1e-12)


def test_a_10_m_position_step_rises_in_2_s_overshoots_under_5_percent_and_settles_in_8_s():
    v = _airborne()
    t0 = v.t
    _target(v, mavlink.MAV_FRAME_LOCAL_NED, POSITION_ONLY, 10.0, 0.0, -5.0)
    track = _track(v, 15.0)
    t, north = track[:, 0] - t0, track[:, 1]
    rise = t[np.argmax(north >= 9.0)] - t[np.argmax(north >= 1.0)]
    overshoot = (north.max() - 10.0) / 10.0 * 100.0
    outside = np.nonzero(np.abs(north - 10.0) > 0.2)[0]
    settling = t[outside[-1]]
    assert 1.0 < rise < 2.5 and overshoot < 5.0 and settling < 8.0, (rise, overshoot, settling)
    assert abs(track[-1, 2]) < 0.01 and track[-1, 3] == pytest.approx(5.0, abs=0.05)


def test_the_tilt_the_position_loop_asks_for_has_no_jumps_in_a_step_or_in_a_noisy_hold():
    """The law under test gets a tilt target with no steps: in a 10 m step, about 0.27 m/s^2 of
    acceleration a tick at most (1.6 deg: POS_FF_JERK's 0.24, the velocity PID's P term on the
    slewing command 0.02; the velocity command's slope fed forward unslewed jumped 25 deg in one
    report), and in a hold on the realistic profile's GPS noise a few
    hundredths of a degree a tick (unshaped, the noise moved the tilt by 0.8 deg a report RMS)."""
    from fc.model.frames import quat_to_euler

    def tilts(v: InProcessVehicle, seconds: float) -> np.ndarray:
        rows: list = []
        v.on_tick = lambda t: rows.append(quat_to_euler(v.autopilot.setpoint[0:4])[0:2])
        v.run(seconds)
        v.on_tick = None
        return np.degrees(np.array(rows))

    v = _airborne()
    _target(v, mavlink.MAV_FRAME_LOCAL_NED, POSITION_ONLY, 10.0, 0.0, -5.0)
    step = np.abs(np.diff(tilts(v, 6.0), axis=0))  # the acceleration, the braking and the settling
    assert step.max() < 2.0, step.max()
    assert step.max() > 0.5  # it does tilt: 20 deg and back
    noisy = _airborne("realistic")
    assert _command(noisy, mavlink.MAV_CMD_DO_SET_MODE, 1, LOITER) == mavlink.MAV_RESULT_ACCEPTED
    hold = np.abs(np.diff(tilts(noisy, 6.0)[250:], axis=0))  # after the first second of LOITER
    assert np.sqrt((hold**2).mean()) < 0.1 and hold.max() < 0.5, (np.sqrt((hold**2).mean()), hold.max())


def test_loiter_brakes_a_drifting_vehicle_and_holds_where_it_stopped():
    v = _airborne()
    half = math.radians(10.0) / 2
    roll10 = [math.cos(half), math.sin(half), 0.0, 0.0]
    for _ in range(2 * 50):  # 2 s of a 10 deg roll: it drifts east
        v.autopilot.handle(mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 64, roll10, 0, 0, 0, 0.5), v.t)
        v.run(0.02)
    assert v.state[4] > 1.0
    assert _command(v, mavlink.MAV_CMD_DO_SET_MODE, 1, LOITER) == mavlink.MAV_RESULT_ACCEPTED
    v.run(0.01)
    stopped = np.array(v.autopilot.navigation.nav.target.position)  # where a brake at MPC_ACC_HOR stops it
    assert stopped[1] - v.state[1] > 0.5  # ahead, not where LOITER began
    track = _track(v, 20.0)
    assert (track[:, 2] - stopped[1]).max() < 0.2 and np.abs(track[:, 1]).max() < 0.01  # no overshoot past it
    assert np.abs(track[-250:, 1:3] - stopped).max() < 0.05
    assert np.abs(v.state[3:5]).max() < 0.01 and track[-1, 3] == pytest.approx(5.0, abs=0.05)


def test_a_planned_acceleration_is_fed_forward_once_and_an_unplanned_one_is_the_commands_slope():
    """On a circle streamed with its velocity and centripetal acceleration (0.8 m/s^2), the vehicle
    exactly on it asks for the same acceleration as when the stream gives none: the sender's
    acceleration replaces the velocity command's own slope, which is the same v^2 / R. Added to it,
    the loop asked for 0.8 m/s^2 more. (Neither asks for v^2 / R itself: the D term, on the measured
    velocity's derivative as PX4's, opposes it, and the integral of a turning error lags it.)"""
    from fc.navigation.position_control import PositionController, PositionGains

    radius, speed, dt = 5.0, 2.0, 0.004
    w = speed / radius
    asked = {}
    for given_accel in (True, False):
        loop = PositionController(PositionGains(), 9.81)
        for k in range(2500):  # 10 s: the velocity command's shaping and the jerk limit settle
            a = w * k * dt
            c, s = math.cos(a), math.sin(a)
            p, v, acc = (radius * c, radius * s), (-speed * s, speed * c), (-speed * w * c, -speed * w * s)
            loop.update(p, v, (1.0, 0.0), p, v, acc if given_accel else None, dt=dt)
        asked[given_accel] = np.array(loop.acceleration)
    centripetal = np.array(acc)
    assert asked[True] == pytest.approx(asked[False], abs=0.02)
    inward = asked[True] @ centripetal / (speed * w)  # along the centripetal, m/s^2
    assert 0.0 < inward < 0.8, inward  # counted twice: 1.24


def _stream_circle(v: InProcessVehicle, mask: int, radius: float, speed: float, seconds: float) -> np.ndarray:
    """Stream a circle through the vehicle's position at 50 Hz in LOCAL_NED (``mask``: what of the
    position, velocity and acceleration it gives), as MAVSDK's offboard examples stream one; the
    truth's distance from its centre over the last half of ``seconds``."""
    w, t0, start = speed / radius, v.t, v.state[0:2].copy()
    rows: list = []

    def tick(t: float) -> None:
        s = t - t0
        c, n = math.cos(w * s), math.sin(w * s)
        if round(s * v.autopilot.rate_hz) % 5 == 0:
            target = (start[0] + radius * (c - 1.0), start[1] + radius * n, -5.0, -speed * n, speed * c, 0.0,
                      -speed * w * c, -speed * w * n, 0.0)  # fmt: skip
            v.autopilot.handle(
                mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, mask,
                                                                      *target, 0, 0),
                t,
            )  # fmt: skip
        if s > seconds / 2:
            rows.append(math.hypot(v.state[0] - start[0] + radius, v.state[1] - start[1]))

    v.on_tick = tick
    v.run(seconds)
    v.on_tick = None
    return np.array(rows)


def test_a_streamed_circle_flies_the_same_with_its_acceleration_as_without_it():
    """A sender's acceleration that is its velocity's slope changes nothing (added to the loop's
    own slope, it pulled the vehicle 0.25 m inside a 5 m circle at 2 m/s, 0.42 m from where the
    stream without it flies); an acceleration alone is integrated into the velocity flown."""
    with_accel = _stream_circle(_airborne(), 0b110000000000, 5.0, 2.0, 20.0) - 5.0
    without = _stream_circle(_airborne(), 0b110111000000, 5.0, 2.0, 20.0) - 5.0
    assert np.abs(with_accel).max() < 0.25 and np.abs(without).max() < 0.25, (with_accel.min(), without.min())
    assert abs(with_accel.mean() - without.mean()) < 0.1, (with_accel.mean(), without.mean())
    v = _airborne()  # MAVSDK's set_acceleration_ned: 1 m/s^2 north for 2 s
    for _ in range(20):
        v.autopilot.handle(
            mavlink.MAVLink_set_position_target_local_ned_message(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED,
                                                                  0b110000111111, 0, 0, 0, 0, 0, 0, 1.0, 0, 0, 0, 0),
            v.t,
        )  # fmt: skip
        v.run(0.1)
    assert v.state[3] == pytest.approx(2.0, abs=0.3) and abs(v.state[4]) < 0.05  # it fought a velocity of 0: 0.5


@pytest.mark.parametrize(
    ("frame", "yaw_first", "expect"),
    [
        (mavlink.MAV_FRAME_LOCAL_NED, 0.0, (10.0, 5.0)),
        (mavlink.MAV_FRAME_LOCAL_OFFSET_NED, 0.0, (10.0, 5.0)),  # about where it is (the origin)
        (mavlink.MAV_FRAME_BODY_OFFSET_NED, 90.0, (-5.0, 10.0)),  # forward is east: 10 m east, 5 m right (south)
    ],
)
def test_guided_position_targets_fly_in_their_frame_and_hold_there(frame, yaw_first, expect):
    v = _airborne()
    if yaw_first:
        assert _command(v, mavlink.MAV_CMD_CONDITION_YAW, yaw_first, 30, 1, 0) == mavlink.MAV_RESULT_ACCEPTED
        v.run(6.0)
    _target(v, frame, POSITION_ONLY | (1024 if yaw_first else 0), 10.0, 5.0, 0.0 if frame != 1 else -5.0)
    v.run(20.0)  # an ArduCopter position target holds: no setpoint failsafe after FS_SP_TIMEOUT
    assert v.autopilot.mode == GUIDED
    assert v.state[0:2] == pytest.approx(expect, abs=0.1)
    # offset frames: z is about the vehicle too (0: stay at 5 m)
    assert -v.state[2] == pytest.approx(5.0, abs=0.1)


def test_body_velocity_flies_forward_at_the_heading_and_stops_after_guid_timeout():
    v = _airborne()
    assert _command(v, mavlink.MAV_CMD_CONDITION_YAW, 90.0, 30, 1, 0) == mavlink.MAV_RESULT_ACCEPTED
    v.run(6.0)
    start = v.state[0:2].copy()
    for _ in range(5 * 10):  # 2 m/s forward for 5 s at 10 Hz, as MAVSDK's set_velocity_body
        _target(v, mavlink.MAV_FRAME_BODY_NED, VELOCITY_ONLY | 1024, vx=2.0)
        v.run(0.1)
    moved = v.state[0:2] - start
    assert moved[1] == pytest.approx(9.0, abs=1.5) and abs(moved[0]) < 0.3  # east, not backward or sideways
    v.run(v.autopilot.params["GUID_TIMEOUT"] + 6.0)
    assert any("GUID_TIMEOUT" in line for line in v.lines)
    assert np.abs(v.state[3:5]).max() < 0.1 and v.autopilot.mode == GUIDED


def test_global_int_targets_and_do_reposition_go_there_and_rtl_lands_home_and_disarms():
    v = _airborne()
    lat, lon, _ = ned_to_geodetic(-8.0, 6.0, 0.0)
    v.autopilot.handle(
        mavlink.MAVLink_set_position_target_global_int_message(
            0, 1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, POSITION_ONLY, round(lat * 1e7), round(lon * 1e7),
            7.0, 0, 0, 0, 0, 0, 0, 0, 0,
        ),
        v.t,
    )  # fmt: skip
    v.run(15.0)
    assert (v.state[0], v.state[1], -v.state[2]) == pytest.approx((-8.0, 6.0, 7.0), abs=0.1)
    assert _reposition(v, 20.0, 0.0, 6.0) == mavlink.MAV_RESULT_ACCEPTED
    v.run(15.0)
    assert (v.state[0], v.state[1], -v.state[2]) == pytest.approx((20.0, 0.0, 6.0), abs=0.1)
    assert _command(v, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == mavlink.MAV_RESULT_ACCEPTED
    assert v.autopilot.mode == RTL
    peak = _track(v, 15.0)[:, 3].max()
    assert peak == pytest.approx(v.autopilot.params["RTL_ALT"] / 100.0, abs=0.3)  # climbs first
    for _ in range(80):
        v.run(1.0)
        if not v.autopilot.armed:
            break
    assert not v.autopilot.armed and "disarmed: landed" in v.lines
    assert np.hypot(v.state[0], v.state[1]) < 0.3 and -v.state[2] < 0.05


def test_targets_that_are_no_place_are_refused_and_counted():
    v = _airborne()
    ap = v.autopilot
    _target(v, mavlink.MAV_FRAME_LOCAL_NED, POSITION_ONLY, NAN, 0.0, -5.0)
    _target(v, mavlink.MAV_FRAME_LOCAL_NED, VELOCITY_ONLY, vx=math.inf)
    _target(v, mavlink.MAV_FRAME_LOCAL_NED, VELOCITY_ONLY, vx=50.0)  # above MPC_XY_VEL_MAX
    _target(v, 99, POSITION_ONLY, 1.0, 0.0, -5.0)  # no frame
    assert ap.refusals.total("RJ_POS") == 4
    _target(v, mavlink.MAV_FRAME_LOCAL_NED, POSITION_ONLY, 400.0, 0.0, -5.0)  # beyond FENCE_RADIUS 300 m
    assert ap.refusals.total("RJ_FENCE") == 1
    lat, lon, _ = ned_to_geodetic(500.0, 0.0, 0.0)
    command = mavlink.MAVLink_command_int_message(
        1, 1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_CMD_DO_REPOSITION, 0, 0, -1, 1, 0, NAN,
        round(lat * 1e7), round(lon * 1e7), 5.0,
    )  # fmt: skip
    ap.handle(command, v.t)
    assert ap.replies.pop().result == mavlink.MAV_RESULT_DENIED
    v.run(3.0)
    assert np.abs(v.state[0:2]).max() < 0.01  # nothing moved it


def test_without_a_gps_a_hold_flies_as_alt_hold_and_rtl_and_go_to_are_refused():
    v = _airborne("realistic-nogps")
    assert _command(v, mavlink.MAV_CMD_DO_SET_MODE, 1, LOITER) == mavlink.MAV_RESULT_ACCEPTED
    assert v.autopilot.mode == ALT_HOLD
    assert any("LOITER flies as ALT_HOLD: LOITER needs a horizontal position estimate" in line for line in v.lines)
    assert _command(v, mavlink.MAV_CMD_DO_SET_MODE, 1, RTL) == mavlink.MAV_RESULT_DENIED
    assert _command(v, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == mavlink.MAV_RESULT_DENIED
    assert _command(v, mavlink.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, 47.4, 8.5, 5) == mavlink.MAV_RESULT_DENIED
    assert v.autopilot.mode == ALT_HOLD


class _Planner:
    """A ground station's side of the mission protocol, on the autopilot's handle/replies, from a
    link of ``dialect`` (fc.process.dialects.DIALECTS; None: the vehicle's GCS link's)."""

    def __init__(self, v: InProcessVehicle, dialect: str | None = None) -> None:
        self.v = v
        self.dialect = None if dialect is None else DIALECTS[dialect]

    def send(self, msg) -> list:
        msg._header = mavlink.MAVLink_header(msg.id, 0, 0, 255, 190)  # from system 255, component 190
        self.v.autopilot.handle(msg, self.v.t, self.dialect)
        out, self.v.autopilot.replies = self.v.autopilot.replies, []
        return out

    def upload(self, items: list, stop_after: int | None = None, mission_type: int = 0) -> list:
        answers = self.send(mavlink.MAVLink_mission_count_message(1, 1, len(items), mission_type))
        sent = 0
        while answers and answers[-1].get_type() == "MISSION_REQUEST_INT":
            if stop_after is not None and sent == stop_after:
                return answers
            answers = self.send(items[answers[-1].seq])
            sent += 1
        return answers

    def download(self, legacy: bool = False) -> list:
        (count,) = self.send(mavlink.MAVLink_mission_request_list_message(1, 1, 0))
        request = mavlink.MAVLink_mission_request_message if legacy else mavlink.MAVLink_mission_request_int_message
        return [self.send(request(1, 1, seq, 0))[0] for seq in range(count.count)]


def _item(seq, command, north=0.0, east=0.0, altitude=0.0, p1=0.0, p2=0.0, here=False, p3=0.0):
    lat, lon, _ = ned_to_geodetic(north, east, 0.0)
    x, y = (0, 0) if here else (round(lat * 1e7), round(lon * 1e7))
    return mavlink.MAVLink_mission_item_int_message(
        1, 1, seq, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command, 0, 1, p1, p2, p3, 0, x, y, altitude, 0
    )


def test_a_mission_uploads_downloads_and_flies_takeoff_waypoints_and_land_then_disarms():
    v = InProcessVehicle("ideal", gcs_socket=False)
    v.run(1.0)
    planner = _Planner(v)
    items = [
        _item(0, mavlink.MAV_CMD_NAV_WAYPOINT),  # ArduPilot's item 0: home
        _item(1, mavlink.MAV_CMD_NAV_TAKEOFF, altitude=4.0, here=True),
        _item(2, mavlink.MAV_CMD_NAV_WAYPOINT, 15.0, 0.0, 6.0, p1=2.0),  # hold 2 s
        _item(3, mavlink.MAV_CMD_DO_CHANGE_SPEED, p2=3.0),
        _item(4, mavlink.MAV_CMD_DO_SET_SERVO),  # accepted, skipped
        _item(5, mavlink.MAV_CMD_NAV_WAYPOINT, 15.0, 10.0, 6.0),
        _item(6, mavlink.MAV_CMD_NAV_LAND, here=True),
    ]
    (ack,) = planner.upload(items)
    assert ack.get_type() == "MISSION_ACK" and ack.type == mavlink.MAV_MISSION_ACCEPTED
    assert [m.command for m in planner.download()] == [m.command for m in items]
    assert [m.get_type() for m in planner.download(legacy=True)] == ["MISSION_ITEM"] * len(items)
    assert _command(v, mavlink.MAV_CMD_DO_SET_MODE, 1, AUTO) == mavlink.MAV_RESULT_ACCEPTED
    assert _command(v, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    for _ in range(120):
        v.run(1.0)
        if not v.autopilot.armed:
            break
    reached = [m.seq for m in v.messages("MISSION_ITEM_REACHED")]
    assert reached == [1, 2, 3, 5, 6], reached
    assert not v.autopilot.armed and "disarmed: landed" in v.lines
    assert np.hypot(v.state[0] - 15.0, v.state[1] - 10.0) < 2.0  # lands where item 6 began: within WPNAV_RADIUS
    assert any("item 4 (command 183) skipped" in line for line in v.lines)


def test_a_mission_circles_its_loiter_turns_jumps_back_and_loiters_at_its_last_place_for_ever():
    """ArduCopter's mission items that MAVProxy, QGroundControl and DroneKit plans use beyond
    waypoints: LOITER_TURNS (circle there, then go on), DO_JUMP (go on at an earlier item, so many
    times) and LOITER_UNLIM (hold there until moved on). They were refused at upload
    (UNSUPPORTED), and a DO_JUMP was skipped."""
    v = InProcessVehicle("ideal", gcs_socket=False)
    v.run(1.0)
    centre = (8.0, 6.0)
    items = [
        _item(0, mavlink.MAV_CMD_NAV_WAYPOINT),
        _item(1, mavlink.MAV_CMD_NAV_TAKEOFF, altitude=5.0, here=True),
        _item(2, mavlink.MAV_CMD_NAV_WAYPOINT, 8.0, 0.0, 5.0),
        _item(3, mavlink.MAV_CMD_NAV_LOITER_TURNS, *centre, 5.0, p1=0.5, p3=-5.0),  # half a turn, counter-clockwise
        _item(4, mavlink.MAV_CMD_DO_JUMP, p1=2, p2=1),  # items 2 and 3 once more
        _item(5, mavlink.MAV_CMD_NAV_LOITER_UNLIM, 0.0, -4.0, 5.0),
    ]
    assert _Planner(v).upload(items)[-1].type == mavlink.MAV_MISSION_ACCEPTED
    assert _command(v, mavlink.MAV_CMD_DO_SET_MODE, 1, AUTO) == mavlink.MAV_RESULT_ACCEPTED
    assert _command(v, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    rows: list = []

    def tick(_t: float) -> None:
        nav = v.autopilot.navigation.nav
        if nav.task == "mission" and nav.phase == "circle":
            rows.append((v.state[0] - centre[0], v.state[1] - centre[1], v.state[3], v.state[4]))

    v.on_tick = tick
    for _ in range(120):
        v.run(1.0)
        if [m.seq for m in v.messages("MISSION_ITEM_REACHED")][-1:] == [5]:
            break
    v.run(10.0)  # LOITER_UNLIM holds: the mission does not end
    reached = [m.seq for m in v.messages("MISSION_ITEM_REACHED")]
    assert reached == [1, 2, 3, 2, 3, 5], reached
    assert sum("3: 0.5 turns flown" in line for line in v.lines) == 2
    assert any("item 4: jump to item 2 (0 left)" in line for line in v.lines), v.lines
    dn, de, vn, ve = np.array(rows).T
    moving = np.hypot(vn, ve) > 1.0  # going round (it begins stopped, its approach settling)
    # on the circle, within 15 % of its radius while the point speeds up (it was 2.5 m off, when the
    # turn began at once, at the waypoint's pace and at the orbit's speed)
    assert np.abs(np.hypot(dn, de) - 5.0).max() < 0.75
    assert np.all(np.sign(dn * ve - de * vn)[moving] == -1.0) and moving.mean() > 0.8  # counter-clockwise
    assert v.autopilot.mode == AUTO and v.autopilot.armed and not any("mission complete" in x for x in v.lines)
    assert np.hypot(v.state[0], v.state[1] + 4.0) < 0.2 and -v.state[2] == pytest.approx(5.0, abs=0.1)


def test_loiter_turns_that_cannot_be_flown_are_refused_and_jumps_with_no_place_between_end_in_a_hold():
    from fc.navigation.mission import MissionItem, check

    def code(command, p1=0.0, p3=0.0):
        return check(MissionItem(1, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command, p1, 0.0, p3, z=5.0))

    assert code(mavlink.MAV_CMD_NAV_LOITER_TURNS, 0.0) == mavlink.MAV_MISSION_INVALID_PARAM1  # no turns
    assert code(mavlink.MAV_CMD_NAV_LOITER_TURNS, NAN) == mavlink.MAV_MISSION_INVALID_PARAM1
    assert code(mavlink.MAV_CMD_NAV_LOITER_TURNS, 2.0, 0.5) == mavlink.MAV_MISSION_INVALID_PARAM3  # under 1 m
    assert code(mavlink.MAV_CMD_NAV_LOITER_TURNS, 2.0, NAN) == mavlink.MAV_MISSION_ACCEPTED  # the default radius
    assert code(mavlink.MAV_CMD_NAV_LOITER_UNLIM) == mavlink.MAV_MISSION_ACCEPTED
    v = InProcessVehicle("ideal", gcs_socket=False)
    v.run(1.0)
    items = [
        _item(0, mavlink.MAV_CMD_NAV_WAYPOINT),
        _item(1, mavlink.MAV_CMD_NAV_TAKEOFF, altitude=3.0, here=True),
        _item(2, mavlink.MAV_CMD_DO_JUMP, p1=2, p2=-1),  # to itself, for ever
    ]
    assert _Planner(v).upload(items)[-1].type == mavlink.MAV_MISSION_ACCEPTED
    assert _command(v, mavlink.MAV_CMD_DO_SET_MODE, 1, AUTO) == mavlink.MAV_RESULT_ACCEPTED
    assert _command(v, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    v.run(5.0)
    assert any("item 2: jumps with no place between them" in line for line in v.lines)
    assert "mission complete: holding" in v.lines and v.autopilot.armed
    assert -v.state[2] == pytest.approx(3.0, abs=0.1)


def test_the_vehicle_numbers_a_missions_items_alike_whichever_link_uploaded_it():
    """One plan, uploaded by ArduCopter's link (home as item 0) or PX4's (no home, each item one
    lower, the DO_JUMP's target too): the vehicle's texts number its items from 1, as MAVProxy's and
    QGroundControl's plan lists and gcs mission fly do, both times."""
    from fc.process.dialects import PX4_AUTO, PX4_AUTO_MISSION

    plan = [
        (mavlink.MAV_CMD_NAV_TAKEOFF, {"altitude": 2.0, "here": True}),
        (mavlink.MAV_CMD_DO_CHANGE_SPEED, {"p1": 1.0, "p2": 3.0}),
        (mavlink.MAV_CMD_NAV_WAYPOINT, {"north": 2.0, "altitude": 2.0}),
        (mavlink.MAV_CMD_DO_JUMP, {"p1": 3.0, "p2": 1.0}),  # back to the waypoint, once (ArduCopter's numbers)
        (mavlink.MAV_CMD_NAV_LAND, {"here": True}),
    ]
    said = {}
    for dialect, first in (("ardupilot", 1), ("px4", 0)):
        v = InProcessVehicle("ideal", gcs_socket=False)
        v.run(1.0)
        items = [_item(0, mavlink.MAV_CMD_NAV_WAYPOINT)] if first else []
        for n, (command, fields) in enumerate(plan):
            if command == mavlink.MAV_CMD_DO_JUMP:
                fields = {**fields, "p1": fields["p1"] - 1 + first}
            items.append(_item(n + first, command, **fields))
        planner = _Planner(v, dialect)
        assert planner.upload(items)[-1].type == mavlink.MAV_MISSION_ACCEPTED
        mode = (1, PX4_AUTO, PX4_AUTO_MISSION) if dialect == "px4" else (1, AUTO)
        for command, params in ((mavlink.MAV_CMD_DO_SET_MODE, mode), (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1,))):
            (ack,) = planner.send(
                mavlink.MAVLink_command_long_message(1, 1, command, 0, *params, *[0.0] * (7 - len(params)))
            )
            assert ack.result == mavlink.MAV_RESULT_ACCEPTED
        for _ in range(40):
            v.run(1.0)
            if not v.autopilot.armed:
                break
        assert not v.autopilot.armed, v.lines[-5:]
        said[dialect] = [line for line in v.lines if line.startswith("mission: item")]
    assert said["px4"] == said["ardupilot"]
    assert said["px4"] == [
        "mission: item 1 TAKEOFF",
        "mission: item 2: speed 3 m/s",
        "mission: item 3 WAYPOINT",
        "mission: item 4: jump to item 3 (0 left)",
        "mission: item 3 WAYPOINT",
        "mission: item 5 LAND",
    ]


def test_a_missions_rtl_item_is_announced_before_what_rtl_then_says():
    v = InProcessVehicle("ideal", gcs_socket=False)
    v.run(1.0)
    items = [
        _item(0, mavlink.MAV_CMD_NAV_WAYPOINT),
        _item(1, mavlink.MAV_CMD_NAV_TAKEOFF, altitude=3.0, here=True),
        _item(2, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH),
    ]
    _Planner(v).upload(items)
    assert _command(v, mavlink.MAV_CMD_DO_SET_MODE, 1, AUTO) == mavlink.MAV_RESULT_ACCEPTED
    assert _command(v, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_ACCEPTED
    for _ in range(60):
        v.run(1.0)
        if any(line.startswith("RTL: climbing") for line in v.lines):
            break
    item = v.lines.index("mission: item 2 RETURN_TO_LAUNCH")
    climbing = next(i for i, line in enumerate(v.lines) if line.startswith("RTL: climbing"))
    assert item < climbing, v.lines


def test_a_broken_upload_leaves_the_old_plan_and_a_bad_item_gets_its_error_code():
    v = InProcessVehicle("ideal", gcs_socket=False)
    v.run(0.5)
    planner = _Planner(v)
    old = [_item(0, 16), _item(1, 22, altitude=3.0, here=True), _item(2, 16, 5.0, 0.0, 3.0)]
    assert planner.upload(old)[-1].type == mavlink.MAV_MISSION_ACCEPTED
    new = [_item(0, 16), _item(1, 16, 1.0, 1.0, 3.0), _item(2, 16, 2.0, 2.0, 3.0), _item(3, 16, 3.0, 3.0, 3.0)]
    planner.upload(new, stop_after=2)  # the planner goes away after two items
    v.run(1.5 * 7)  # five more requests, then given up
    requests = [m for m in v.sent if m.get_type() == "MISSION_REQUEST_INT"]
    assert len(requests) == 5 and all(m.seq == 2 for m in requests)
    (cancelled,) = v.messages("MISSION_ACK")
    assert cancelled.type == mavlink.MAV_MISSION_OPERATION_CANCELLED and v.autopilot.missions.upload is None
    assert len(planner.download()) == 3  # the old plan
    bad = _item(1, 16, 1.0, 1.0, 3.0)
    bad.x = 95 * 10**7  # latitude 95 deg
    answers = planner.upload([_item(0, 16), bad])
    assert answers[-1].type == mavlink.MAV_MISSION_INVALID_PARAM5_X
    unsupported = _item(1, mavlink.MAV_CMD_NAV_SPLINE_WAYPOINT, 1.0, 1.0, 3.0)  # not flown here
    assert planner.upload([_item(0, 16), unsupported])[-1].type == mavlink.MAV_MISSION_UNSUPPORTED
    assert len(planner.download()) == 3


@pytest.mark.parametrize("profile", ["ideal", "realistic"])
def test_loiter_holds_within_1_5_m_in_5_mps_of_wind_set_in_flight(profile):
    v = _airborne(profile)
    assert _command(v, mavlink.MAV_CMD_DO_SET_MODE, 1, LOITER) == mavlink.MAV_RESULT_ACCEPTED
    v.run(2.0)
    held = np.array(v.autopilot.navigation.nav.target.position)
    for name, value in (("SIM_WIND_SPD", 5.0), ("SIM_WIND_DIR", 270.0), ("SIM_WIND_TURB", 1.0)):  # from the west
        v.autopilot.handle(mavlink.MAVLink_param_set_message(1, 1, name.encode(), value, 9), v.t)
    assert v.autopilot.params["SIM_WIND_SPD"] == 5.0
    flown: list = []  # where the loop thinks it is: the truth (ideal), the EKF's estimate (realistic)
    v.on_tick = lambda t: flown.append(v.autopilot.state()[0:2].copy())
    v.run(30.0)
    assert v.plant.vp[P_WIND_E] > 3.0  # the air blows east in the plant
    off = np.hypot(*(np.array(flown) - held).T)
    assert off.max() < 1.5, off.max()
    if profile == "realistic":  # the truth is where the GPS says, to its wander (1 m sigma)
        assert np.hypot(*(v.state[0:2] - v.autopilot.state()[0:2])) < 3.0
    tilt = [abs(math.degrees(m.roll)) for m in v.messages("ATTITUDE")[-500:]]
    assert np.mean(tilt) > 0.5  # it leans into the wind: the wind was there


def test_drifting_beyond_fence_radius_is_a_breach_and_fence_action_returns_home():
    v = _airborne()
    v.autopilot.params.values["FENCE_RADIUS"] = 30.0
    half = math.radians(15.0) / 2
    roll15 = [math.cos(half), math.sin(half), 0.0, 0.0]
    for _ in range(20 * 50):  # an attitude stream that flies east, and on
        v.autopilot.handle(mavlink.MAVLink_set_attitude_target_message(0, 1, 1, 64, roll15, 0, 0, 0, 0.5), v.t)
        v.run(0.02)
        if v.autopilot.mode == RTL:
            break
    assert v.autopilot.mode == RTL
    assert any("beyond FENCE_RADIUS 30 m" in line for line in v.lines)
    assert 30.0 < np.hypot(*v.state[0:2]) < 40.0
    v.run(40.0)
    assert np.hypot(*v.state[0:2]) < 1.0 and any("back inside the fence" in line for line in v.lines)


def _heading_track(v: InProcessVehicle, seconds: float) -> np.ndarray:
    """[t, yaw (deg) of the truth, the heading fc asks the law for (deg)] at each tick."""
    from fc.model.frames import quat_to_euler

    rows: list = []
    v.on_tick = lambda t: rows.append(
        (t, math.degrees(quat_to_euler(v.state[6:10])[2]), math.degrees(v.autopilot.hold_yaw))
    )
    v.run(seconds)
    v.on_tick = None
    return np.array(rows)


@pytest.mark.parametrize(("behaviour", "param4"), [(0, NAN), (1, NAN), (2, NAN), (2, 0.0)])
def test_wp_yaw_behavior_faces_a_go_to_turning_at_60_deg_per_s_and_rtl_as_it_says(behaviour, param4):
    """ArduCopter's WP_YAW_BEHAVIOR: 0 keeps the heading; 1 faces the place it flies to, RTL's home
    included; 2 (the default) the same except in RTL. The turn is slewed at 60 deg/s. ArduCopter's
    DO_REPOSITION ignores its yaw (param4): MAVProxy's `guided LAT LON ALT` sends 0 there."""
    v = _airborne()
    v.autopilot.handle(mavlink.MAVLink_param_set_message(1, 1, b"WP_YAW_BEHAVIOR", behaviour, 9), v.t)
    assert v.autopilot.params["WP_YAW_BEHAVIOR"] == behaviour
    assert _reposition(v, -16.0, 12.0, 6.0, param4) == mavlink.MAV_RESULT_ACCEPTED  # 20 m away, bearing 143 deg
    going = _heading_track(v, 20.0)
    assert (v.state[0], v.state[1]) == pytest.approx((-16.0, 12.0), abs=0.2)  # the heading never stops it
    bearing = math.degrees(math.atan2(12.0, -16.0))
    if behaviour == 0:
        assert np.abs(going[:, 1]).max() < 3.0  # kept: the dash's tilts couple a degree or so into it
    else:
        assert going[-1, 1] == pytest.approx(bearing, abs=1.0)
        # the heading asked for turns at 60 deg/s, and the law follows it about half a second behind
        asked = np.diff(np.unwrap(np.radians(going[:, 2]))) / np.diff(going[:, 0])
        assert math.degrees(np.abs(asked).max()) == pytest.approx(60.0, rel=1e-6)
        assert going[-1, 2] == pytest.approx(bearing, abs=0.1)  # the leg's, from where it hovered
        when = going[np.abs(going[:, 2] - going[-1, 2]) < 1e-6, 0][0] - going[0, 0]
        assert when == pytest.approx(bearing / 60.0, abs=0.05)
        there = going[np.abs(going[:, 1] - bearing) < 1.0, 0][0] - going[0, 0]
        assert when < there < when + 2.5
    assert _command(v, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH) == mavlink.MAV_RESULT_ACCEPTED
    back = _heading_track(v, 25.0)
    home_bearing = bearing - 180.0  # from the go-to's place back to the origin
    facing_home = np.abs(back[:, 1] - home_bearing) < 2.0
    assert facing_home.any() == (behaviour == 1)


def _orbit(v: InProcessVehicle, radius: float, speed: float, yaw: float, centre: tuple, altitude: float,
           angle: float = 0.0) -> int:  # fmt: skip
    """MAVSDK's do_orbit: DO_ORBIT as COMMAND_INT in GLOBAL_INT (AMSL), as its example sends it."""
    lat, lon, amsl = ned_to_geodetic(centre[0], centre[1], -altitude)
    command = mavlink.MAVLink_command_int_message(
        1, 1, mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_CMD_DO_ORBIT, 0, 0, radius, speed, yaw, angle,
        round(lat * 1e7), round(lon * 1e7), amsl,
    )  # fmt: skip
    v.autopilot.handle(command, v.t)
    return v.autopilot.replies.pop().result


@pytest.mark.parametrize(("radius", "behaviour"), [(10.0, 0), (-6.0, 3)])
def test_do_orbit_flies_to_the_circle_then_round_it_at_its_speed_and_heading(radius, behaviour):
    v = _airborne(dialect="px4")
    assert not v.messages("ORBIT_EXECUTION_STATUS")  # only while orbiting
    centre = (12.0, -5.0)
    assert _orbit(v, radius, 2.0, behaviour, centre, 6.0) == mavlink.MAV_RESULT_ACCEPTED
    assert v.autopilot.mode == CIRCLE
    v.run(25.0)  # the approach (about 9 m) and a settle on the circle
    rows: list = []
    v.on_tick = lambda t: rows.append((*v.state[0:2], *v.state[3:5], -v.state[2], quat_to_euler(v.state[6:10])[2]))
    v.run(20.0)  # more than half a turn at 2 m/s
    n, e, vn, ve, up, yaw = np.array(rows).T
    dn, de = n - centre[0], e - centre[1]
    assert np.abs(np.hypot(dn, de) - abs(radius)).max() < 0.3  # on the circle
    assert np.abs(np.hypot(vn, ve) - 2.0).max() < 0.15 and np.abs(up - 6.0).max() < 0.1
    # the way round: clockwise (seen from above) when the radius is positive
    turning = np.sign(dn * ve - de * vn)  # NED: +1 clockwise
    assert np.all(turning == np.sign(radius))
    wanted = np.arctan2(-de, -dn) if behaviour == 0 else np.arctan2(ve, vn)  # the centre, or along
    assert np.degrees(np.abs(np.angle(np.exp(1j * (yaw - wanted))))).max() < 4.0
    assert any(line.startswith("orbit: on the circle") for line in v.lines)
    status = v.messages("ORBIT_EXECUTION_STATUS")[-1]  # the circle, as PX4 says it (QGroundControl draws it)
    north, east, down = geodetic_to_ned(status.x * 1e-7, status.y * 1e-7, status.z)
    assert status.radius == radius and status.frame == mavlink.MAV_FRAME_GLOBAL_INT
    assert (north, east, -down) == pytest.approx((*centre, 6.0), abs=0.02)


def test_do_orbit_refuses_what_it_cannot_fly_and_an_angle_ends_in_a_hold():
    v = _airborne(dialect="px4")
    far = (290.0, 0.0)
    assert _orbit(v, 20.0, 1.0, 0, far, 5.0) == mavlink.MAV_RESULT_DENIED  # the circle leaves the fence
    assert any("circle reaches 310 m from home, beyond the fence" in line for line in v.lines), v.lines[-3:]
    assert _orbit(v, 0.5, 1.0, 0, (5.0, 0.0), 5.0) == mavlink.MAV_RESULT_DENIED  # under 1 m
    assert _orbit(v, 5.0, -1.0, 0, (5.0, 0.0), 5.0) == mavlink.MAV_RESULT_DENIED
    assert v.autopilot.mode != CIRCLE
    # a quarter turn from where the vehicle meets the circle: then it holds there
    assert _orbit(v, 5.0, 2.0, 1, (0.0, 5.0), 5.0, math.pi / 2) == mavlink.MAV_RESULT_ACCEPTED
    for _ in range(40):
        v.run(1.0)
        if v.autopilot.navigation.nav.task == "hold":
            break
    assert v.autopilot.navigation.nav.task == "hold" and any("deg flown, holding" in line for line in v.lines)
    assert math.degrees(v.autopilot.navigation.nav.turned) == pytest.approx(90.0, abs=3.0)
    landed = InProcessVehicle("ideal", gcs_socket=False)
    landed.run(1.0)
    assert _orbit(landed, 10.0, 1.0, 0, (0.0, 0.0), 5.0) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED  # not armed


def test_an_orbits_circle_moves_with_the_estimate_when_it_jumps():
    from fc.navigation.navigator import Limits, Navigator, Orbit

    nav = Navigator(Limits())
    nav.orbit(Orbit((10.0, -5.0), 6.0, 2.0, 4.0, 0, math.inf), 0.0)
    nav.shift(1.5, -2.0)  # an EKF reset to the GPS moved the estimate's frame
    assert nav.orbit_spec[0] == (11.5, -7.0) and nav.home == (1.5, -2.0)


def test_a_missions_change_of_speed_beyond_the_loops_limit_is_flown_at_the_limit_and_said():
    """DO_CHANGE_SPEED as a command beyond MPC_XY_VEL_MAX is refused; in a mission (QGroundControl's
    sample plan asks 25 m/s) it cannot be, so it is flown at the limit and the vehicle says so."""
    from fc.navigation.mission import MissionItem
    from fc.navigation.navigator import Limits, Navigator

    nav = Navigator(Limits(speed_max=12.0))
    plan = [
        MissionItem(0, mavlink.MAV_FRAME_MISSION, mavlink.MAV_CMD_DO_CHANGE_SPEED, 1.0, 25.0, -1.0),
        MissionItem(1, mavlink.MAV_FRAME_LOCAL_NED, mavlink.MAV_CMD_NAV_WAYPOINT, x=400_000, z=-5.0),
    ]
    nav.fly_mission(plan, 0, (0.0, 0.0, 5.0), 0.0)
    assert nav.speed == 12.0 and nav.target.speed == 12.0 and nav.target.position == (40.0, 0.0)
    assert nav.events[0] == "mission: item 1: speed 25 m/s asked, 12 flown (MPC_XY_VEL_MAX)"  # the first item


def _fence_item(seq: int, command: int, north: float, east: float, p1: float):
    lat, lon, _ = ned_to_geodetic(north, east, 0.0)
    return mavlink.MAVLink_mission_item_int_message(
        1, 1, seq, mavlink.MAV_FRAME_GLOBAL, command, 0, 1, p1, 0, 0, 0, round(lat * 1e7), round(lon * 1e7), 0, 1
    )


def _square_and_hole(hole: tuple[float, float]) -> list:
    """An inclusion square 40 m across about the origin and an exclusion circle of 3 m at ``hole``,
    as QGroundControl's geofence uploads them."""
    corners = [(-20.0, -20.0), (20.0, -20.0), (20.0, 20.0), (-20.0, 20.0)]
    vertex = mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION
    items = [_fence_item(i, vertex, n, e, 4) for i, (n, e) in enumerate(corners)]
    return [*items, _fence_item(4, mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION, *hole, 3.0)]


def test_an_uploaded_fence_refuses_places_outside_it_ends_a_breach_with_rtl_and_keeps_a_vehicle_in_it_from_arming():
    fence = mavlink.MAV_MISSION_TYPE_FENCE
    grounded = InProcessVehicle("ideal", gcs_socket=False)
    grounded.run(2.0)
    (ack,) = _Planner(grounded).upload(_square_and_hole((0.0, 0.0)), mission_type=fence)  # a hole where it stands
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    assert _command(grounded, mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert "pre-arm: the vehicle is inside the fence's exclusion circle of 3 m about 0 m N, 0 m E" in grounded.lines

    v = _airborne("ideal", altitude=3.0)
    planner = _Planner(v)
    broken = _square_and_hole((-10.0, 10.0))[:3]  # a square's fourth vertex missing
    (ack,) = planner.upload(broken, mission_type=fence)
    assert ack.type == mavlink.MAV_MISSION_INVALID_PARAM1 and v.autopilot.missions.fence == []
    (ack,) = planner.upload(_square_and_hole((-10.0, 10.0)), mission_type=fence)
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED and len(v.autopilot.missions.fence) == 2
    go_to = (mavlink.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN)
    for north, east, why in [(30.0, 0.0, "the place is outside the fence's inclusion polygon of 4 vertices"),
                             (-10.0, 11.0, "the place is inside the fence's exclusion circle of 3 m")]:  # fmt: skip
        lat, lon, _ = ned_to_geodetic(north, east, 0.0)
        assert _command(v, *go_to, lat, lon, 3.0) == mavlink.MAV_RESULT_DENIED
        assert any(why in line for line in v.lines), v.lines[-3:]
        v.run(1.1)  # a refusal's reason is said at most once a second
    # a velocity stream north, as a script flies it: out through the square's edge, and back home
    v.on_tick = lambda t: _target(v, mavlink.MAV_FRAME_LOCAL_NED, VELOCITY_ONLY, vx=3.0)
    v.run(12.0)
    v.on_tick = None
    breach = [line for line in v.lines if line.startswith("fence breach")]
    assert breach == ["fence breach: outside the fence's inclusion polygon of 4 vertices"], v.lines[-12:]
    assert v.autopilot.mode == RTL and v.state[0] < 25.0  # turned back within a few metres of the edge


def test_rtl_returns_to_the_nearest_rally_point_or_home_when_home_is_nearer():
    from fc.navigation.navigator import Limits, Navigator
    from fc.process.autopilot.navigation import navigator_limits
    from fc.process.params import BY_NAME

    defaults = navigator_limits({name: spec.default for name, spec in BY_NAME.items()}, "ardupilot")
    assert defaults.rally_home and defaults.rally_limit == 300.0  # ArduPilot's RALLY_LIMIT_KM 0.3
    nav = Navigator(Limits())
    nav.rally_points = lambda: [(35.0, 5.0), (80.0, 0.0)]
    nav.return_to_launch((30.0, 0.0, 5.0), 0.0)
    assert nav.rtl_to == (35.0, 5.0) and nav.events[-1] == "RTL: climbing to 15.0 m, then rally point 1"
    nav.return_to_launch((10.0, 0.0, 5.0), 0.0)  # home is nearer: RALLY_INCL_HOME
    assert nav.rtl_to == (0.0, 0.0) and nav.events[-1].endswith("then home")
    nav.limits = Limits(rally_home=False)
    nav.return_to_launch((10.0, 0.0, 5.0), 0.0)
    assert nav.rtl_to == (35.0, 5.0)
    # a rally point left from another field (every one beyond RALLY_LIMIT_KM): home, and why
    nav.rally_points = lambda: [(35.0, 5.0), (80.0, 0.0)]
    nav.return_to_launch((-300.0, 20.0, 5.0), 0.0)
    assert nav.rtl_to == (0.0, 0.0)
    assert nav.events[-1] == (
        "RTL: climbing to 15.0 m, then home (rally point 1, the nearest, is 0.34 km away: beyond RALLY_LIMIT_KM)"
    )
    nav.limits = Limits(rally_home=False, rally_limit=0.0)  # no limit
    nav.return_to_launch((-300.0, 20.0, 5.0), 0.0)
    assert nav.rtl_to == (35.0, 5.0)

    # flown: a rally plan uploaded as QGroundControl's rally points are, then RTL from 25 m north
    v = _airborne("ideal", altitude=3.0)
    v.autopilot.handle(mavlink.MAVLink_param_set_message(1, 1, b"RTL_ALT", 300.0, 9), v.t)  # no climb: a short test
    point = _fence_item(0, mavlink.MAV_CMD_NAV_RALLY_POINT, 30.0, 6.0, 0.0)
    point.frame, point.z, point.mission_type = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, 3.0, 2
    (ack,) = _Planner(v).upload([point], mission_type=mavlink.MAV_MISSION_TYPE_RALLY)
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    lat, lon, _ = ned_to_geodetic(25.0, 0.0, 0.0)
    assert _command(v, mavlink.MAV_CMD_DO_REPOSITION, -1, 1, 0, NAN, lat, lon, 3.0) == mavlink.MAV_RESULT_ACCEPTED
    v.run(8.0)
    assert _command(v, mavlink.MAV_CMD_DO_SET_MODE, 1, RTL) == mavlink.MAV_RESULT_ACCEPTED
    for _ in range(40):
        v.run(1.0)
        if not v.autopilot.armed:
            break
    assert "RTL: rally point 1, landing" in v.lines and not v.autopilot.armed, v.lines[-6:]
    assert math.hypot(v.state[0] - 30.0, v.state[1] - 6.0) < 1.0  # landed there, not home


def test_auto_does_not_start_a_mission_whose_places_are_beyond_the_fence():
    """As PX4's geofence check of a mission: a waypoint outside an uploaded fence, or an altitude
    above FENCE_ALT_MAX, and AUTO is refused with the item named, not flown to a breach."""
    v = InProcessVehicle("ideal", gcs_socket=False)
    v.run(1.0)
    planner = _Planner(v)
    (ack,) = planner.upload(_square_and_hole((-10.0, 10.0)), mission_type=mavlink.MAV_MISSION_TYPE_FENCE)
    assert ack.type == mavlink.MAV_MISSION_ACCEPTED
    home = _item(0, mavlink.MAV_CMD_NAV_WAYPOINT)
    takeoff = _item(1, mavlink.MAV_CMD_NAV_TAKEOFF, altitude=4.0, here=True)
    circling = _item(2, mavlink.MAV_CMD_NAV_LOITER_TURNS, -10.0, 3.0, 4.0, p1=1.0, p3=5.0)  # passes 2 m from the hole
    for last, why in [
        (_item(2, mavlink.MAV_CMD_NAV_WAYPOINT, 30.0, 0.0, 4.0), "the place is outside the fence's inclusion polygon"),
        (circling, "the circle is inside the fence's exclusion circle"),
        (_item(2, mavlink.MAV_CMD_NAV_WAYPOINT, 5.0, 0.0, 150.0), "150 m is above the fence (FENCE_ALT_MAX 100 m)"),
    ]:
        (ack,) = planner.upload([home, takeoff, last])
        assert ack.type == mavlink.MAV_MISSION_ACCEPTED
        assert _command(v, mavlink.MAV_CMD_DO_SET_MODE, 1, AUTO) == mavlink.MAV_RESULT_DENIED
        said = v.lines[-1]
        assert said.startswith(
            f"AUTO refused: mission item 2 ({'WAYPOINT' if last.command == 16 else 'LOITER_TURNS'})"
        ), said
        assert why in said, said
        v.run(1.1)  # a refusal's reason is said at most once a second
    (ack,) = planner.upload([home, takeoff, _item(2, mavlink.MAV_CMD_NAV_WAYPOINT, 15.0, -15.0, 4.0)])
    assert _command(v, mavlink.MAV_CMD_DO_SET_MODE, 1, AUTO) == mavlink.MAV_RESULT_ACCEPTED  # inside: flown
