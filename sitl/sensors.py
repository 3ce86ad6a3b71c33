"""Sensor models of the plant: IMU (gyro, accelerometer, magnetometer), barometer, GPS velocity.

An accelerometer measures specific force, not acceleration: ``f = R^T (a - g e3)`` in the body
frame (NED), so a vehicle at rest reads ``-g`` along body z. Noise is white and Gaussian, biases
are constant (profile values), and the barometer reports at its own rate: the frames without a
new baro sample leave its ``fields_updated`` bits clear, as PX4's simulator does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fc.atmosphere import pressure_hpa
from fc.frames import quat_to_rotation
from fc.profiles import Profile

MAG_FIELD_NED = np.array([0.21, 0.0, 0.42])
"""Earth's field (gauss, NED), mid-latitude, with no declination (fc has no declination parameter)."""
FIELD_ALTITUDE_MSL_M = 100.0
"""Height of the local origin above sea level, for the barometer."""

# HIL_SENSOR.fields_updated bits (MAVLink HIL_SENSOR_UPDATED_FLAGS)
ACCEL_BITS = 0b111
GYRO_BITS = 0b111 << 3
MAG_BITS = 0b111 << 6
ABS_PRESSURE_BIT = 1 << 9
PRESSURE_ALT_BIT = 1 << 11
TEMPERATURE_BIT = 1 << 12
IMU_BITS = ACCEL_BITS | GYRO_BITS | MAG_BITS
BARO_BITS = ABS_PRESSURE_BIT | PRESSURE_ALT_BIT | TEMPERATURE_BIT


@dataclass
class SensorFrame:
    gyro: np.ndarray
    accel: np.ndarray
    mag: np.ndarray
    abs_pressure: float
    pressure_alt: float
    temperature: float
    fields_updated: int
    gps_velocity: np.ndarray | None = None  # NED, m/s, on the frames a GPS sample is due


class SensorModel:
    def __init__(self, profile: Profile, g: float, seed: int = 0) -> None:
        self.profile = profile
        self.g = g
        self.rng = np.random.default_rng(seed)
        self.frame = 0
        self._last_pressure = pressure_hpa(FIELD_ALTITUDE_MSL_M)
        self._last_alt = FIELD_ALTITUDE_MSL_M

    def measure(self, state: np.ndarray, accel_world: np.ndarray) -> SensorFrame:
        """One IMU frame (and a baro sample every ``profile.baro_every`` frames)."""
        p = self.profile
        R = quat_to_rotation(state[6:10])
        noise = self.rng.standard_normal(13)
        gyro = state[10:13] + np.asarray(p.gyro_bias) + p.gyro_noise * noise[0:3]
        specific = R.T @ (accel_world - np.array([0.0, 0.0, self.g]))
        accel = specific + np.asarray(p.accel_bias) + p.accel_noise * noise[3:6]
        mag = R.T @ MAG_FIELD_NED + p.mag_noise * noise[6:9]
        fields = IMU_BITS
        if self.frame % p.baro_every == 0:
            alt = FIELD_ALTITUDE_MSL_M - state[2] + p.baro_noise_m * noise[9]
            self._last_alt = alt
            self._last_pressure = pressure_hpa(alt)
            fields |= BARO_BITS
        gps = None
        if p.gps_every and self.frame % p.gps_every == 0:
            gps = state[3:6] + p.gps_velocity_noise * noise[10:13]
        self.frame += 1
        return SensorFrame(gyro, accel, mag, self._last_pressure, self._last_alt, 20.0, fields, gps)
