"""Parameter checks that refuse a controller that cannot fly (PAPER_NOTES section 3).

Two checks, each with a message that says which gain, which axis and why:

- Lyapunov (the paper's own condition after Eq. 30): ``k1 k2 > 1/8``.
- Sampled data. The paper's gains are continuous-time. Its inner loop closes as
  ``J dx_e = -k2 x_e``: a first-order mode of rate ``k2 / J_i`` on each axis. Held for one period
  ``dt`` (a zero-order hold at the control rate), that mode is stable only if ``k2 dt / J_i < 2``
  and rings unless ``< 1``. With ``k2 = 4`` and the printed ``Jz = 1.3e-3``, the yaw axis needs a
  loop faster than 1538 Hz. A rate/gain pair that breaks the bound is refused, not flown.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

AXES = ("roll", "pitch", "yaw")


class GainError(ValueError):
    """A gain, or a gain/rate pair, that the controller cannot fly with."""


@dataclass(frozen=True)
class FirstOrderMode:
    """A closed-loop mode ``dx = -(gain / inertia) x`` sampled with a zero-order hold."""

    gain_name: str
    gain: float
    axis: str
    inertia_name: str
    inertia: float

    def product(self, rate_hz: float) -> float:
        """``gain dt / inertia``: < 2 is stable, < 1 does not ring."""
        return self.gain / (self.inertia * rate_hz)

    def minimum_rate_hz(self) -> float:
        return self.gain / (2.0 * self.inertia)


def check_positive(**gains: float) -> None:
    for name, value in gains.items():
        if not value > 0.0 or value != value or value == float("inf"):
            raise GainError(f"{name} = {value} must be a finite positive number")


def check_lyapunov(k1: float, k2: float, names: tuple[str, str] = ("ATT_K1", "ATT_K2")) -> None:
    """The paper's stability condition ``k1 k2 > 1/8`` (Eq. 29-31)."""
    if not k1 * k2 > 0.125:
        raise GainError(
            f"{names[0]} * {names[1]} = {k1} * {k2} = {k1 * k2:g} must exceed 1/8: below it the"
            " Lyapunov derivative of Eq. (29) is not negative for every attitude error"
        )


def check_sampled_data(modes: list[FirstOrderMode], rate_hz: float) -> None:
    """Refuse a control rate at which any first-order closed-loop mode is unstable when sampled."""
    if not rate_hz > 0.0:
        raise GainError(f"control rate {rate_hz} Hz must be positive")
    for mode in modes:
        product = mode.product(rate_hz)
        if product >= 2.0:
            raise GainError(
                f"{mode.gain_name} = {mode.gain:g} at {rate_hz:g} Hz breaks the sampled-data bound on"
                f" the {mode.axis} axis: {mode.gain_name}*dt/{mode.inertia_name} = {product:.2f} >= 2,"
                f" so the discrete loop J dx_e = -k x_e is unstable there. Use a control rate above"
                f" {mode.minimum_rate_hz():.0f} Hz or {mode.gain_name} below"
                f" {2.0 * mode.inertia * rate_hz:.3g}."
            )


def attitude_modes(gain_name: str, gain: float, inertia: tuple[float, float, float]) -> list[FirstOrderMode]:
    """The three modes ``J_i dx = -gain x`` of an inner loop whose torque gain is ``gain``."""
    return [FirstOrderMode(gain_name, gain, axis, f"J{'xyz'[i]}", inertia[i]) for i, axis in enumerate(AXES)]


def rate_check(modes_of: Callable[..., list[FirstOrderMode]]) -> Callable[..., None]:
    """A law's ``check_rate(values, vehicle, rate_hz)`` (``fc.control.contract``) from the function
    that lists its first-order modes for its gains by name and the vehicle."""

    def check_rate(values: dict[str, float], vehicle: Any, rate_hz: float) -> None:
        check_sampled_data(modes_of(values, vehicle), rate_hz)

    return check_rate
