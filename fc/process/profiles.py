"""Timing profiles (``fc/data/profiles/*.toml``): what the plant measures and how the rotors respond.

Both processes read the same file: ``sitl`` for its sensor models, motor lag and latency, ``fc``
for whether it flies on the truth (``ideal``) or on its own estimate (``realistic``, aided by GPS
velocity; ``realistic-nogps``, IMU, magnetometer and baro only).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from pathlib import Path

from fc.process.inputs import read_toml

PROFILE_DIR = Path(__file__).resolve().parents[1] / "data" / "profiles"


@dataclass(frozen=True)
class Profile:
    name: str
    description: str
    truth_to_controller: bool
    physics_rate_hz: float
    imu_rate_hz: float
    baro_rate_hz: float
    gyro_noise: float
    gyro_bias: tuple[float, float, float]
    accel_noise: float
    accel_bias: tuple[float, float, float]
    mag_noise: float
    baro_noise_m: float
    motor_tau: float
    actuator_latency_frames: int
    gps_rate_hz: float = 0.0  # GPS velocity (HIL_GPS); 0: no GPS
    gps_velocity_noise: float = 0.0  # m/s
    gps_position_noise: float = 0.0  # m, 1 sigma, horizontal (vertical 1.5 times): the fix's wander
    gps_position_tau: float = 10.0  # s: that wander's correlation time (a first-order Gauss-Markov error)
    gps_delay_s: float = 0.0  # s: the fix reaches fc this late (a u-blox M8 reports 0.12 s; PX4's EKF2_GPS_DELAY 0.11)

    @property
    def baro_every(self) -> int:
        """IMU frames per baro sample."""
        return max(1, round(self.imu_rate_hz / self.baro_rate_hz))

    @property
    def gps_delay_frames(self) -> int:
        """IMU frames between a fix's measurement and its arrival."""
        return round(self.gps_delay_s * self.imu_rate_hz)

    @property
    def gps_every(self) -> int:
        """IMU frames per GPS sample (0: no GPS)."""
        return max(1, round(self.imu_rate_hz / self.gps_rate_hz)) if self.gps_rate_hz > 0 else 0


def profile_names() -> tuple[str, ...]:
    return tuple(sorted(p.stem for p in PROFILE_DIR.glob("*.toml")))


def load_profile(name_or_path: str) -> Profile:
    """A profile by name (``ideal``, ``realistic``) or from a TOML file of the same keys."""
    path = Path(name_or_path)
    if not path.suffix:
        path = PROFILE_DIR / f"{name_or_path}.toml"
        if not path.is_file():
            raise ValueError(
                f"unknown profile '{name_or_path}'; choose one of {', '.join(profile_names())} or give a TOML file"
            )
    data = read_toml(path, "profile")
    names = {f.name for f in fields(Profile)} - {"name"}
    optional = {"gps_rate_hz", "gps_velocity_noise", "gps_position_noise", "gps_position_tau", "gps_delay_s"}
    unknown = sorted(set(data) - names)
    missing = sorted(names - optional - set(data))
    if unknown or missing:
        raise ValueError(f"{path}: unknown keys {unknown}" if unknown else f"{path}: missing keys {missing}")
    for key in ("gyro_bias", "accel_bias"):
        data[key] = tuple(float(v) for v in data[key])
        if len(data[key]) != 3:
            raise ValueError(f"{path}: {key} must have three values")
    for key in ("physics_rate_hz", "imu_rate_hz", "baro_rate_hz"):
        if not (isinstance(data[key], (int, float)) and data[key] > 0 and math.isfinite(data[key])):
            raise ValueError(f"{path}: {key} must be a positive number")
    steps = data["physics_rate_hz"] / data["imu_rate_hz"]
    if steps < 1 or abs(steps - round(steps)) > 1e-9:
        raise ValueError(
            f"{path}: physics_rate_hz {data['physics_rate_hz']:g} must be a whole multiple of imu_rate_hz"
            f" {data['imu_rate_hz']:g}"
        )
    for key in optional & set(data):
        if not (isinstance(data[key], (int, float)) and data[key] >= 0 and math.isfinite(data[key])):
            raise ValueError(f"{path}: {key} must be a number, 0 or more")
    if "gps_position_tau" in data and not data["gps_position_tau"] > 0:
        raise ValueError(f"{path}: gps_position_tau must be above 0 s")
    if data.get("gps_delay_s", 0.0) > 0.5:
        raise ValueError(f"{path}: gps_delay_s must be at most 0.5 s, got {data['gps_delay_s']:g}")
    return Profile(name=path.stem, **data)
