"""The estimator fc flies on with a sensing profile: the EKF (``EST_TYPE`` 1, the default) or the
complementary filter (0), behind one interface, with what a ground station is told of it.

No I/O: the autopilot (``fc.process.autopilot``) feeds it frames and reads its state, its
events as sentences (``drain_events``, for STATUSTEXT) and its status (``status``, for
ESTIMATOR_STATUS and EKF_STATUS_REPORT).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fc.estimation import ekf, mahony
from fc.model.signals import STATE_SIZE

EST_MAHONY, EST_EKF = 0, 1
ESTIMATOR_NAMES = {"mahony": EST_MAHONY, "ekf": EST_EKF}
"""The estimators by name (a profile's or a campaign's ``estimator`` key) and EST_TYPE value."""

EVENT_TEXT = {
    ekf.EV_BAD_IMU: "EKF: IMU sample not finite or far out of range, flying on the last good one",
    ekf.EV_BAD_MAG: "EKF: compass sample not finite or out of range, ignored",
    ekf.EV_BAD_BARO: "EKF: baro sample not finite or out of range, ignored",
    ekf.EV_BAD_GPS: "EKF: GPS sample not finite or out of range, ignored",
    ekf.EV_GPS_START: "EKF: GPS aiding started",
    ekf.EV_GPS_LOST: "EKF: GPS lost, attitude from the accelerometer",
    ekf.EV_GPS_GLITCH: "EKF: GPS Glitch, position rejected",
    ekf.EV_GPS_GLITCH_CLEARED: "EKF: GPS Glitch cleared",
    ekf.EV_VEL_RESET: "EKF: velocity reset to GPS",
    ekf.EV_POS_RESET: "EKF: position reset to GPS",
    ekf.EV_BARO_STUCK: "EKF: baro stuck, height from GPS",
    ekf.EV_HGT_RESET: "EKF: height reset to the baro",
    ekf.EV_BARO_OK: "EKF: baro back, height from the baro",
    ekf.EV_FILTER_RESET: "EKF: filter restarted (its state was not finite)",
}
POSITION_RESET = ekf.EV_POS_RESET
"""The event of a position estimate reset to GPS (the navigator moves its targets with it)."""
POSITION_REGAINED = ekf.EV_GPS_START
"""The event of GPS aiding starting (again): the position is known from here."""
BAD_DATA_EVENTS = (
    ekf.EV_BAD_IMU | ekf.EV_BAD_MAG | ekf.EV_BAD_BARO | ekf.EV_GPS_GLITCH | ekf.EV_GPS_GLITCH_CLEARED | ekf.EV_GPS_LOST
    | ekf.EV_BARO_STUCK
)  # fmt: skip
"""What bad sensor data makes the EKF say (docs/estimator.md, "Bad sensor data")."""
WARNINGS = ekf.EV_GPS_LOST | ekf.EV_GPS_GLITCH | ekf.EV_BARO_STUCK | ekf.EV_FILTER_RESET | ekf.EV_BAD_IMU


@dataclass(frozen=True)
class SensorFigures:
    """What the estimator is told of its sensors: the profile's figures."""

    imu_rate_hz: float
    gyro_noise: float = 0.0
    accel_noise: float = 0.0
    mag_noise: float = 0.0
    baro_noise_m: float = 0.0
    baro_rate_hz: float = 50.0
    gps_velocity_noise: float = 0.0
    gps_position_noise: float = 0.0
    gps_delay_s: float = 0.0
    has_gps: bool = False

    @classmethod
    def of(cls, profile) -> SensorFigures:
        """A ``fc.process.profiles.Profile``'s figures."""
        return cls(
            profile.imu_rate_hz,
            profile.gyro_noise,
            profile.accel_noise,
            profile.mag_noise,
            profile.baro_noise_m,
            profile.baro_rate_hz,
            profile.gps_velocity_noise,
            profile.gps_position_noise,
            profile.gps_delay_frames / profile.imu_rate_hz,  # the delay the plant gives, in its frames
            profile.gps_rate_hz > 0,
        )


def configured_ekf(figures: SensorFigures, g: float) -> np.ndarray:
    """A new EKF memory for these sensors."""
    m = np.zeros(ekf.ekf_size(figures.imu_rate_hz, figures.gps_delay_s))
    ekf.ekf_configure(
        m,
        figures.imu_rate_hz,
        g,
        figures.gyro_noise,
        figures.accel_noise,
        figures.mag_noise,
        figures.baro_noise_m,
        figures.gps_velocity_noise,
        figures.gps_position_noise,
        figures.gps_delay_s,
        figures.has_gps,
    )
    return m


@dataclass(frozen=True)
class EstimatorStatus:
    """What ESTIMATOR_STATUS and EKF_STATUS_REPORT say: test ratios (innovation^2 / (gate^2 S),
    above 1 rejected) and standard deviations."""

    attitude: bool
    velocity_horizontal: bool
    velocity_vertical: bool
    position_horizontal: bool
    position_vertical: bool
    gps_glitch: bool
    velocity_ratio: float
    position_ratio: float
    height_ratio: float
    mag_ratio: float
    position_sigma_m: float
    height_sigma_m: float


_NO_VECTOR = np.zeros(3)


class Estimator:
    """The estimator's memory and its update; ``state()`` is what the controller flies on."""

    def __init__(self, g: float, figures: SensorFigures, kind: int = EST_EKF) -> None:
        if kind not in ESTIMATOR_NAMES.values():
            raise ValueError(f"unknown estimator type {kind}; choose one of {ESTIMATOR_NAMES}")
        self.g = g
        self.figures = figures
        self.kind = kind
        self.baro_dt = 1.0 / figures.baro_rate_hz
        self._last_gyro = np.zeros(3)
        self._last_accel = np.array([0.0, 0.0, -g])
        self._mahony_events = 0
        self.last_events = 0  # the event bits the last drain_events read (what the sentences say, as bits)
        self.memory = np.zeros(1)
        self.reset()
        self._warm_up()

    def reset(self) -> None:
        if self.kind == EST_EKF:
            self.memory = configured_ekf(self.figures, self.g)
        else:
            self.memory = np.zeros(mahony.ESTIMATOR_SIZE)
            self.memory[mahony.E_Q] = 1.0

    def _warm_up(self) -> None:
        """Compile (or load) the kernel now, not in the first tick of a flight."""
        saved = self.memory.copy()
        self.update(np.zeros(3), np.array([0.0, 0.0, -self.g]), np.array([0.2, 0.0, 0.4]), 100.0, 0.004, np.zeros(3))
        self.memory = saved

    @property
    def started(self) -> bool:
        index = ekf.K_STARTED if self.kind == EST_EKF else mahony.E_STARTED
        return self.memory[index] != 0.0

    @property
    def q(self) -> np.ndarray:
        i = ekf.O_Q if self.kind == EST_EKF else mahony.E_Q
        return self.memory[i : i + 4]

    @property
    def bias(self) -> np.ndarray:
        """The gyro bias (rad/s)."""
        i = ekf.X_BG if self.kind == EST_EKF else mahony.E_BIAS
        return self.memory[i : i + 3]

    @property
    def accel_bias(self) -> np.ndarray:
        """The accelerometer bias (m/s^2; the complementary filter has none)."""
        return self.memory[ekf.X_BA : ekf.X_BA + 3] if self.kind == EST_EKF else np.zeros(3)

    @property
    def h(self) -> float:
        return float(-self.memory[ekf.O_P + 2]) if self.kind == EST_EKF else float(self.memory[mahony.E_H])

    @property
    def dh(self) -> float:
        return float(-self.memory[ekf.O_V + 2]) if self.kind == EST_EKF else float(self.memory[mahony.E_DH])

    @property
    def elapsed(self) -> float:
        return float(self.memory[ekf.K_ELAPSED if self.kind == EST_EKF else mahony.E_ELAPSED])

    @property
    def valid(self) -> bool:
        """Enough data has come in, and nothing is NaN."""
        return self.started and self.elapsed >= ekf.SETTLE_S and bool(np.all(np.isfinite(self.memory)))

    @property
    def position_valid(self) -> bool:
        """Whether the horizontal position and velocity are known: the EKF aided by a GPS that is
        not glitching (the complementary filter has no horizontal position)."""
        m = self.memory
        if self.kind != EST_EKF or not self.started or self.elapsed < ekf.SETTLE_S:
            return False
        return m[ekf.K_AIDING] != 0.0 and not int(m[ekf.K_FAULTS]) & ekf.FAULT_GPS_GLITCH

    @property
    def north_east(self) -> tuple[float, float]:
        """The horizontal position estimate (m, NE); (0, 0) without one."""
        if self.kind != EST_EKF:
            return 0.0, 0.0
        m = self.memory
        return float(m[ekf.O_P]), float(m[ekf.O_P + 1])

    def set_at_rest(self, at_rest: bool) -> None:
        """The vehicle is at rest (disarmed on the ground): the EKF fuses its velocity as zero."""
        if self.kind == EST_EKF:
            self.memory[ekf.K_AT_REST] = 1.0 if at_rest else 0.0

    def not_converged(self) -> str | None:
        """Why the estimate is not yet good enough to arm on (fc's pre-arm check), or None."""
        if not self.valid:
            return "estimate not valid yet"
        if self.kind != EST_EKF:
            return None
        m = self.memory
        tilt = math.degrees(ekf.tilt_sigma(m))
        heading = math.degrees(ekf.heading_sigma(m))
        if tilt > math.degrees(ekf.CONVERGED_TILT_RAD) or heading > math.degrees(ekf.CONVERGED_HEADING_RAD):
            return f"EKF not converged (tilt sigma {tilt:.1f} deg, heading sigma {heading:.1f} deg)"
        if m[ekf.K_EXPECT_GPS] != 0.0 and m[ekf.K_AIDING] == 0.0:
            return "EKF waiting for GPS aiding"
        ratios = self.status()
        worst = max(ratios.velocity_ratio, ratios.position_ratio, ratios.height_ratio, ratios.mag_ratio)
        if worst > 1.0:
            return f"EKF innovations failing their gates (test ratio {worst:.1f})"
        return None

    def update(
        self,
        gyro: np.ndarray,
        accel: np.ndarray,
        mag: np.ndarray,
        baro_alt: float | None,
        dt: float,
        gps_velocity: np.ndarray | None = None,
        gps_position: np.ndarray | None = None,
    ) -> None:
        """One IMU frame; ``baro_alt`` (m above sea level) and the GPS fix (NED velocity, m/s, and
        position about the origin, m) when a new sample of them came with it."""
        if self.kind == EST_EKF:
            ekf.ekf_update(
                self.memory,
                np.ascontiguousarray(gyro, dtype=float),
                np.ascontiguousarray(accel, dtype=float),
                np.ascontiguousarray(mag, dtype=float),
                math.nan if baro_alt is None else float(baro_alt),
                baro_alt is not None,
                _NO_VECTOR if gps_position is None else np.ascontiguousarray(gps_position, dtype=float),
                _NO_VECTOR if gps_velocity is None else np.ascontiguousarray(gps_velocity, dtype=float),
                gps_velocity is not None and gps_position is not None,
                dt,
            )
            return
        # the complementary filter has no gates of its own: bad samples stop here
        if not np.all(np.isfinite(gyro)):
            gyro, self._mahony_events = self._last_gyro, self._mahony_events | ekf.EV_BAD_IMU
        if not np.all(np.isfinite(accel)):
            accel, self._mahony_events = self._last_accel, self._mahony_events | ekf.EV_BAD_IMU
        if not np.all(np.isfinite(mag)):
            mag, self._mahony_events = np.zeros(3), self._mahony_events | ekf.EV_BAD_MAG
        if baro_alt is not None and not math.isfinite(baro_alt):
            baro_alt, self._mahony_events = None, self._mahony_events | ekf.EV_BAD_BARO
        if gps_velocity is not None and not np.all(np.isfinite(gps_velocity)):
            gps_velocity, self._mahony_events = None, self._mahony_events | ekf.EV_BAD_GPS
        self._last_gyro, self._last_accel = np.array(gyro, dtype=float), np.array(accel, dtype=float)
        mahony.estimator_update(
            self.memory,
            np.ascontiguousarray(gyro, dtype=float),
            np.ascontiguousarray(accel, dtype=float),
            np.ascontiguousarray(mag, dtype=float),
            0.0 if baro_alt is None else baro_alt,
            baro_alt is not None,
            _NO_VECTOR if gps_velocity is None else np.ascontiguousarray(gps_velocity, dtype=float),
            gps_velocity is not None,
            dt,
            self.baro_dt,
            self.g,
        )

    def drain_events(self) -> list[tuple[str, bool]]:
        """What happened since the last call, as (sentence, is a warning)."""
        if self.kind == EST_EKF:
            bits = int(self.memory[ekf.K_EVENTS])
            self.memory[ekf.K_EVENTS] = 0.0
        else:
            bits, self._mahony_events = self._mahony_events, 0
        self.last_events = bits
        if not bits:  # every frame of fc's loop asks: nothing to build then
            return []
        return [(text.replace("EKF: ", "estimator: ") if self.kind != EST_EKF else text, bool(bit & WARNINGS))
                for bit, text in EVENT_TEXT.items() if bits & bit]  # fmt: skip

    def status(self) -> EstimatorStatus:
        m = self.memory
        if self.kind != EST_EKF:
            ok = self.valid
            return EstimatorStatus(ok, False, ok, False, ok, False, 0.0, 0.0, 0.0, 0.0, math.nan, math.nan)
        aiding = m[ekf.K_AIDING] != 0.0
        glitch = bool(int(m[ekf.K_FAULTS]) & ekf.FAULT_GPS_GLITCH)
        p = ekf.P0
        n = ekf.N
        horizontal = math.sqrt(max(m[p + 6 * n + 6] + m[p + 7 * n + 7], 0.0))
        vertical = math.sqrt(max(m[p + 8 * n + 8], 0.0))
        ok = self.valid
        return EstimatorStatus(
            ok and m[ekf.K_ALIGNED] != 0.0,
            ok and aiding,
            ok,
            ok and aiding and not glitch,
            ok,
            glitch,
            float(m[ekf.K_TR_VEL]),
            float(m[ekf.K_TR_POS]),
            float(m[ekf.K_TR_HGT]),
            float(m[ekf.K_TR_MAG]),
            horizontal,
            vertical,
        )

    def state(self) -> np.ndarray:
        """The estimate as a 13-element ``fc.model.signals`` state: position and velocity (NED;
        the complementary filter has none horizontally), attitude, body rates."""
        x = np.zeros(STATE_SIZE)
        m = self.memory
        if self.kind == EST_EKF:
            x[0:3] = m[ekf.O_P : ekf.O_P + 3]
            x[3:6] = m[ekf.O_V : ekf.O_V + 3]
            x[6:10] = m[ekf.O_Q : ekf.O_Q + 4]
            x[10:13] = m[ekf.K_RATE : ekf.K_RATE + 3]
        else:
            x[2] = -m[mahony.E_H]
            x[5] = -m[mahony.E_DH]
            x[6:10] = m[mahony.E_Q : mahony.E_Q + 4]
            x[10:13] = m[mahony.E_RATE : mahony.E_RATE + 3]
        return x
