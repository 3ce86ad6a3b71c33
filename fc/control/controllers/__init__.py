"""The attitude/altitude control laws, each a small I/O-free class (PX4's AttitudeControl lesson).

Every controller has its gains at construction and one ``update(state, setpoint, rotor_speeds)``
that returns the wrench ``[T, tau_x, tau_y, tau_z]``; ``check_rate(rate_hz)`` refuses a control
rate it cannot fly at. Modes, timing, links and parameters live above, in the flight controller.
"""

from __future__ import annotations

from dataclasses import fields
from typing import Protocol

import numpy as np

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


def controller_names() -> tuple[str, ...]:
    return tuple(_FACTORIES)


def make_controller(name: str, vehicle: VehicleParams, rate_hz: float = 4000.0, **gains: float) -> Controller:
    """A controller by its name on the command line (``--controller``), with optional gains.

    ``rate_hz`` is the control rate, for the controllers that integrate an internal state."""
    try:
        factory = _FACTORIES[name]
    except KeyError:
        raise ValueError(f"unknown controller '{name}'; choose one of {', '.join(_FACTORIES)}") from None
    return factory(vehicle, rate_hz, **gains)


def _gains(cls: type, controller: str, gains: dict[str, float]) -> object:
    """``cls(**gains)``, with unknown names refused by name rather than by a TypeError."""
    known = [f.name for f in fields(cls) if f.type in ("float", float)]
    unknown = sorted(set(gains) - set(known))
    if unknown:
        raise ValueError(f"unknown gain '{unknown[0]}' for {controller}; known: {', '.join(known)}")
    return cls(**gains)


def _proposed(vehicle: VehicleParams, rate_hz: float, **gains: float) -> Controller:
    from fc.control.controllers.proposed import ProposedController, ProposedGains

    return ProposedController(vehicle, _gains(ProposedGains, "proposed", gains))


def _nonlinear1(vehicle: VehicleParams, rate_hz: float, **gains: float) -> Controller:
    from fc.control.controllers.nonlinear1 import Nonlinear1Controller, Nonlinear1Gains

    return Nonlinear1Controller(vehicle, _gains(Nonlinear1Gains, "nonlinear1", gains))


def _nonlinear2(derived: bool):
    def factory(vehicle: VehicleParams, rate_hz: float, **gains: float) -> Controller:
        from fc.control.controllers.nonlinear2 import Nonlinear2Controller, Nonlinear2Gains

        name = "nonlinear2-derived" if derived else "nonlinear2"
        return Nonlinear2Controller(vehicle, _gains(Nonlinear2Gains, name, gains), derived=derived)

    return factory


def _nonlinear3(vehicle: VehicleParams, rate_hz: float, **gains: float) -> Controller:
    from fc.control.controllers.nonlinear3 import Nonlinear3Controller, Nonlinear3Gains

    return Nonlinear3Controller(vehicle, _gains(Nonlinear3Gains, "nonlinear3", gains), rate_hz=rate_hz)


_FACTORIES = {
    "proposed": _proposed,
    "nonlinear1": _nonlinear1,
    "nonlinear2": _nonlinear2(derived=False),
    "nonlinear2-derived": _nonlinear2(derived=True),
    "nonlinear3": _nonlinear3,
}
"""The paper's four controllers, plus Nonlinear2 as derived (its printed law is not the derivation)."""
