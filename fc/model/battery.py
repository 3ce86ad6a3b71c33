"""A LiPo battery and the power the rotors draw from it. Pure math, no I/O.

The paper's vehicle has no battery; this one is stated here, with its sources, so that a ground
station sees a voltage, a current and what remains, and the low-battery failsafe can be flown.

Power. Each rotor turns against its drag moment ``tau_i = kM w_i^2`` (Table 1), so the shaft
power of the four is ``P_shaft = kM * sum(w_i^3)``. Motors and ESCs turn electrical power into
shaft power with an efficiency ``eta`` (``efficiency``: 0.7, a middle value for small brushless
motors and their ESCs at part load), and the avionics draw ``avionics_w`` besides:
``P = P_shaft / eta + P_avionics``.

Voltage. The terminal voltage is the open-circuit voltage of the state of charge less the drop
across the internal resistance: ``V = OCV(soc) - I R`` (a Thevenin model without its RC branch).
With ``P = V I`` the current is the smaller root of ``R I^2 - OCV I + P = 0``:
``I = (OCV - sqrt(OCV^2 - 4 R P)) / (2 R)``. The charge drawn is the integral of ``I``.

OCV(soc) per cell is the usual LiPo discharge curve at low rate (4.20 V full, 3.70 V near half,
a knee below 10 %, 3.30 V empty), piecewise linear between the points of ``OCV_CURVE``.

Endurance at hover, derived (the defaults and Table 1): ``w_h = sqrt(m g / (4 kf)) = 225.7 rad/s``,
``P_shaft = 4 kM w_h^3 = 34.5 W``, ``P = 34.5 / 0.7 + 2 = 51.3 W``. The usable 80 % of the
2,200 mAh 3S pack holds, at the curve's mean open-circuit voltage over it (3.90 V a cell),
about 20.6 Wh: 20.6 / 51.3 h = 24.1 minutes of hover (4.1 A full, 4.6 A near 3.7 V a cell).
``hover_endurance_s`` flies it in the model itself: 23.8 minutes (the IR loss is the rest);
tests/test_battery.py holds the two to 2 %.

The battery does not limit the rotors here (``rotor_max`` stays 450 rad/s at any voltage): a
stated simplification, so that a flight's dynamics do not change with the battery attached.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

OCV_CURVE = (
    (0.00, 3.30),
    (0.05, 3.55),
    (0.10, 3.68),
    (0.20, 3.73),
    (0.50, 3.82),
    (0.80, 3.98),
    (0.95, 4.12),
    (1.00, 4.20),
)
"""(state of charge, open-circuit volts per cell) of a LiPo cell at low discharge rate."""


@dataclass(frozen=True)
class BatteryParams:
    capacity_mah: float = 2200.0  # a 3S 2,200 mAh pack, usual for a 0.65 kg quadcopter
    cells: int = 3
    resistance_ohm: float = 0.030  # the pack's internal resistance (10 mOhm a cell)
    efficiency: float = 0.7  # shaft power over electrical power, motors and ESCs
    avionics_w: float = 2.0  # flight controller, receiver, sensors

    def __post_init__(self) -> None:
        if not (self.capacity_mah > 0 and self.cells >= 1 and self.resistance_ohm > 0):
            raise ValueError("battery: capacity, cells and resistance must be positive")
        if not 0.0 < self.efficiency <= 1.0 or self.avionics_w < 0:
            raise ValueError("battery: efficiency must be in (0, 1], avionics power not negative")


def cell_ocv(soc: float) -> float:
    """Open-circuit volts of one cell at state of charge ``soc`` (0..1, clamped)."""
    soc = min(max(soc, 0.0), 1.0)
    for (s0, v0), (s1, v1) in itertools.pairwise(OCV_CURVE):
        if soc <= s1:
            return v0 + (v1 - v0) * (soc - s0) / (s1 - s0)
    return OCV_CURVE[-1][1]


def electrical_power(rotor_speeds, kM: float, p: BatteryParams) -> float:
    """Watts drawn for rotor speeds (rad/s): ``kM sum(w^3) / eta + P_avionics``."""
    return kM * sum(abs(w) ** 3 for w in rotor_speeds) / p.efficiency + p.avionics_w


def current_for(power_w: float, ocv: float, p: BatteryParams) -> float:
    """Amperes for ``power_w`` from a pack at ``ocv`` volts open-circuit: the smaller root of
    ``R I^2 - OCV I + P = 0``; past the most the pack can give (``OCV^2 / 4R``), that most's current."""
    r = p.resistance_ohm
    disc = ocv * ocv - 4.0 * r * power_w
    return (ocv - math.sqrt(max(disc, 0.0))) / (2.0 * r)


class Battery:
    """The pack's state: charge drawn (mAh), and the last voltage and current."""

    def __init__(self, params: BatteryParams | None = None) -> None:
        self.params = params or BatteryParams()
        self.drawn_mah = 0.0
        self.current_a = 0.0
        self.voltage_v = self.ocv()

    @property
    def soc(self) -> float:
        return max(0.0, 1.0 - self.drawn_mah / self.params.capacity_mah)

    def ocv(self) -> float:
        return self.params.cells * cell_ocv(self.soc)

    def step(self, rotor_speeds, kM: float, dt: float) -> None:
        """Draw the power of ``rotor_speeds`` for ``dt`` seconds."""
        ocv = self.ocv()
        self.current_a = current_for(electrical_power(rotor_speeds, kM, self.params), ocv, self.params)
        self.voltage_v = ocv - self.current_a * self.params.resistance_ohm
        self.drawn_mah += self.current_a * dt / 3.6


def hover_endurance_s(m: float, g: float, kf: float, kM: float, p: BatteryParams, usable: float = 0.8) -> float:
    """Seconds of hover until ``usable`` of the capacity is drawn, from this model (1 s steps)."""
    w = math.sqrt(m * g / (4.0 * kf))
    b = Battery(p)
    t = 0.0
    while b.drawn_mah < usable * p.capacity_mah:
        b.step((w, w, w, w), kM, 1.0)
        t += 1.0
    return t
