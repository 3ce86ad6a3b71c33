"""What the parts of the autopilot share: its identity, MAVLink's bit masks and results,
the inputs it keeps."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from fc.process.position import GpsFix
from fc.process.power import BatteryReading
from fc.process.telemetry import STREAM_RATES_HZ

SYSTEM_ID = 1
COMPONENT_ID = 1
FORCE_MAGIC = 21196
FTP_ERR_FILE_NOT_FOUND = 10
PARAM_LIST_HOLDOFF_S = 1.0
"""A second PARAM_REQUEST_LIST this soon after one is ignored (single reads still answer)."""
ON_GROUND_ALTITUDE_M = 0.15
TOUCHDOWN_S = 1.0
PREARM_MAX_TILT_DEG = 15.0
PREARM_MAX_CLIMB_MPS = 0.5

ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE = 1, 2, 4
ATT_IGNORE_THRUST, ATT_IGNORE_ATTITUDE = 64, 128
POS_IGNORE_X, POS_IGNORE_Y, POS_IGNORE_Z = 1, 2, 4
POS_IGNORE_VX, POS_IGNORE_VY, POS_IGNORE_VZ = 8, 16, 32
POS_IGNORE_AX, POS_IGNORE_AY, POS_IGNORE_AZ = 64, 128, 256
POS_IGNORE_YAW, POS_IGNORE_YAW_RATE = 1024, 2048
POS_VERTICAL_ONLY = (
    POS_IGNORE_X | POS_IGNORE_Y | POS_IGNORE_VX | POS_IGNORE_VY | POS_IGNORE_AX | POS_IGNORE_AY
    | POS_IGNORE_YAW | POS_IGNORE_YAW_RATE
)  # fmt: skip
"""SET/POSITION_TARGET_LOCAL_NED type_mask that leaves only z, vz and afz: the vertical alone."""
POS_PLACE = POS_IGNORE_AX | POS_IGNORE_AY | POS_IGNORE_AZ | POS_IGNORE_YAW_RATE
"""The type_mask of a place to be and a velocity to have there, with a heading: no acceleration,
no yaw rate (what a position scenario's row sends)."""


def names_place(type_mask: int) -> bool:
    """Whether a position target's type mask gives its north and east (not ignored)."""
    return not type_mask & (POS_IGNORE_X | POS_IGNORE_Y)


ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
DENIED = mavlink.MAV_RESULT_DENIED
TEMPORARILY_REJECTED = mavlink.MAV_RESULT_TEMPORARILY_REJECTED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED


def default_interval(name: str) -> float:
    rate = STREAM_RATES_HZ[name]
    return 1.0 / rate if rate > 0 else math.inf


@dataclass
class SensorInput:
    """One frame from the plant: raw sensors and, when the plant sends it, the truth (13)."""

    gyro: np.ndarray
    accel: np.ndarray
    mag: np.ndarray
    baro_alt: float | None
    truth: np.ndarray | None
    dt: float
    gps_velocity: np.ndarray | None = None  # NED, m/s, on the frames with a new GPS sample
    gps_fix: GpsFix | None = None  # the whole fix of those frames (fc.process.position)
    battery: BatteryReading | None = None  # on the frames with a new BATTERY_STATUS (fc.process.power)


@dataclass
class AttitudeTarget:
    q: np.ndarray
    rates: np.ndarray
    mask: int
    t: float
    thrust: float | None = None  # the thrust field in [0, 1], unless the mask ignores it
    thrust_is_thrust: bool = False  # the link's meaning: collective thrust / maximum, else a climb rate


@dataclass
class AltitudeTarget:
    h: float | None
    dh: float
    ddh: float
    t: float
    rate_only: bool = False  # a climb rate without an altitude: h moves at dh each tick


def whole_number(value: float) -> int | None:
    """A COMMAND_LONG parameter read as an integer (a mode, a message id), or None when it is not
    a finite number in range: MAVSDK sends NaN in every parameter it does not use."""
    if not abs(value) < 2.0**31:  # NaN and inf fail this too
        return None
    return round(value)
