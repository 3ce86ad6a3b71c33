"""Bad sensor data on demand: what a failing IMU, compass, baro or GPS receiver sends.

``--sensor-fault KIND:START:SECONDS`` (sitl, and fc, which passes it to its plant) spoils the
plant's samples from vehicle time START for SECONDS, one kind at a time or several at once:

- ``nan-accel``, ``inf-gyro``, ``nan-mag``, ``nan-baro``: that sensor's fields not finite;
- ``nan-truth``: the truth (ODOMETRY) not finite, what the ``ideal`` profile flies on;
- ``gps-jump``: the fix 50 m north of where it is (a multipath glitch);
- ``gps-loss``: no fix at all;
- ``baro-stuck``: the baro holds the value it read at START.

The estimator's gates, and fc's checks of the plant link, are tried with these
(docs/estimator.md, "Bad sensor data"); tests/test_faults.py flies them.
"""

from __future__ import annotations

import math

import numpy as np

from fc.process.inputs import SensorFault

GPS_JUMP_M = 50.0


class SensorFaults:
    """Spoils a frame's samples (``sitl.sensors.SensorFrame``) and truth while a fault is active."""

    def __init__(self, faults: list[SensorFault]) -> None:
        self.faults = list(faults)
        self._stuck: dict[SensorFault, tuple[float, float]] = {}

    def apply(self, t: float, frame, truth: np.ndarray) -> tuple:
        """(frame, truth), spoilt as the faults active at ``t`` say (copies: the plant keeps its own)."""
        for f in self.faults:
            if not f.active(t):
                self._stuck.pop(f, None)
                continue
            if f.kind == "nan-accel":
                frame.accel = np.full(3, math.nan)
            elif f.kind == "inf-gyro":
                frame.gyro = np.array([frame.gyro[0], math.inf, frame.gyro[2]])
            elif f.kind == "nan-mag":
                frame.mag = np.full(3, math.nan)
            elif f.kind == "nan-baro":
                frame.abs_pressure = frame.pressure_alt = math.nan
            elif f.kind == "nan-truth":
                truth = np.full_like(truth, math.nan)
            elif f.kind == "gps-jump" and frame.gps_position is not None:
                frame.gps_position = frame.gps_position + np.array([GPS_JUMP_M, 0.0, 0.0])
            elif f.kind == "gps-loss":
                frame.gps_position = frame.gps_velocity = None
            elif f.kind == "baro-stuck":
                stuck = self._stuck.setdefault(f, (frame.abs_pressure, frame.pressure_alt))
                frame.abs_pressure, frame.pressure_alt = stuck
        return frame, truth
