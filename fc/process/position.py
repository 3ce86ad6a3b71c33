"""The vehicle on a map: the plant's GPS fix as the GCS link reports it (GPS_RAW_INT,
GLOBAL_POSITION_INT), so that MAVSDK's health says its global position is good and a map
(QGroundControl's, MAVProxy's) has the vehicle on it.

The fix is the plant's HIL_GPS as it arrived: latitude and longitude of the local position about
``fc.model.frames.GPS_ORIGIN`` (the profile's velocity noise on the velocity; the position itself
is the truth's, to the centimetre of the message), 12 satellites, a 3D fix. Profiles without a
GPS (``ideal``, ``realistic-nogps``) send none, and then neither stream goes out. The altitudes of
GLOBAL_POSITION_INT are the controller's own (its estimate, or the truth with ``ideal``), above
home and above the sea as home's altitude plus that.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from fc.model.frames import GPS_ORIGIN, geodetic_to_ned

GPS_TIMEOUT_S = 1.0
"""A fix older than this is stale: SYS_STATUS says the GPS is unhealthy, and no position goes out."""


@dataclass(frozen=True)
class GpsFix:
    """One HIL_GPS of the plant, as its message has it (MAVLink's integer units)."""

    lat_e7: int
    lon_e7: int
    alt_mm: int  # above mean sea level
    eph_cm: int
    epv_cm: int
    velocity: np.ndarray  # NED, m/s
    cog_cdeg: int
    satellites: int
    fix_type: int

    def ned(self) -> np.ndarray:
        """The fix's position, NED about GPS_ORIGIN (m)."""
        return np.array(geodetic_to_ned(self.lat_e7 * 1e-7, self.lon_e7 * 1e-7, self.alt_mm * 1e-3))

    @classmethod
    def of(cls, msg) -> GpsFix | None:
        """The fix of a HIL_GPS message, or None when it has none (fix type below 3D)."""
        if msg.fix_type < 3:
            return None
        v = np.array([msg.vn, msg.ve, msg.vd], dtype=float) * 0.01
        return cls(msg.lat, msg.lon, msg.alt, msg.eph, msg.epv, v, msg.cog, msg.satellites_visible, msg.fix_type)


def gps_raw_int(fix: GpsFix, time_usec: int) -> mavlink.MAVLink_gps_raw_int_message:
    ground_speed = round(100.0 * math.hypot(fix.velocity[0], fix.velocity[1]))
    return mavlink.MAVLink_gps_raw_int_message(
        time_usec,
        fix.fix_type,
        fix.lat_e7,
        fix.lon_e7,
        fix.alt_mm,
        fix.eph_cm,
        fix.epv_cm,
        ground_speed,
        fix.cog_cdeg,
        fix.satellites,
    )


def global_position_int(
    fix: GpsFix, altitude_m: float, yaw_rad: float, time_boot_ms: int
) -> mavlink.MAVLink_global_position_int_message:
    """The fix's position and velocity, the controller's altitude above home, its heading."""
    vn, ve, vd = (round(100.0 * float(v)) for v in fix.velocity)
    return mavlink.MAVLink_global_position_int_message(
        time_boot_ms,
        fix.lat_e7,
        fix.lon_e7,
        round((GPS_ORIGIN[2] + altitude_m) * 1000.0),
        round(altitude_m * 1000.0),
        vn,
        ve,
        vd,
        round(math.degrees(yaw_rad) % 360.0 * 100.0) % 36000,
    )
