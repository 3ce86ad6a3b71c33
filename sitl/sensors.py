"""Sensor models of the plant: IMU (gyro, accelerometer, magnetometer), barometer, GPS velocity.

An accelerometer measures specific force, not acceleration: ``f = R^T (a - g e3)`` in the body
frame (NED), so a vehicle at rest reads ``-g`` along body z. Noise is white and Gaussian, biases
are constant (profile values), and the barometer reports at its own rate: the frames without a
new baro sample leave its ``fields_updated`` bits clear, as PX4's simulator does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fc.kernels.jit import njit
from fc.model.atmosphere import pressure_hpa
from fc.model.frames import rotation_entries
from fc.process.profiles import Profile

MAG_FIELD_NED = np.array([0.21, 0.0, 0.42])
"""Earth's field (gauss, NED), mid-latitude, with no declination (fc has no declination parameter)."""
FIELD_ALTITUDE_MSL_M = 100.0
"""Height of the local origin above sea level, for the barometer."""

# A profile's IMU figures as one array, for the kernel below (and the batched engine)
I_GYRO_NOISE, I_GYRO_BIAS, I_ACCEL_NOISE, I_ACCEL_BIAS, I_MAG_NOISE = 0, 1, 4, 5, 8
IMU_SIZE = 9


def imu_figures(profile: Profile) -> np.ndarray:
    """``profile``'s noise and biases in the layout of ``imu_measure``."""
    out = np.zeros(IMU_SIZE)
    out[I_GYRO_NOISE] = profile.gyro_noise
    out[I_GYRO_BIAS : I_GYRO_BIAS + 3] = profile.gyro_bias
    out[I_ACCEL_NOISE] = profile.accel_noise
    out[I_ACCEL_BIAS : I_ACCEL_BIAS + 3] = profile.accel_bias
    out[I_MAG_NOISE] = profile.mag_noise
    return out


@njit(export="void(f8[:], f8[:], f8, f8[:], f8[:], f8[:], f8[:], f8[:])")
def imu_measure(
    x: np.ndarray,
    accel_world: np.ndarray,
    g: float,
    figures: np.ndarray,
    noise: np.ndarray,
    gyro: np.ndarray,
    accel: np.ndarray,
    mag: np.ndarray,
) -> None:
    """Gyro, accelerometer (specific force ``R^T (a - g e3)``) and magnetometer (``R^T B``) of
    state ``x`` accelerating at ``accel_world`` (NED), with ``figures`` (``imu_figures``) and
    standard normal ``noise[0:9]``; written into ``gyro``, ``accel``, ``mag``."""
    # R^T v: row i of R^T is column i of R(q)
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries(x[6], x[7], x[8], x[9])
    f0, f1, f2 = accel_world[0], accel_world[1], accel_world[2] - g
    b0, b1, b2 = MAG_FIELD_NED[0], MAG_FIELD_NED[1], MAG_FIELD_NED[2]
    specific = (r00 * f0 + r10 * f1 + r20 * f2, r01 * f0 + r11 * f1 + r21 * f2, r02 * f0 + r12 * f1 + r22 * f2)
    field = (r00 * b0 + r10 * b1 + r20 * b2, r01 * b0 + r11 * b1 + r21 * b2, r02 * b0 + r12 * b1 + r22 * b2)
    for i in range(3):
        gyro[i] = x[10 + i] + figures[I_GYRO_BIAS + i] + figures[I_GYRO_NOISE] * noise[i]
        accel[i] = specific[i] + figures[I_ACCEL_BIAS + i] + figures[I_ACCEL_NOISE] * noise[3 + i]
        mag[i] = field[i] + figures[I_MAG_NOISE] * noise[6 + i]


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
    gps_position: np.ndarray | None = None  # NED about the origin, m: the fix (its error included) on those frames


class SensorModel:
    def __init__(self, profile: Profile, g: float, seed: int = 0) -> None:
        self.profile = profile
        self.g = g
        self.rng = np.random.default_rng(seed)
        self.frame = 0
        self._last_pressure = pressure_hpa(FIELD_ALTITUDE_MSL_M)
        self._last_alt = FIELD_ALTITUDE_MSL_M
        self._figures = imu_figures(profile)
        # the fix's wander draws from a stream of its own, so that adding it left every other
        # sample (and so every flight) as it was
        self._gps_rng = np.random.default_rng([seed, 1])
        self._gps_error = np.zeros(3)
        self._gps_sigma = profile.gps_position_noise * np.array([1.0, 1.0, 1.5])
        if profile.gps_every:
            self._gps_error = self._gps_sigma * self._gps_rng.standard_normal(3)  # stationary from the start
        # the truth's position and velocity of the last frames: a fix arrives gps_delay_s after its time
        self._history = np.zeros((max(profile.gps_delay_frames, 1), 6))
        self._history_filled = False

    def measure(self, state: np.ndarray, accel_world: np.ndarray) -> SensorFrame:
        """One IMU frame (and a baro sample every ``profile.baro_every`` frames)."""
        p = self.profile
        noise = self.rng.standard_normal(13)
        gyro, accel, mag = np.empty(3), np.empty(3), np.empty(3)
        a = np.ascontiguousarray(accel_world, dtype=float)
        imu_measure(state, a, self.g, self._figures, noise, gyro, accel, mag)
        fields = IMU_BITS
        if self.frame % p.baro_every == 0:
            alt = FIELD_ALTITUDE_MSL_M - state[2] + p.baro_noise_m * noise[9]
            self._last_alt = alt
            self._last_pressure = pressure_hpa(alt)
            fields |= BARO_BITS
        gps = position = None
        if p.gps_every:
            then = self._delayed(state)
            if self.frame % p.gps_every == 0:
                gps = then[3:6] + p.gps_velocity_noise * noise[10:13]
                position = then[0:3] + self._gps_wander(p.gps_every / p.imu_rate_hz)
        self.frame += 1
        return SensorFrame(gyro, accel, mag, self._last_pressure, self._last_alt, 20.0, fields, gps, position)

    def _delayed(self, state: np.ndarray) -> np.ndarray:
        """The truth's position and velocity ``gps_delay_frames`` frames ago (the first frame's
        before that: the vehicle was there, at rest or not, as it was at the start)."""
        if self.profile.gps_delay_frames == 0:
            return np.array(state[0:6], dtype=float)
        h = self._history
        if not self._history_filled:
            h[:] = state[0:6]
            self._history_filled = True
        slot = self.frame % h.shape[0]
        then = h[slot].copy()  # written gps_delay_frames frames ago (or the start)
        h[slot] = state[0:6]
        return then

    def _gps_wander(self, dt: float) -> np.ndarray:
        """The fix's error, a first-order Gauss-Markov process: ``e_k+1 = a e_k + sqrt(1 - a^2) sigma w``
        with ``a = exp(-dt / tau)``, stationary at ``sigma`` (1.5 sigma vertically)."""
        if self.profile.gps_position_noise <= 0.0:
            return np.zeros(3)
        a = np.exp(-dt / self.profile.gps_position_tau)
        self._gps_error = a * self._gps_error + np.sqrt(1.0 - a * a) * self._gps_sigma * self._gps_rng.standard_normal(
            3
        )
        return self._gps_error.copy()
