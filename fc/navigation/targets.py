"""What the position loop is asked for, and the frames MAVLink names it in.

A ``Target`` is a horizontal position (NE, m about the local origin), a velocity and an
acceleration (feed-forward with a position, the target without one), a heading or a yaw rate,
and a cruise speed. Its vertical part rides with it as an altitude (m, up) or a climb rate.

Frames, as ArduCopter (GCS_Mavlink / mode_guided) and PX4 (FlightTaskOffboard) read
SET_POSITION_TARGET_LOCAL_NED:

- LOCAL_NED: about the local origin; velocities NED;
- LOCAL_OFFSET_NED: the position about the vehicle; velocities NED;
- BODY_NED, BODY_FRD: positions about the vehicle and velocities, each rotated by the heading
  (forward, right, down);
- BODY_OFFSET_NED: as BODY_NED (ArduCopter reads both so).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

ABSOLUTE = (mavlink.MAV_FRAME_LOCAL_NED,)
OFFSET = (mavlink.MAV_FRAME_LOCAL_OFFSET_NED,)
BODY = (mavlink.MAV_FRAME_BODY_NED, mavlink.MAV_FRAME_BODY_OFFSET_NED, mavlink.MAV_FRAME_BODY_FRD)
LOCAL_FRAMES = ABSOLUTE + OFFSET + BODY
GLOBAL_AMSL = (mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT)
GLOBAL_RELATIVE = (
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,  # flat ground here: terrain is home's height
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
)
GLOBAL_FRAMES = GLOBAL_AMSL + GLOBAL_RELATIVE

POSITION_LIMIT_M = 1e5
"""A target farther than this from the origin (100 km) is no place this vehicle flies to."""


@dataclass
class Target:
    """One target of the position loop (see the module docstring); None: not asked for."""

    position: tuple[float, float] | None = None
    velocity: tuple[float, float] | None = None  # fed forward with a position
    accel: tuple[float, float] | None = None  # fed forward instead of the loop's own slope
    altitude: float | None = None  # m, up, about home
    climb: float = 0.0  # m/s, up: feed-forward with an altitude, the target without one
    yaw: float | None = None  # rad; None: the heading is kept
    yaw_rate: float | None = None  # rad/s
    speed: float = math.inf  # cruise speed toward the position (m/s)
    t: float = 0.0  # when it was set
    expires_s: float = math.inf  # a velocity or acceleration target older than this stops (GUID_TIMEOUT)
    land: bool = False  # descend at LAND_SPEED onto the position, and disarm on the ground

    @property
    def moving(self) -> bool:
        """A velocity or acceleration with no position to hold: it must be refreshed."""
        return self.position is None


def rotate_by_heading(forward: float, right: float, yaw: float) -> tuple[float, float]:
    """A body-horizontal (forward, right) vector in NE at heading ``yaw``."""
    c, s = math.cos(yaw), math.sin(yaw)
    return c * forward - s * right, s * forward + c * right


def local_to_ned(
    frame: int, x: float, y: float, z: float, here: tuple[float, float, float], yaw: float
) -> tuple[float, float, float]:
    """A position of ``frame`` in NED about the local origin; ``here`` is the vehicle's."""
    if frame in ABSOLUTE:
        return x, y, z
    if frame in BODY:
        x, y = rotate_by_heading(x, y, yaw)
    return here[0] + x, here[1] + y, here[2] + z


def velocity_to_ned(frame: int, vx: float, vy: float, yaw: float) -> tuple[float, float]:
    """A horizontal velocity or acceleration of ``frame`` in NE."""
    if frame in BODY:
        return rotate_by_heading(vx, vy, yaw)
    return vx, vy
