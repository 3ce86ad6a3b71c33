"""Bad input never moves the vehicle or stops fc, and every refusal is counted, not echoed.

The autopilot flies the plant in this process (``sitl.inprocess``), and a real pymavlink client
writes real datagrams to its GCS socket; every datagram is read and handled at a known time.
"""

import math

import pytest
from pymavlink import mavutil

from fc.process.autopilot import FTP_ERR_FILE_NOT_FOUND
from fc.process.modes import ALT_HOLD, GUIDED
from sitl.inprocess import InProcessVehicle

mavlink = mavutil.mavlink
ARM, TAKEOFF, LAND, SET_MODE = 400, 22, 21, 176
NAN, INF = math.nan, math.inf
Z_ONLY = 0b110111111011  # SET_POSITION_TARGET_LOCAL_NED: only z


@pytest.fixture
def vehicle():
    v = InProcessVehicle(profile="ideal")
    client = mavutil.mavlink_connection(f"udpout:127.0.0.1:{v.gcs_port}", source_system=255, source_component=190)
    v.client = client
    v.mav = client.mav
    yield v
    client.close()
    v.close()


def _acks(v, command):
    return [m.result for m in v.messages("COMMAND_ACK") if m.command == command]


def _hover(v, altitude=2.0):
    """Arm, take off to ``altitude``, settle in GUIDED; heartbeats keep the GCS failsafe quiet."""
    v.run(0.1)
    v.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    v.mav.command_long_send(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)
    v.run(0.1)
    assert v.autopilot.armed
    v.mav.command_long_send(1, 1, TAKEOFF, 0, 0, 0, 0, 0, 0, 0, altitude)
    v.run(altitude / v.autopilot.params["TKOFF_SPEED"] + 2.0, _heartbeats)
    assert v.autopilot.mode == GUIDED
    assert -v.state[2] == pytest.approx(altitude, abs=0.05)


def _heartbeats(v):
    if not hasattr(v, "_hb") or v.t - v._hb >= 1.0:
        v._hb = v.t
        v.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)


def test_mavsdk_style_arm_with_nan_in_every_unused_parameter_arms(vehicle):
    vehicle.run(0.1)
    vehicle.mav.command_long_send(1, 1, ARM, 0, 1, NAN, NAN, NAN, NAN, NAN, NAN)
    vehicle.run(0.1)
    assert _acks(vehicle, ARM) == [mavlink.MAV_RESULT_ACCEPTED]
    assert vehicle.autopilot.armed
    vehicle.mav.command_long_send(1, 1, ARM, 0, 0, NAN, NAN, NAN, NAN, NAN, NAN)
    vehicle.run(0.1)
    assert not vehicle.autopilot.armed


@pytest.mark.parametrize("value", [NAN, INF, -INF, 3.4e38, -3.4e38])
def test_every_command_with_a_bad_number_in_any_parameter_is_acknowledged_and_fc_carries_on(vehicle, value):
    commands = [ARM, SET_MODE, TAKEOFF, LAND, 511, 512, 520, 246, 31010, 0, 65535]
    sent = 0
    vehicle.run(0.05)
    for command in commands:
        for i in range(7):
            params = [0.0] * 7
            params[i] = value
            vehicle.mav.command_long_send(1, 1, command, 0, *params)
            sent += 1
        vehicle.mav.command_long_send(1, 0, command, 0, *([value] * 7))
        sent += 1
        vehicle.run(0.02)
    vehicle.run(0.1)
    assert len(vehicle.messages("COMMAND_ACK")) == sent
    assert vehicle.autopilot.refusals.total("RJ_ERROR") == 0
    assert not vehicle.autopilot.armed  # nothing armed it: a bad number is not "1"
    assert vehicle.messages("HEARTBEAT")  # still flying its loop


def test_ftp_is_answered_with_a_nak_addressed_to_the_sender(vehicle):
    request = bytearray(251)
    request[0:2] = (41).to_bytes(2, "little")
    request[2] = 7  # session
    request[3] = 4  # OpenFileRO: MAVProxy asks for @PARAM/param.pck
    vehicle.mav.file_transfer_protocol_send(0, 1, 1, request)
    vehicle.run(0.05)
    (nak,) = vehicle.messages("FILE_TRANSFER_PROTOCOL")
    payload = bytes(nak.payload)
    assert (nak.target_system, nak.target_component) == (255, 190)
    assert int.from_bytes(payload[0:2], "little") == 42
    assert payload[2] == 7 and payload[3] == 129 and payload[4] == 1 and payload[5] == 4
    assert payload[12] == FTP_ERR_FILE_NOT_FOUND == 10


def test_a_flood_of_bad_quaternions_is_counted_and_summarised_once_a_second(vehicle):
    _hover(vehicle)
    texts_before = len(vehicle.statustexts())

    def flood(v):
        _heartbeats(v)
        for _ in range(10):
            v.mav.set_attitude_target_send(0, 1, 1, 0b111, [2.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.5)

    vehicle.run(3.0, flood)
    ap = vehicle.autopilot
    frames = round(3.0 * vehicle.profile.imu_rate_hz)
    assert ap.refusals.total("RJ_ATT_Q") == 10 * frames
    texts = vehicle.statustexts()[texts_before:]
    about_q = [t for t in texts if "|q|" in t or "not unit" in t]
    assert 3 <= len(about_q) <= 5  # the first at once, then one summary a second
    assert any(t.startswith("ignored ") and "SET_ATTITUDE_TARGET" in t for t in about_q)
    counters = {m.name: m.value for m in vehicle.messages("NAMED_VALUE_INT")}
    assert counters["RJ_ATT_Q"] >= 10 * frames - 10 * vehicle.profile.imu_rate_hz  # sent at 1 Hz
    assert -vehicle.state[2] == pytest.approx(2.0, abs=0.05)


def test_a_nearly_unit_quaternion_is_normalised_and_flown(vehicle):
    _hover(vehicle)
    half = math.radians(10.0) / 2
    q = [math.cos(half) * 1.0009, math.sin(half) * 1.0009, 0.0, 0.0]

    def stream(v):
        _heartbeats(v)
        v.mav.set_attitude_target_send(0, 1, 1, 0b111, q, 0, 0, 0, 0.5)

    vehicle.run(2.0, stream)
    assert vehicle.autopilot.refusals.total("RJ_ATT_Q") == 0
    target = vehicle.messages("ATTITUDE_TARGET")[-1]
    assert math.sqrt(sum(c * c for c in target.q)) == pytest.approx(1.0, abs=1e-6)
    roll = math.degrees(vehicle.messages("ATTITUDE")[-1].roll)
    assert roll == pytest.approx(10.0, abs=0.5)


@pytest.mark.parametrize("z", [-1e6, -100.5, 0.5, NAN, INF])
def test_an_altitude_setpoint_outside_the_fence_is_refused_and_the_last_target_holds(vehicle, z):
    _hover(vehicle)

    def absurd(v):
        _heartbeats(v)
        v.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, Z_ONLY, 0, 0, z, *[0] * 8)

    vehicle.run(3.0, absurd)
    refusals = vehicle.autopilot.refusals
    assert refusals.total("RJ_FENCE") + refusals.total("RJ_ALT") == round(3.0 * vehicle.profile.imu_rate_hz)
    assert -vehicle.state[2] == pytest.approx(2.0, abs=0.05)


def test_a_takeoff_above_the_fence_is_denied(vehicle):
    vehicle.run(0.1)
    vehicle.mav.command_long_send(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)
    for altitude in (150.0, 1e9, NAN, -5.0):
        vehicle.mav.command_long_send(1, 1, TAKEOFF, 0, 0, 0, 0, 0, 0, 0, altitude)
    vehicle.run(0.5)
    assert _acks(vehicle, TAKEOFF) == [mavlink.MAV_RESULT_DENIED] * 4
    assert vehicle.autopilot.refusals.total("RJ_TKOFF") == 4
    assert -vehicle.state[2] < 0.05


def test_a_far_jump_inside_the_fence_climbs_no_faster_than_alt_vel_max(vehicle):
    _hover(vehicle)
    peak = 0.0

    def jump(v):
        nonlocal peak
        _heartbeats(v)
        v.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, Z_ONLY, 0, 0, -60.0, *[0] * 8)
        peak = max(peak, -v.state[5])

    vehicle.run(25.0, jump)
    limit = vehicle.autopilot.params["ALT_VEL_MAX"]
    assert limit == 3.0
    assert 0.95 * limit < peak <= limit * 1.01
    assert -vehicle.state[2] == pytest.approx(60.0, abs=0.5)


def test_fence_parameters_must_stay_ordered(vehicle):
    vehicle.mav.param_set_send(1, 1, b"FENCE_ALT_MIN", 150.0, mavlink.MAV_PARAM_TYPE_REAL32)
    vehicle.mav.param_set_send(1, 1, b"FENCE_ALT_MAX", 50.0, mavlink.MAV_PARAM_TYPE_REAL32)
    vehicle.run(0.1)
    params = vehicle.autopilot.params
    assert params["FENCE_ALT_MIN"] == 0.0 and params["FENCE_ALT_MAX"] == 50.0
    assert any("must be below FENCE_ALT_MAX" in t for t in vehicle.statustexts())


def test_setpoints_outside_guided_are_counted(vehicle):
    vehicle.run(0.1)
    assert vehicle.autopilot.mode == ALT_HOLD
    for _ in range(50):
        vehicle.mav.set_attitude_target_send(0, 1, 1, 0b111, [1.0, 0.0, 0.0, 0.0], 0, 0, 0, 0.5)
    vehicle.run(0.1)
    assert vehicle.autopilot.refusals.total("RJ_MODE") == 50
    assert sum("setpoints need GUIDED" in t or "outside GUIDED" in t for t in vehicle.statustexts()) == 1
