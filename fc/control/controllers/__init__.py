"""The attitude/altitude control laws, each on the one contract of ``fc.control.contract``.

A law (the paper's four here, or a user's file, ``fc.control.law_loader``) is flown through one
small I/O-free object (PX4's AttitudeControl lesson): ``LawController`` holds the law's gains at
construction and its memory, and ``update(state, setpoint, rotor_speeds)`` returns the wrench
``[T, tau_x, tau_y, tau_z]``; ``check_rate(rate_hz)`` refuses a control rate the law cannot fly
at. Modes, timing, links and parameters live above, in the flight controller.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from fc.control.contract import ControlLaw
from fc.control.gains import GainError
from fc.control.law_loader import compiled_tick, law_names, load_law, smoke_test
from fc.model.vehicle import VehicleParams


class Controller(Protocol):
    name: str

    def update(self, state: np.ndarray, setpoint: np.ndarray, rotor_speeds: np.ndarray) -> np.ndarray:
        """Wrench ``[T, tau_x, tau_y, tau_z]`` (N, N m) for one tick."""

    def check_rate(self, rate_hz: float) -> None:
        """Raise ``fc.control.gains.GainError`` if the gains cannot fly at this control rate."""

    def reset(self) -> None:
        """Forget any internal state (auxiliary systems, integrators)."""

    @property
    def climb_time_constant(self) -> float:
        """Seconds: held ``D`` metres below (above) its altitude target, the law settles to climbing
        (descending) at ``D / climb_time_constant`` and never faster (``fc.control.envelope``)."""


class LawController:
    """One law with its gains at one control rate; ``update`` is one control tick (no I/O)."""

    def __init__(self, law: ControlLaw, vehicle: VehicleParams, rate_hz: float, gains: dict[str, float]) -> None:
        self.law = law
        self.name = law.name
        self.vehicle = vehicle
        self.dt = 1.0 / rate_hz
        self.gains = law.values(gains)
        self.gain_array = law.gain_array(self.gains, vehicle)
        self.memory = np.zeros(max(1, law.memory_size))
        self._vp = vehicle.as_array()
        if not law.builtin:
            smoke_test(law, self.gains, vehicle, rate_hz)
        self._tick = compiled_tick(law)

    def update(self, state: np.ndarray, setpoint: np.ndarray, rotor_speeds: np.ndarray) -> np.ndarray:
        out = np.empty(4)
        self._tick(state, setpoint, rotor_speeds, self.gain_array, self.memory, self.dt, self._vp, out)
        return out

    def check_rate(self, rate_hz: float) -> None:
        if self.law.check_rate is None:
            return
        try:
            self.law.check_rate(self.gains, self.vehicle, rate_hz)
        except GainError:
            raise
        except ValueError as exc:
            raise GainError(f"{self.name} at {rate_hz:g} Hz: {exc}") from None

    @property
    def climb_time_constant(self) -> float:
        return self.law.climb_time_constant_s(self.gains)

    def reset(self) -> None:
        self.memory[:] = 0.0


def controller_names() -> tuple[str, ...]:
    """The laws a bare ``--controller NAME`` selects (a file or module:NAME selects any other)."""
    return law_names()


def make_controller(
    name: str | ControlLaw, vehicle: VehicleParams, rate_hz: float = 4000.0, **gains: float
) -> LawController:
    """A controller by its name, file or module on the command line (``--controller``), with
    optional gains by name. ``rate_hz`` is the control rate (the tick's ``dt``)."""
    return LawController(load_law(name), vehicle, rate_hz, gains)
