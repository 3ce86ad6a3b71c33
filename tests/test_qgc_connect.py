"""QGroundControl's connect sequence and guided actions, replayed with pymavlink against a real fc
on its GCS port, as QGroundControl's ArduPilot plugin sends them (read from its source:
src/Vehicle/InitialConnectStateMachine.cc, src/Vehicle/StandardModes.cc,
src/Vehicle/ComponentInformation/RequestMetaDataTypeStateMachine.cc, src/FactSystem/ParameterManager.cc,
src/Vehicle/FTPManager.cc, src/MissionManager/PlanManager.cc, src/FirmwarePlugin/APM/APMFirmwarePlugin.cc).
Each request is answered at once (QGroundControl would otherwise wait out its timeouts), every
parameter its plugin reads by name is there, and no warning is said while it connects."""

from __future__ import annotations

import math
import struct

from gcs_script import ScriptedGcs, fc_process, mavlink

from fc.model.frames import ned_to_geodetic
from fc.process.compat_params import COMPATIBILITY

ANSWER_S = 1.5  # well inside QGroundControl's own timeouts (1-5 s a request)
QGC_READS = (
    # the setup pages (APMAirframeComponent, APMRadioComponent, APMSensorsComponent, APMFlightModesComponent)
    *COMPATIBILITY,
    # the toolbar's battery, status and mode indicators, and the guided actions
    "BATT_FS_LOW_ACT", "BATT_LOW_VOLT", "BATT_LOW_MAH", "BATT_CAPACITY", "FS_GCS_ENABLE", "FS_GCS_TIMEOUT",
    "RTL_ALT", "WPNAV_SPEED", "FENCE_ALT_MAX", "FENCE_RADIUS", "FENCE_ACTION", "LAND_SPEED",
)  # fmt: skip


def _wait(g: ScriptedGcs, kind: str, condition=None, timeout: float = ANSWER_S):
    """The next ``kind`` (with ``condition``), sending QGroundControl's heartbeat meanwhile."""
    return g.wait_for(kind, timeout, condition, heartbeat=True)


def _ack(g: ScriptedGcs, command: int, timeout: float = ANSWER_S):
    return _wait(g, "COMMAND_ACK", lambda m: m.command == command, timeout)


def _request_message(g: ScriptedGcs, msgid: int, param2: float = 0.0):
    g.mav.command_long_send(1, 1, mavlink.MAV_CMD_REQUEST_MESSAGE, 0, msgid, param2, 0, 0, 0, 0, 0)
    return _ack(g, mavlink.MAV_CMD_REQUEST_MESSAGE)


def _ftp_open_param_pck(g: ScriptedGcs, seq: int):
    path = b"@PARAM/param.pck?withdefaults=1"
    payload = struct.pack("<HBBBBBxI", seq, 0, 4, len(path), 0, 0, 0) + path  # OpenFileRO, as FTPManager
    g.mav.file_transfer_protocol_send(0, 1, 1, list(payload.ljust(251, b"\0")))
    return _wait(g, "FILE_TRANSFER_PROTOCOL")


def test_qgroundcontrols_connect_sequence_is_answered_at_once_with_every_parameter_and_no_warning():
    with fc_process("--speedup", "4") as (_fc, port):
        g = ScriptedGcs(port)
        try:
            _wait(g, "HEARTBEAT", lambda m: m.autopilot == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA, timeout=60)
            start = len(g.log)
            # stream rates, as QGroundControl's ArduPilot plugin asks for them
            g.mav.request_data_stream_send(1, 1, mavlink.MAV_DATA_STREAM_ALL, 4, 1)
            g.mav.command_long_send(1, 1, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, 0, 30, 100_000, 0, 0, 0, 0, 0)
            interval = _ack(g, mavlink.MAV_CMD_SET_MESSAGE_INTERVAL)
            version_ack = _request_message(g, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
            version = _wait(g, "AUTOPILOT_VERSION")
            modes_ack = _request_message(g, 435, 1)  # AVAILABLE_MODES
            metadata_ack = _request_message(g, 397)  # COMPONENT_METADATA
            information_ack = _request_message(g, 395)  # COMPONENT_INFORMATION
            nak = _ftp_open_param_pck(g, 1)
            g.mav.param_request_list_send(1, 0)
            first = _wait(g, "PARAM_VALUE")
            names = {first.param_id}
            while len(names) < first.param_count:
                names.add(_wait(g, "PARAM_VALUE", timeout=5).param_id)
            counts = {m.param_count for _, m in g.log if m.get_type() == "PARAM_VALUE"}
            plans = {}
            for mission_type in (0, 1, 2):  # the capability bits announce fence and rally plans
                g.mav.mission_request_list_send(1, 1, mission_type)
                count = _wait(g, "MISSION_COUNT", lambda m, k=mission_type: m.mission_type == k)
                items = []
                for seq in range(count.count):
                    g.mav.mission_request_int_send(1, 1, seq, mission_type)
                    items.append(_wait(g, "MISSION_ITEM_INT", lambda m, s=seq: m.seq == s))
                g.mav.mission_ack_send(1, 1, 0, mission_type)
                plans[mission_type] = items
            said = [m for _, m in g.log[start:] if m.get_type() == "STATUSTEXT"]
        finally:
            g.close()
    assert interval.result == mavlink.MAV_RESULT_ACCEPTED
    assert version_ack.result == mavlink.MAV_RESULT_ACCEPTED
    caps = version.capabilities
    assert caps & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE and caps & mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
    assert (version.flight_sw_version >> 24, version.flight_sw_version & 0xFF) == (4, mavlink.FIRMWARE_VERSION_TYPE_DEV)
    assert modes_ack.result == metadata_ack.result == information_ack.result == mavlink.MAV_RESULT_UNSUPPORTED
    assert nak.payload[3] == 129 and nak.payload[5] == 4 and nak.payload[12] == 10  # NAK of OpenFileRO: FileNotFound
    assert len(counts) == 1 and len(names) == first.param_count
    missing = [name for name in QGC_READS if name not in names]
    assert not missing, missing
    assert len(plans[0]) == 1 and plans[0][0].seq == 0  # home alone, as ArduPilot's
    assert plans[1] == [] and plans[2] == []
    warnings = [m.text for m in said if m.severity <= mavlink.MAV_SEVERITY_WARNING]
    assert not warnings, warnings


def test_qgroundcontrols_guided_actions_take_off_go_to_change_altitude_rtl_and_land():
    with fc_process("--speedup", "4") as (_fc, port):
        g = ScriptedGcs(port)
        try:
            _wait(g, "HEARTBEAT", timeout=60)
            # Takeoff: GUIDED, arm (retried until the EKF has converged), NAV_TAKEOFF
            g.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 4)
            assert _ack(g, mavlink.MAV_CMD_DO_SET_MODE).result == mavlink.MAV_RESULT_ACCEPTED
            for _ in range(60):  # once a heartbeat, as a user presses Arm again
                g.command(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1)
                if _ack(g, mavlink.MAV_CMD_COMPONENT_ARM_DISARM).result == mavlink.MAV_RESULT_ACCEPTED:
                    break
                _wait(g, "HEARTBEAT", timeout=2.0)
            g.command(mavlink.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 3.0)
            takeoff = _ack(g, mavlink.MAV_CMD_NAV_TAKEOFF)
            _wait(g, "GLOBAL_POSITION_INT", lambda m: m.relative_alt > 2900, timeout=30)
            # Go to location: COMMAND_INT DO_REPOSITION, frame GLOBAL, CHANGE_MODE, z AMSL
            lat, lon, amsl = ned_to_geodetic(12.0, -6.0, -3.0)
            g.mav.command_int_send(1, 1, mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_CMD_DO_REPOSITION, 0, 0, -1,
                                   mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, math.nan,
                                   round(lat * 1e7), round(lon * 1e7), amsl)  # fmt: skip
            goto = _ack(g, mavlink.MAV_CMD_DO_REPOSITION)
            there = _wait(g, "LOCAL_POSITION_NED", lambda m: math.hypot(m.x - 12.0, m.y + 6.0) < 1.5, timeout=40)
            # Change altitude: SET_POSITION_TARGET_LOCAL_NED in LOCAL_OFFSET_NED, mask 0xFFF8, 2 m up
            g.mav.set_position_target_local_ned_send(0, 1, 1, mavlink.MAV_FRAME_LOCAL_OFFSET_NED, 0xFFF8,
                                                     0, 0, -2.0, 0, 0, 0, 0, 0, 0, 0, 0)  # fmt: skip
            up = _wait(g, "GLOBAL_POSITION_INT", lambda m: m.relative_alt > 4800, timeout=30)
            # RTL: mode 6; it returns, lands and disarms
            g.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 6)
            rtl = _ack(g, mavlink.MAV_CMD_DO_SET_MODE)
            home = _wait(g, "LOCAL_POSITION_NED", lambda m: math.hypot(m.x, m.y) < 1.5 and -m.z > 4.0, timeout=60)
            # Land: mode 9, before RTL's own descent ends; then disarmed on the ground
            g.command(mavlink.MAV_CMD_DO_SET_MODE, 1, 9)
            land = _ack(g, mavlink.MAV_CMD_DO_SET_MODE)
            _wait(g, "HEARTBEAT", lambda m: not m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED, timeout=90)
        finally:
            g.close()
    assert takeoff.result == goto.result == rtl.result == land.result == mavlink.MAV_RESULT_ACCEPTED
    assert -there.z > 2.5 and up.relative_alt > 4800 and home is not None
