"""The plant link's messages, decoded for the autopilot: HIL_SENSOR, ODOMETRY (truth) and HIL_GPS
in, HIL_ACTUATOR_CONTROLS out (DESIGN.md, "MAVLink interfaces"). No sockets: the ``fc`` process
and the in-process vehicle (``sitl.inprocess``) both use these."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from fc.model.atmosphere import pressure_altitude_m
from fc.process.autopilot import SensorInput
from fc.process.position import GpsFix
from fc.process.power import BatteryReading
from fc.process.profiles import Profile

ABS_PRESSURE_BIT = 1 << 9


def sensor_frames(messages: Iterable) -> list[tuple]:
    """Sensor frames in arrival order, as (HIL_SENSOR, truth, GPS fix, battery): ODOMETRY (truth),
    HIL_GPS and BATTERY_STATUS come just before the HIL_SENSOR of their frame."""
    frames = []
    truth = gps = battery = None
    for msg in messages:
        kind = msg.get_type()
        if kind == "ODOMETRY":
            truth = np.array(
                [msg.x, msg.y, msg.z, msg.vx, msg.vy, msg.vz, *msg.q, msg.rollspeed, msg.pitchspeed, msg.yawspeed]
            )
        elif kind == "HIL_GPS":
            gps = GpsFix.of(msg)
        elif kind == "BATTERY_STATUS":
            battery = BatteryReading.of(msg)
        elif kind == "HIL_SENSOR":
            frames.append((msg, truth, gps, battery))
            truth = gps = battery = None
    return frames


def sensor_input(
    msg, truth: np.ndarray | None, gps: GpsFix | None, profile: Profile, battery: BatteryReading | None = None
) -> SensorInput:
    baro = pressure_altitude_m(msg.abs_pressure) if msg.fields_updated & ABS_PRESSURE_BIT else None
    return SensorInput(
        np.array([msg.xgyro, msg.ygyro, msg.zgyro]),
        np.array([msg.xacc, msg.yacc, msg.zacc]),
        np.array([msg.xmag, msg.ymag, msg.zmag]),
        baro,
        truth,
        1.0 / profile.imu_rate_hz,
        None if gps is None else gps.velocity,
        gps,
        battery,
    )


def actuator_controls(command: np.ndarray, rotor_max: float, armed: bool, time_usec: int, lockstep: bool):
    """HIL_ACTUATOR_CONTROLS: ``controls[0..3]`` = rotor speed command / rotor_max."""
    controls = [0.0] * 16
    for i in range(4):
        controls[i] = float(command[i]) / rotor_max
    mode = mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0
    return mavlink.MAVLink_hil_actuator_controls_message(time_usec, controls, mode, 1 if lockstep else 0)
