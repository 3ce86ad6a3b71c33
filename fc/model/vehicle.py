"""The vehicle's parameters: the paper's Table 1, in one place, with units and sources.

``VehicleParams`` is the one source of truth for the airframe. Kernels take it as a flat
float array (``VehicleParams.as_array()``) indexed by the constants below, because a compiled
kernel reads an array in nanoseconds and a Python object in microseconds.

The Jz question: Table 1 prints ``Jz = 1.3e-3 kg m^2``, smaller than ``Jx = Jy = 7.5e-3``. A flat
plus-frame has ``Jz ~ Jx + Jy``, and the same airframe elsewhere in the literature has 1.3e-2, so
1.3e-3 is probably a typo. The printed value is the default (it is what the paper ran, and it
decides the yaw axis's sampled-data bound); ``vehicles/jz-corrected.toml`` flies the other one,
and every result says which value it used (``VehicleParams.Jz`` is in every JSON report).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

import numpy as np


def _param(default: float, unit: str, source: str, doc: str, minimum: float = 0.0) -> float:
    return field(default=default, metadata={"unit": unit, "source": source, "doc": doc, "min": minimum})


@dataclass(frozen=True)
class VehicleParams:
    """Airframe, rotor and drag parameters (SI units). Defaults: the paper's Table 1."""

    m: float = _param(0.65, "kg", "Table 1", "mass", 1e-6)
    g: float = _param(9.81, "m/s^2", "Table 1", "gravitational acceleration", 1e-6)
    Jx: float = _param(7.5e-3, "kg m^2", "Table 1", "moment of inertia about body x", 1e-9)
    Jy: float = _param(7.5e-3, "kg m^2", "Table 1", "moment of inertia about body y", 1e-9)
    Jz: float = _param(
        1.3e-3, "kg m^2", "Table 1 as printed (1.3e-2 likely meant)", "moment of inertia about body z", 1e-9
    )
    Jr: float = _param(6e-5, "kg m^2", "Table 1", "rotor (motor) inertia")
    l: float = _param(0.23, "m", "Table 1", "arm length, centre to rotor axis", 1e-6)
    kf: float = _param(3.13e-5, "N s^2", "Table 1", "thrust coefficient, T_i = kf w_i^2", 1e-12)
    kM: float = _param(7.5e-7, "N m s^2", "Table 1", "rotor drag-moment coefficient", 1e-12)
    krx: float = _param(0.1, "N m s", "Table 1", "rotational drag about body x")
    kry: float = _param(0.1, "N m s", "Table 1", "rotational drag about body y")
    krz: float = _param(0.15, "N m s", "Table 1", "rotational drag about body z")
    ktx: float = _param(0.1, "N s/m", "Table 1", "translational drag along world x")
    kty: float = _param(0.1, "N s/m", "Table 1", "translational drag along world y")
    ktz: float = _param(0.15, "N s/m", "Table 1", "translational drag along world z")
    rotor_max: float = _param(450.0, "rad/s", "Section IV-B", "rotor speed limit (floor is 0)", 1.0)
    motor_tau: float = _param(
        0.0, "s", "project (the paper assumes instant rotors)", "first-order motor lag time constant; 0 = instant"
    )

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise ValueError(f"vehicle parameter {f.name} must be a finite number, got {value!r}")
            if value < f.metadata["min"]:
                raise ValueError(
                    f"vehicle parameter {f.name} = {value} is below its minimum {f.metadata['min']}"
                    f" ({f.metadata['doc']}, {f.metadata['unit']})"
                )

    def as_array(self, wind: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> np.ndarray:
        """The flat float array that kernels read, in field order (see the P_* indices), and then
        the air's velocity (NED, m/s, ``P_WIND_N..D``): still air unless a campaign blows it."""
        return np.array([*(float(getattr(self, f.name)) for f in fields(self)), *map(float, wind)])

    @property
    def hover_rotor_speed(self) -> float:
        """Rotor speed (rad/s) at which four rotors carry the weight: ``sqrt(m g / (4 kf))``."""
        return math.sqrt(self.m * self.g / (4.0 * self.kf))

    @property
    def thrust_max(self) -> float:
        """Collective thrust (N) of four rotors at ``rotor_max``: what MAVLink's normalised thrust 1 means."""
        return 4.0 * self.kf * self.rotor_max**2

    @property
    def inertia(self) -> tuple[float, float, float]:
        return (self.Jx, self.Jy, self.Jz)

    def with_overrides(self, **values: float) -> VehicleParams:
        """A copy with some parameters changed; unknown names are an error that lists the known ones."""
        known = {f.name for f in fields(self)}
        unknown = sorted(set(values) - known)
        if unknown:
            raise ValueError(f"unknown vehicle parameter(s) {', '.join(unknown)}; known: {', '.join(sorted(known))}")
        return replace(
            self, **{k: float(v) if isinstance(v, int) and not isinstance(v, bool) else v for k, v in values.items()}
        )

    def to_dict(self) -> dict[str, float]:
        return asdict(self)

    @classmethod
    def from_toml(cls, path: str | Path, base: VehicleParams | None = None) -> VehicleParams:
        """Table 1 (or ``base``) overridden by the keys of a TOML file.

        The file holds plain ``name = value`` pairs, or the same under a ``[vehicle]`` table.
        Errors name the file and the key.
        """
        from fc.process.inputs import read_toml

        data = read_toml(path, "vehicle")
        if set(data) == {"vehicle"} and isinstance(data["vehicle"], dict):
            data = data["vehicle"]
        try:
            return (base or cls()).with_overrides(**data)
        except ValueError as exc:
            raise ValueError(f"{path}: {exc}") from None


def parameter_table() -> list[dict[str, object]]:
    """Name, default, unit, source and meaning of every vehicle parameter (for docs and --help)."""
    return [
        {"name": f.name, "default": f.default, **{k: f.metadata[k] for k in ("unit", "source", "doc")}}
        for f in fields(VehicleParams)
    ]


# Indices into VehicleParams.as_array(), read by compiled kernels as compile-time constants.
P_M, P_G, P_JX, P_JY, P_JZ, P_JR, P_L, P_KF, P_KM = 0, 1, 2, 3, 4, 5, 6, 7, 8
P_KRX, P_KRY, P_KRZ, P_KTX, P_KTY, P_KTZ, P_ROTOR_MAX, P_MOTOR_TAU = 9, 10, 11, 12, 13, 14, 15, 16
P_WIND_N, P_WIND_E, P_WIND_D = 17, 18, 19  # not parameters: the air the vehicle flies in (as_array)

_names = [f.name for f in fields(VehicleParams)]
assert _names.index("m") == P_M and _names.index("krx") == P_KRX and _names.index("motor_tau") == P_MOTOR_TAU
assert len(_names) == P_MOTOR_TAU + 1
del _names
