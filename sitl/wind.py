"""The air the plant flies in, as ArduPilot's SITL sets it: SIM_WIND_SPD (m/s), SIM_WIND_DIR
(degrees, where the wind comes from, clockwise from north) and SIM_WIND_TURB (m/s).

The mean wind blows from SIM_WIND_DIR: its velocity is ``-SIM_WIND_SPD (cos dir, sin dir, 0)``
(NED). Turbulence is a first-order Gauss-Markov process on each axis, of standard deviation
SIM_WIND_TURB and correlation time ``TURBULENCE_TAU_S`` (the vertical axis at half of it), seeded.
fc owns the parameters and sends them on the plant link (PARAM_SET to the plant, as it changes and
every few seconds); the plant's drag acts on the velocity through this air (``sitl.plant``).
"""

from __future__ import annotations

import math

import numpy as np

TURBULENCE_TAU_S = 2.0
"""Correlation time of the horizontal gusts (s): gusts of a few metres at a few m/s."""
NAMES = ("SIM_WIND_SPD", "SIM_WIND_DIR", "SIM_WIND_TURB")


class Wind:
    """The wind at the vehicle, stepped once per frame."""

    def __init__(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(7,)))
        self.speed = 0.0
        self.direction_deg = 0.0
        self.turbulence = 0.0
        self.gust = np.zeros(3)

    def set(self, name: str, value: float) -> bool:
        """One SIM_WIND_* value; False when the name is none of them or the value not finite."""
        if name not in NAMES or not math.isfinite(value):
            return False
        if name == "SIM_WIND_SPD":
            self.speed = max(value, 0.0)
        elif name == "SIM_WIND_DIR":
            self.direction_deg = value % 360.0
        else:
            self.turbulence = max(value, 0.0)
            if self.turbulence == 0.0:
                self.gust[:] = 0.0
        return True

    @property
    def calm(self) -> bool:
        return self.speed == 0.0 and self.turbulence == 0.0

    def step(self, dt: float) -> np.ndarray:
        """The air's velocity (NED, m/s) over the next ``dt`` seconds."""
        d = math.radians(self.direction_deg)
        mean = np.array([-self.speed * math.cos(d), -self.speed * math.sin(d), 0.0])
        if self.turbulence > 0.0:
            taus = np.array([TURBULENCE_TAU_S, TURBULENCE_TAU_S, 0.5 * TURBULENCE_TAU_S])
            a = np.exp(-dt / taus)
            self.gust = a * self.gust + self.turbulence * np.sqrt(1.0 - a * a) * self.rng.standard_normal(3)
        return mean + self.gust
