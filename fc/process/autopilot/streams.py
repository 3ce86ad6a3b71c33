"""Telemetry out: the streams at their intervals (fc.process.telemetry) and the messages a client asks for."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega
from pymavlink.dialects.v20 import common as mavlink

from fc.model.frames import attitude_angle, ned_to_geodetic, quat_to_euler
from fc.process.autopilot.base import (
    ACCEPTED,
    DENIED,
    ON_GROUND_ALTITUDE_M,
    POS_IGNORE_AX,
    POS_IGNORE_AY,
    POS_IGNORE_X,
    POS_IGNORE_Y,
    POS_IGNORE_YAW_RATE,
    POS_VERTICAL_ONLY,
    default_interval,
)
from fc.process.dialects import Dialect
from fc.process.missions import NO_MISSION_TOTAL
from fc.process.modes import AUTO, CIRCLE
from fc.process.position import global_position_int, gps_raw_int
from fc.process.power import battery_status, sys_status_battery
from fc.process.telemetry import STREAM_RATES_HZ

if TYPE_CHECKING:
    from fc.process.autopilot.core import Autopilot


class Streams:
    """Telemetry out, a part of ``Autopilot`` (fc.process.autopilot.core) with its own memory: each
    stream's interval (SET_MESSAGE_INTERVAL) and when it is next due. It reads the vehicle through
    the autopilot's attributes and queries and changes none of them."""

    def __init__(self, autopilot: Autopilot) -> None:
        self.ap = autopilot
        self.intervals = {name: default_interval(name) for name in STREAM_RATES_HZ}
        self.next_due = dict.fromkeys(STREAM_RATES_HZ, 0.0)

    def due(self, t: float) -> list:
        """Every stream that is due at vehicle time ``t``."""
        out = []
        for name, interval in self.intervals.items():
            if t >= self.next_due[name]:
                self.next_due[name] = max(self.next_due[name] + interval, t) if interval != math.inf else math.inf
                built = self.build(name, t)
                if built is not None:
                    out.extend(built if isinstance(built, list) else [built])
        return out

    def set_interval(self, msgid: int, interval_us: float, loop_rate_hz: float) -> tuple[int, str]:
        """SET_MESSAGE_INTERVAL's answer: a stream's interval (us; -1 stops it, 0 its default), no
        shorter than a loop period."""
        name = message_name(msgid)
        if name not in STREAM_RATES_HZ:
            return DENIED, f"set_message_interval: message {msgid} is not a stream of this vehicle"
        if interval_us < 0:
            self.intervals[name] = math.inf
        elif interval_us == 0:
            self.intervals[name] = default_interval(name)
        else:
            self.intervals[name] = max(interval_us * 1e-6, 1.0 / loop_rate_hz)
        return ACCEPTED, ""

    def _sim_state(self) -> mavlink.MAVLink_sim_state_message:
        """SIM_STATE: the plant's truth (attitude, position about GPS_ORIGIN, velocity)."""
        ap = self.ap
        x = ap.truth
        r, p, y = quat_to_euler(x[6:10])
        lat, lon, alt = ned_to_geodetic(float(x[0]), float(x[1]), float(x[2]))
        return mavlink.MAVLink_sim_state_message(
            *(float(v) for v in x[6:10]), r, p, y, 0.0, 0.0, 0.0, *(float(v) for v in x[10:13]),
            lat, lon, alt, 0.0, 0.0, *(float(v) for v in x[3:6]), round(lat * 1e7), round(lon * 1e7),
        )  # fmt: skip

    def _estimator_status(self, name: str, t: float):
        """ESTIMATOR_STATUS (MAVLink's) or EKF_STATUS_REPORT (ArduPilot's) of fc's estimator."""
        ap = self.ap
        s = ap.estimator.status()
        bits = (
            (s.attitude, mavlink.ESTIMATOR_ATTITUDE),
            (s.velocity_horizontal, mavlink.ESTIMATOR_VELOCITY_HORIZ),
            (s.velocity_vertical, mavlink.ESTIMATOR_VELOCITY_VERT),
            (s.position_horizontal, mavlink.ESTIMATOR_POS_HORIZ_REL | mavlink.ESTIMATOR_POS_HORIZ_ABS),
            (s.position_vertical, mavlink.ESTIMATOR_POS_VERT_ABS),
            (s.gps_glitch, mavlink.ESTIMATOR_GPS_GLITCH),
        )
        flags = sum(bit for on, bit in bits if on)
        if not ap.estimator.started:
            flags = ardupilotmega.EKF_UNINITIALIZED if name == "EKF_STATUS_REPORT" else 0
        if name == "ESTIMATOR_STATUS":
            return mavlink.MAVLink_estimator_status_message(
                int(t * 1e6), flags, s.velocity_ratio, s.position_ratio, s.height_ratio, s.mag_ratio, 0.0, 0.0,
                _finite(s.position_sigma_m), _finite(s.height_sigma_m),
            )  # fmt: skip
        if s.gps_glitch:  # ArduPilot's bit for it is not MAVLink's
            flags = (flags & ~mavlink.ESTIMATOR_GPS_GLITCH) | ardupilotmega.EKF_GPS_GLITCHING
        # ArduPilot's "variances" are the square roots of the test ratios (MAVProxy colours them at 0.5, 0.8)
        return ardupilotmega.MAVLink_ekf_status_report_message(
            flags, *(math.sqrt(max(r, 0.0)) for r in (s.velocity_ratio, s.position_ratio, s.height_ratio, s.mag_ratio)),
            0.0, 0.0,
        )  # fmt: skip

    def for_link(self, messages: list, dialect: Dialect) -> list:
        """``messages`` as ``dialect``'s link has them: the heartbeat in its autopilot's numbers, a
        mission's item numbers in its own (ArduCopter's link counts home as item 0, PX4's does not)."""
        ap = self.ap
        shift = ap.missions.shift(dialect.name == "ardupilot")
        ours = dialect is not ap.gcs_dialect
        if not shift and not ours:
            return messages
        out = []
        for m in messages:
            kind = m.get_type()
            if kind == "HEARTBEAT" and ours:
                m = self.heartbeat(dialect)
            elif kind == "MISSION_CURRENT" and shift:
                m = mavlink.MAVLink_mission_current_message(max(m.seq + shift, 0), m.total, m.mission_state)
            elif kind == "MISSION_ITEM_REACHED" and shift:
                m = mavlink.MAVLink_mission_item_reached_message(max(m.seq + shift, 0))
            out.append(m)
        return out

    def heartbeat(self, dialect: Dialect) -> mavlink.MAVLink_heartbeat_message:
        """HEARTBEAT in a link's dialect (``fc.process.dialects``): its autopilot and mode numbers."""
        ap = self.ap
        base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if ap.armed else 0)
        # BOOT until the plant is heard: a ground station should wait, not try to arm
        status = (
            mavlink.MAV_STATE_ACTIVE
            if ap.armed
            else (mavlink.MAV_STATE_STANDBY if ap.last_sensor_t is not None else mavlink.MAV_STATE_BOOT)
        )
        mode = dialect.custom_mode(ap.mode, ap.climb is not None, ap.hold_label)
        return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, dialect.autopilot, base, mode, status, 3)

    def build(self, name: str | None, t: float):
        """Message ``name`` as the vehicle is at ``t`` (a list for the multi-message ones), or None
        when there is nothing to say (no fix, no estimate yet, or not a message fc sends)."""
        ap = self.ap
        ms = int(t * 1000) & 0xFFFFFFFF
        x = ap.state()
        if name == "HEARTBEAT":
            return self.heartbeat(ap.gcs_dialect)
        if name == "SYS_STATUS":
            sensors = (
                mavlink.MAV_SYS_STATUS_SENSOR_3D_GYRO
                | mavlink.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                | mavlink.MAV_SYS_STATUS_SENSOR_3D_MAG
                | mavlink.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
            )
            healthy = sensors if ap.plant_alive(t) else 0
            sensors |= mavlink.MAV_SYS_STATUS_AHRS  # the estimate is a sensor too: healthy once converged
            if ap.profile.truth_to_controller or ap.estimator.not_converged() is None:
                healthy |= mavlink.MAV_SYS_STATUS_AHRS
            # the altitude fence is a sensor in MAVLink's sense: MAVProxy says "fence breach" unless healthy
            sensors |= mavlink.MAV_SYS_STATUS_GEOFENCE
            if ap.failsafes.fence_breach() is None:
                healthy |= mavlink.MAV_SYS_STATUS_GEOFENCE
            if ap.profile.gps_rate_hz > 0:  # MAVSDK's "global position ok" reads this bit
                sensors |= mavlink.MAV_SYS_STATUS_SENSOR_GPS
                if ap.gps_fix_now(t) is not None:
                    healthy |= mavlink.MAV_SYS_STATUS_SENSOR_GPS
            load = min(1000, int(ap.health.load() * 1000))
            comm = min(ap.refusals.total("RJ_FRAME") + ap.refusals.total("RJ_SIGN"), 65535)
            refused = min(ap.refusals.total(), 65535)
            overruns = min(ap.health.overruns, 65535)
            battery = ap.battery_now(t)
            if battery is not None:  # the plant's power module: a battery sensor, healthy while it reports
                sensors |= mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
                if not ap.failsafes.battery_fired:
                    healthy |= mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
            volts, amps, remaining = sys_status_battery(battery)  # "no battery" without a reading
            # errors_comm: datagrams that were not MAVLink for us; errors_count1: every refused input;
            # errors_count2: loop overruns
            return mavlink.MAVLink_sys_status_message(
                sensors, sensors, healthy, load, volts, amps, remaining, 0, comm, refused, overruns, 0, 0, 0, 0, 0
            )
        if name == "SIM_STATE":
            return None if ap.truth is None or ap.profile.truth_to_controller else self._sim_state()
        if name in ("ESTIMATOR_STATUS", "EKF_STATUS_REPORT"):
            return None if ap.profile.truth_to_controller else self._estimator_status(name, t)
        if name == "BATTERY_STATUS":
            battery = ap.battery_now(t)
            return None if battery is None else battery_status(battery)
        if name == "NAMED_VALUE_INT":
            counts = {"GCS_RX": ap.gcs_datagrams, **ap.refusals.counters()}
            if ap.params.law is not None:
                counts["GRD_TRIPS"] = ap.guard.trips
            return [
                mavlink.MAVLink_named_value_int_message(ms, name.encode(), min(n, 2**31 - 1))
                for name, n in counts.items()
            ]
        if name == "SYSTEM_TIME":
            return mavlink.MAVLink_system_time_message(int((ap.boot_wall + t) * 1e6), ms)
        if name == "NAMED_VALUE_FLOAT":
            h = ap.health
            out = [
                mavlink.MAVLink_named_value_float_message(ms, b"LOOP_HZ", h.achieved_rate_hz()),
                mavlink.MAVLink_named_value_float_message(ms, b"JITTER_P99", h.jitter_p99_ms()),
                mavlink.MAVLink_named_value_float_message(ms, b"OVERRUNS", float(h.overruns)),
            ]
            if ap.truth is not None and not ap.profile.truth_to_controller and ap.estimator.started:
                # only a simulator can say how wrong the estimate is: worth showing
                x = ap.estimator.state()
                error = math.degrees(attitude_angle(x[6:10], ap.truth[6:10]))
                out.append(mavlink.MAVLink_named_value_float_message(ms, b"EST_ATT", error))
                out.append(mavlink.MAVLink_named_value_float_message(ms, b"EST_ALT", float(ap.truth[2] - x[2])))
            return out
        if name in ("GPS_RAW_INT", "GLOBAL_POSITION_INT"):  # none without a fresh fix (fc.process.position)
            fix = ap.gps_fix_now(t)
            if fix is None:
                return None
            if name == "GPS_RAW_INT":
                return gps_raw_int(fix, int(t * 1e6))
            yaw = 0.0 if x is None else quat_to_euler(x[6:10])[2]
            return global_position_int(fix, ap.altitude(), yaw, ms)
        if name == "AUTOPILOT_VERSION":
            caps = (
                mavlink.MAV_PROTOCOL_CAPABILITY_MAVLINK2
                | mavlink.MAV_PROTOCOL_CAPABILITY_PARAM_FLOAT
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_ATTITUDE_TARGET
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                # the mission protocol's INT messages (fc.process.missions); without the bit MAVSDK
                # refuses its mission calls before it asks
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_GLOBAL_INT
                | mavlink.MAV_PROTOCOL_CAPABILITY_COMMAND_INT
                # fence plans are enforced and rally points flown to by RTL: the bits say they are taken
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_FENCE
                | mavlink.MAV_PROTOCOL_CAPABILITY_MISSION_RALLY
            )
            # flight_sw_version: the ArduCopter whose parameters and modes the GCS link speaks (4.6.0),
            # type DEV so that QGroundControl does not compare it with the latest stable release
            version = (4 << 24) | (6 << 16) | mavlink.FIRMWARE_VERSION_TYPE_DEV
            return mavlink.MAVLink_autopilot_version_message(
                caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0, [0] * 18
            )
        if name == "HOME_POSITION":  # asked for by MAVSDK and QGC; where the vehicle armed, on the ground
            north, east = ap.navigation.home
            lat, lon, alt = ned_to_geodetic(north, east, 0.0)
            return mavlink.MAVLink_home_position_message(
                round(lat * 1e7), round(lon * 1e7), round(alt * 1000), north, east, 0, [1.0, 0, 0, 0], 0, 0, 0, 0
            )
        if name == "MISSION_CURRENT":
            # total: the items flown, home excluded where the mission keeps it (MAVLink's
            # MISSION_CURRENT: on the last item seq == total); UINT16_MAX when there are none
            total = ap.missions.flown_count() or NO_MISSION_TOTAL
            if total == NO_MISSION_TOTAL:
                state = mavlink.MISSION_STATE_NO_MISSION
            elif ap.missions.complete:
                state = mavlink.MISSION_STATE_COMPLETE
            else:
                state = mavlink.MISSION_STATE_ACTIVE if ap.mode == AUTO else mavlink.MISSION_STATE_NOT_STARTED
            return mavlink.MAVLink_mission_current_message(ap.missions.current, total, state)
        if name == "ORBIT_EXECUTION_STATUS":  # the circle flown (PX4's, while in its Orbit)
            if ap.mode != CIRCLE or ap.navigation.nav.task != "orbit":
                return None
            orbit = ap.navigation.nav.orbit_spec
            lat, lon, amsl = ned_to_geodetic(*orbit.centre, -orbit.altitude)
            return mavlink.MAVLink_orbit_execution_status_message(
                int(t * 1e6), orbit.radius, mavlink.MAV_FRAME_GLOBAL_INT, round(lat * 1e7), round(lon * 1e7), amsl
            )
        if name == "EXTENDED_SYS_STATE":  # the landed state, which MAVSDK and QGC show
            landed = (
                mavlink.MAV_LANDED_STATE_IN_AIR
                if ap.armed and ap.altitude() > ON_GROUND_ALTITUDE_M
                else mavlink.MAV_LANDED_STATE_ON_GROUND
            )
            return mavlink.MAVLink_extended_sys_state_message(mavlink.MAV_VTOL_STATE_UNDEFINED, landed)
        if name == "SERVO_OUTPUT_RAW":
            pwm = [int(1000 + 1000 * min(max(w / ap.vehicle.rotor_max, 0.0), 1.0)) for w in ap.command]
            return mavlink.MAVLink_servo_output_raw_message(int(t * 1e6) & 0xFFFFFFFF, 0, *pwm, *([0] * 12))
        if x is None:
            return None
        if name == "ATTITUDE":
            r, p, y = quat_to_euler(x[6:10])
            return mavlink.MAVLink_attitude_message(ms, r, p, y, x[10], x[11], x[12])
        if name == "ATTITUDE_QUATERNION":
            return mavlink.MAVLink_attitude_quaternion_message(ms, *x[6:10], x[10], x[11], x[12], [1.0, 0.0, 0.0, 0.0])
        if name == "ATTITUDE_TARGET":
            sp = ap.setpoint
            thrust = float(ap.fc.last_wrench[0]) / ap.vehicle.thrust_max
            return mavlink.MAVLink_attitude_target_message(
                ms, 0, [float(v) for v in sp[0:4]], sp[4], sp[5], sp[6], min(max(thrust, 0.0), 1.0)
            )
        if name == "LOCAL_POSITION_NED":
            return mavlink.MAVLink_local_position_ned_message(ms, x[0], x[1], x[2], x[3], x[4], x[5])
        if name == "POSITION_TARGET_LOCAL_NED":
            sp = ap.setpoint
            target = ap.navigation.nav.target if ap.navigation.flying() else None
            if target is None:
                return mavlink.MAVLink_position_target_local_ned_message(
                    ms, mavlink.MAV_FRAME_LOCAL_NED, POS_VERTICAL_ONLY, 0, 0, -sp[10], 0, 0, -sp[11], 0, 0, -sp[12],
                    0, 0,
                )  # fmt: skip
            mask = POS_IGNORE_YAW_RATE | POS_IGNORE_AX | POS_IGNORE_AY
            north, east = target.position if target.position is not None else (0.0, 0.0)
            if target.position is None:
                mask |= POS_IGNORE_X | POS_IGNORE_Y
            yaw = quat_to_euler(sp[0:4])[2]
            vn, ve = ap.navigation.position_loop.v_cmd
            return mavlink.MAVLink_position_target_local_ned_message(
                ms, mavlink.MAV_FRAME_LOCAL_NED, mask, north, east, -sp[10], vn, ve, -sp[11], 0, 0, -sp[12], yaw, 0
            )
        return None


def message_name(msgid: int) -> str | None:
    """The name of MAVLink message ``msgid`` in the common set, or None."""
    cls = mavlink.mavlink_map.get(msgid)
    return None if cls is None else cls.msgname


def _finite(value: float) -> float:
    return value if math.isfinite(value) else 0.0
