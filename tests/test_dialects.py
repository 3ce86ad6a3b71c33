"""Both dialects, honestly (issue 18): ArduCopter's on the GCS link, PX4's on the offboard API
link; thrust means what the script's autopilot says; the fence is kept when the script flies
the thrust itself. In process (``sitl.inprocess``, real pymavlink datagrams on a real socket),
then against a real fc with MAVSDK-Python's offboard example and ArduCopter's GUIDED_NOGPS
pattern, each driven as its own examples drive it.
"""

import json
import math
import sys
from pathlib import Path

import pytest
from gcs_script import fc_process, free_udp_port
from pymavlink import mavutil
from test_clients import _client, _lines_until

from fc.process.dialects import DIALECTS
from fc.process.modes import ALT_HOLD, GUIDED, GUIDED_NOGPS, LAND, LOITER, POSHOLD, RTL
from sitl.inprocess import InProcessVehicle

mavlink = mavutil.mavlink
HERE = Path(__file__).resolve().parent
ARM, TAKEOFF, SET_MODE = 400, 22, 176
NAN, INF = math.nan, math.inf
LEVEL = [1.0, 0.0, 0.0, 0.0]
ATTITUDE_AND_THRUST = 0b111  # SET_ATTITUDE_TARGET: body rates ignored


def _vehicle(dialect: str, params: dict | None = None) -> InProcessVehicle:
    v = InProcessVehicle(profile="ideal", dialect=dialect)
    for name, value in (params or {}).items():
        v.autopilot.params.values[name] = float(value)
    v.autopilot.apply_params()
    client = mavutil.mavlink_connection(f"udpout:127.0.0.1:{v.gcs_port}", source_system=255, source_component=190)
    v.client, v.mav = client, client.mav
    return v


def _session(dialect: str):
    v = _vehicle(dialect)
    yield v
    v.client.close()
    v.close()


@pytest.fixture
def copter():
    yield from _session("ardupilot")


@pytest.fixture
def px4():
    yield from _session("px4")


def _heartbeats(v):
    if not hasattr(v, "_hb") or v.t - v._hb >= 0.5:
        v._hb = v.t
        v.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)


def _acks(v, command=SET_MODE):
    return [m.result for m in v.messages("COMMAND_ACK") if m.command == command]


def _arm(v):
    v.run(0.1)
    v.mav.command_long_send(1, 1, ARM, 0, 1, 0, 0, 0, 0, 0, 0)
    v.run(0.1, _heartbeats)
    assert v.autopilot.armed


def _hover(v, altitude=3.0):
    _arm(v)
    v.mav.command_long_send(1, 1, TAKEOFF, 0, 0, 0, 0, 0, 0, 0, altitude)
    v.run(altitude / v.autopilot.params["TKOFF_SPEED"] + 2.0, _heartbeats)
    assert -v.state[2] == pytest.approx(altitude, abs=0.05)


def _stream(thrust, q=LEVEL, mask=ATTITUDE_AND_THRUST):
    def send(v):
        _heartbeats(v)
        v.mav.set_attitude_target_send(0, 1, 1, mask, q, 0, 0, 0, thrust)

    return send


def _heartbeat_mode(v, dialect: str) -> str:
    """The autopilot's heartbeat in ``dialect``, packed and parsed again, named by pymavlink."""
    packer = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    (msg,) = mavlink.MAVLink(None).parse_buffer(v.autopilot.streams.heartbeat(DIALECTS[dialect]).pack(packer))
    assert msg.autopilot == DIALECTS[dialect].autopilot
    return mavutil.mode_string_v10(msg)


def test_each_link_names_the_mode_in_its_dialect_as_pymavlink_reads_it(px4):
    px4.run(0.2)
    assert (_heartbeat_mode(px4, "ardupilot"), _heartbeat_mode(px4, "px4")) == ("ALT_HOLD", "ALTCTL")
    _arm(px4)
    px4.mav.command_long_send(1, 1, TAKEOFF, 0, 0, 0, 0, 0, 0, 0, NAN)  # PX4's: MIS_TAKEOFF_ALT
    px4.run(0.5, _heartbeats)
    assert (_heartbeat_mode(px4, "ardupilot"), _heartbeat_mode(px4, "px4")) == ("LOITER", "TAKEOFF")
    px4.run(4.0, _heartbeats)
    assert -px4.state[2] == pytest.approx(px4.autopilot.params["MIS_TAKEOFF_ALT"], abs=0.05)
    assert (_heartbeat_mode(px4, "ardupilot"), _heartbeat_mode(px4, "px4")) == ("LOITER", "LOITER")  # as PX4
    px4.run(0.5, _stream(0.26))
    px4.mav.command_long_send(1, 1, SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)  # OFFBOARD, as MAVSDK sends it
    px4.run(0.2, _stream(0.26))
    assert (_heartbeat_mode(px4, "ardupilot"), _heartbeat_mode(px4, "px4")) == ("GUIDED", "OFFBOARD")
    px4.mav.command_long_send(1, 1, SET_MODE, 0, 1, 4, 6, 0, 0, 0, 0)  # AUTO.LAND
    px4.run(0.2, _heartbeats)
    assert (_heartbeat_mode(px4, "ardupilot"), _heartbeat_mode(px4, "px4")) == ("LAND", "LAND")


@pytest.mark.parametrize(
    ("main", "sub", "result", "mode", "said"),
    [
        (2, 0, mavlink.MAV_RESULT_ACCEPTED, ALT_HOLD, None),  # ALTCTL
        (3, 0, mavlink.MAV_RESULT_ACCEPTED, POSHOLD, None),  # POSCTL: without sticks, a position hold
        (4, 3, mavlink.MAV_RESULT_ACCEPTED, LOITER, None),
        (4, 5, mavlink.MAV_RESULT_ACCEPTED, RTL, None),
        (4, 4, mavlink.MAV_RESULT_DENIED, LOITER, "AUTO.MISSION refused: no mission"),  # where the takeoff left it
        (1, 0, mavlink.MAV_RESULT_DENIED, LOITER, "MANUAL refused"),
        (4, 6, mavlink.MAV_RESULT_ACCEPTED, LAND, None),
    ],
)
def test_px4_modes_on_the_offboard_link_fly_as_this_vehicle_can_or_are_refused_with_the_reason(
    px4, main, sub, result, mode, said
):
    _hover(px4)
    px4.mav.command_long_send(1, 1, SET_MODE, 0, 1, main, sub, 0, 0, 0, 0)
    px4.run(0.2, _heartbeats)
    assert _acks(px4) == [result]
    assert px4.autopilot.mode == mode
    if said:
        assert any(said in text for text in px4.statustexts())


def test_offboard_needs_a_stream_first_then_flies_the_one_streamed_before_the_switch(px4):
    _hover(px4)
    px4.mav.command_long_send(1, 1, SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)
    px4.run(0.2, _heartbeats)
    assert _acks(px4) == [mavlink.MAV_RESULT_DENIED]
    assert any("OFFBOARD refused: stream setpoints first" in t for t in px4.statustexts())
    half = math.radians(20.0) / 2
    roll20 = [math.cos(half), math.sin(half), 0.0, 0.0]
    px4.run(0.5, _stream(0.3, roll20))  # kept, not flown, not refused: PX4 takes setpoints before OFFBOARD
    assert px4.autopilot.mode == LOITER and px4.autopilot.setpoints.attitude is not None
    assert abs(math.degrees(px4.messages("ATTITUDE")[-1].roll)) < 0.5
    assert px4.autopilot.refusals.total() == 1  # the refused switch only
    px4.mav.command_long_send(1, 1, SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)
    px4.run(3.0, _stream(0.3, roll20))
    assert _acks(px4)[-1] == mavlink.MAV_RESULT_ACCEPTED
    assert math.degrees(px4.messages("ATTITUDE")[-1].roll) == pytest.approx(20.0, abs=0.5)


def test_a_horizontal_velocity_stream_alone_is_a_stream_for_offboard_and_for_its_failsafe(px4):
    """A stream of vx, vy with z and vz ignored (no altitude, no attitude target): PX4 takes it as
    OFFBOARD's stream. It was no stream: OFFBOARD was refused for want of one, and a script that
    went over to it from an attitude stream in OFFBOARD ended fc (its failsafe found no stream
    time: "max() arg is an empty sequence" in the tick)."""
    _hover(px4)

    def north(v):
        _heartbeats(v)
        v.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b110111100111, 0, 0, 0,
                                                 1.0, 0, 0, 0, 0, 0, 0, 0)  # fmt: skip

    px4.run(0.5, north)
    px4.mav.command_long_send(1, 1, SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)
    px4.run(4.0, north)
    assert _acks(px4) == [mavlink.MAV_RESULT_ACCEPTED] and px4.autopilot.mode == GUIDED
    assert px4.state[3] == pytest.approx(1.0, abs=0.05) and -px4.state[2] == pytest.approx(3.0, abs=0.05)
    px4.run(px4.autopilot.params["FS_SP_TIMEOUT"] + 0.5, _heartbeats)  # the stream stops
    assert px4.autopilot.mode == ALT_HOLD
    assert any("failsafe: setpoints silent" in t for t in px4.statustexts())
    px4.run(2.0, _stream(0.5, mask=0b111 | 64))  # OFFBOARD on a level attitude stream, thrust ignored
    px4.mav.command_long_send(1, 1, SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)
    px4.run(1.0, _stream(0.5, mask=0b111 | 64))
    px4.run(3.0, north)  # then the velocity alone
    assert px4.autopilot.mode == GUIDED and px4.state[3] == pytest.approx(1.0, abs=0.1)


def test_the_same_numbers_are_arducopter_modes_on_the_gcs_link_and_px4_set_mode_is_understood(copter):
    _hover(copter)
    copter.mav.command_long_send(1, 1, SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)  # ArduCopter's 6 is RTL, not OFFBOARD
    copter.run(0.2, _heartbeats)
    assert _acks(copter) == [mavlink.MAV_RESULT_ACCEPTED] and copter.autopilot.mode == RTL
    assert any("RTL: climbing" in t for t in copter.statustexts())
    copter.mav.command_long_send(1, 1, SET_MODE, 0, 1, 5, 0, 0, 0, 0, 0)  # LOITER: what MAVSDK asks for hold
    copter.run(0.2, _heartbeats)
    assert copter.autopilot.mode == LOITER
    copter.mav.set_mode_send(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6 << 16)  # PX4's OFFBOARD in SET_MODE
    copter.run(0.2, _heartbeats)
    assert copter.autopilot.mode == GUIDED
    copter.mav.set_mode_send(1, mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, GUIDED_NOGPS)
    copter.run(0.2, _heartbeats)
    assert copter.autopilot.mode == GUIDED_NOGPS


def test_arducopter_thrust_is_a_climb_rate_half_holds_and_the_rate_reaches_alt_vel_max(copter):
    _hover(copter)
    v_max = copter.autopilot.params["ALT_VEL_MAX"]
    copter.run(3.0, _stream(0.5))
    assert -copter.state[2] == pytest.approx(3.0, abs=0.02)
    assert copter.autopilot.setpoints.vertical == "climb"
    copter.run(1.0, _stream(0.75))  # a quarter above hold: half of ALT_VEL_MAX, once under way
    h1 = -copter.state[2]
    copter.run(2.0, _stream(0.75))
    assert (-copter.state[2] - h1) / 2.0 == pytest.approx(0.5 * v_max, rel=0.05)
    assert any("thrust as a climb rate" in t for t in copter.statustexts())


def test_an_altitude_stream_while_fresh_commands_the_vertical_axis_over_the_thrust_field(copter):
    _hover(copter)

    def both(v):
        _stream(1.0)(v)  # full climb, if thrust ruled
        v.mav.set_position_target_local_ned_send(
            0, 1, 1, mavlink.MAV_FRAME_LOCAL_NED, 0b110111111011, 0, 0, -4.0, *[0] * 8
        )

    copter.run(4.0, both)
    assert copter.autopilot.setpoints.vertical == "altitude"
    assert -copter.state[2] == pytest.approx(4.0, abs=0.05)
    copter.run(copter.autopilot.params["FS_SP_TIMEOUT"] + 1.0, _stream(0.5))  # the altitude stream went stale
    assert copter.autopilot.setpoints.vertical == "climb"
    assert -copter.state[2] == pytest.approx(4.0, abs=0.05)  # the climb starts from its last altitude


@pytest.mark.parametrize("dialect_options", [("px4", 0), ("ardupilot", 8)])
def test_direct_thrust_flies_the_collective_px4s_and_with_guid_options_bit_3(dialect_options):
    dialect, options = dialect_options
    v = _vehicle(dialect, {"GUID_OPTIONS": options})
    try:
        _hover(v)
        if dialect == "px4":
            v.run(0.2, _stream(0.3))
            v.mav.command_long_send(1, 1, SET_MODE, 0, 1, 6, 0, 0, 0, 0, 0)
        v.run(0.2, _stream(0.3))
        assert v.autopilot.setpoints.vertical == "thrust"
        h0, w0 = -v.state[2], -v.state[5]
        v.run(1.0, _stream(0.3))
        # the collective over its maximum, flown level: a = (0.3 T_max - m g) / m, with no law's altitude hold
        p = v.vehicle
        a = (0.3 * p.thrust_max - p.m * p.g) / p.m
        assert -v.state[2] - h0 == pytest.approx(w0 * 1.0 + 0.5 * a, rel=0.1)
    finally:
        v.client.close()
        v.close()


@pytest.mark.parametrize(("action", "mode"), [(1, RTL), (2, LAND)])
def test_a_direct_thrust_climb_through_the_fence_is_a_breach_and_fence_action_brings_it_back(copter, action, mode):
    copter.autopilot.params.values.update(GUID_OPTIONS=8.0, FENCE_ALT_MAX=6.0, FENCE_ACTION=float(action))
    _hover(copter)
    copter.run(3.0, _stream(0.3))
    texts = copter.statustexts()
    assert any(t.startswith("fence breach: altitude") for t in texts)
    assert copter.autopilot.mode == mode  # 1: RTL (ArduPilot's RTL-or-LAND), which returns under the fence
    peak = max(-m.z for m in copter.messages("LOCAL_POSITION_NED"))
    copter.run(8.0, _stream(0.3))  # the script streams on; neither mode takes setpoints
    assert -copter.state[2] < 6.0 < peak
    assert any(t.startswith("back inside the fence") for t in copter.statustexts())


@pytest.mark.parametrize("thrust", [NAN, INF, -0.1, 1.5])
@pytest.mark.parametrize("dialect", ["ardupilot", "px4"])
def test_a_thrust_outside_0_1_is_refused_counted_and_moves_nothing(dialect, thrust):
    v = _vehicle(dialect)
    try:
        _hover(v)
        before = v.autopilot.refusals.total("RJ_ATT_T")
        v.run(2.0, _stream(thrust))
        frames = round(2.0 * v.profile.imu_rate_hz)
        assert v.autopilot.refusals.total("RJ_ATT_T") - before == frames
        assert -v.state[2] == pytest.approx(3.0, abs=0.02)
        counters = {m.name: m.value for m in v.messages("NAMED_VALUE_INT")}
        assert counters["RJ_ATT_T"] > 0
    finally:
        v.client.close()
        v.close()


# ---- the real clients, against a real fc -----------------------------------------------------


def _events(lines):
    return {e["step"]: e for e in (json.loads(x) for x in lines if x.startswith("{")) if "step" in e}


def _fly_script(tmp_path, script: str, *args: str, fc_args: tuple = ()) -> tuple[dict, str]:
    """A client script against a real fc (LAND_SPEED 2 m/s, for the test's time): its steps, fc's output.
    An argument "API" is fc's offboard API port."""
    params = tmp_path / "fc.params"
    params.write_text("LAND_SPEED 2.0\n")
    with fc_process(*fc_args, params=str(params)) as (fc, port):
        argv = [str(fc.api_port) if a == "API" else str(port) if a == "GCS" else a for a in args]
        with _client([sys.executable, str(HERE / script), *argv], tmp_path) as client:
            lines = _lines_until(client, '"done"', timeout=150)
        assert fc.poll() is None
    steps = _events(lines)
    assert "done" in steps, "\n".join(lines)
    return steps, fc.output


def test_mavsdks_offboard_attitude_example_flies_on_the_offboard_api_link(tmp_path):
    # the example's thrusts are an x500's (hover near 60 %); this vehicle hovers at 25 %: the same
    # script, its thrust for this airframe, as a user would set it
    steps, output = _fly_script(tmp_path, "mavsdk_offboard_probe.py", "API", str(free_udp_port()), "0.30", "0.27")
    assert steps["connected"]["mode"] == "ALTCTL"
    assert steps["offboard"]["result"] == "ok"
    assert steps["up"]["modes"][-1] == "OFFBOARD" and steps["up"]["alt_max"] > 1.5  # 30 % > hover: it climbs
    assert steps["roll+30"]["roll_max"] == pytest.approx(30.0, abs=2.0)
    assert steps["roll-30"]["roll_min"] == pytest.approx(-30.0, abs=2.0)
    assert steps["stop"]["result"] == "ok" and steps["after_stop"]["mode"] == "HOLD"  # as this vehicle can: no position
    assert "landed" in steps
    assert "Traceback" not in output


def test_arducopters_guided_nogps_script_climbs_holds_and_descends_on_thrust_as_a_climb_rate(tmp_path):
    steps, _ = _fly_script(tmp_path, "ardupilot_nogps_script.py", "GCS", "3.0", fc_args=("--no-api",))
    assert steps["armed"]["mode"] == "GUIDED_NOGPS"
    assert steps["climbed"]["alt"] >= 2.85
    assert abs(steps["hold"]["alt_end"] - steps["hold"]["alt_start"]) < 0.1  # thrust 0.5 holds
    assert steps["roll"]["roll_max"] == pytest.approx(10.0, abs=1.0)
    expected = 2.0 * (0.3 - 0.5) * 2.0 * 3.0  # 2 s at (thrust - 0.5) * 2 * ALT_VEL_MAX (3 m/s)
    fell = steps["descend"]["alt_end"] - steps["descend"]["alt_start"]
    assert 0.75 <= fell / expected <= 1.05  # a little less: the descent takes a moment to start
    assert "landed" in steps
