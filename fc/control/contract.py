"""The controller contract: what every control law is, the paper's four and a user's own alike.

A control law is one Python module (a file, or a module of an installed package) that declares

- ``GAINS``: a dict of gain name -> ``Gain(default, unit, minimum, maximum, doc)``. They become
  ``gcs sim --gain NAME=VALUE`` overrides, a campaign's gains and, in ``fc``, MAVLink parameters;
- ``MEMORY``: how many floats of internal memory the law keeps (integrators, filters, auxiliary
  states; 0 when it keeps none). The memory starts, and restarts, at zero;
- ``tick(state, setpoint, rotor_speeds, gains, memory, dt, vehicle, out)``: one control period.
  It reads the state (13: the truth, or fc's estimate of it), the setpoint (13), the measured
  rotor speeds (4, rad/s), its gains (an array in ``GAINS``'s order: ``gains[G.kp]`` with
  ``G = gain_index(GAINS)``), its memory (updated in place), the period ``dt`` (s) and the
  nominal vehicle's parameters, and writes the wrench ``[T, tau_x, tau_y, tau_z]`` (N, N m; body
  FRD, thrust up along -z) into ``out``. It returns nothing.

and may declare ``NAME`` (default: the file's stem), ``check_rate(gains, vehicle, rate_hz)`` that
raises ``ValueError`` saying why the law cannot fly at that control rate, and
``CLIMB_TIME_CONSTANT`` (s, default 1.0: how long the law takes to close an altitude error, which
bounds how far ahead the climb-rate limit puts an altitude target; ``fc.control.envelope``).

``tick`` is written in the subset of Python that numba compiles (numbers, ``math``, small
numpy arrays, calls to the views below and to plain functions of the same file): the same source
runs as plain Python under a debugger (``QUADSITL_KERNELS=python``), compiled just in time in
process and in the batched engine, and in ``fc``. Read the state and setpoint with the named views
below (``altitude(state)``, ``target_attitude(setpoint)``...), never by index.

The paper's four are written on this contract too (``fc.control.controllers``); each builds its
``ControlLaw`` in Python because some of their gains are derived (Nonlinear1's LQR).
"""

from __future__ import annotations

import math
from collections import namedtuple
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from fc.model.vehicle import (
    P_G,
    P_JR,
    P_JX,
    P_JY,
    P_JZ,
    P_KF,
    P_KM,
    P_KRX,
    P_KRY,
    P_KRZ,
    P_KTZ,
    P_L,
    P_M,
    P_ROTOR_MAX,
    VehicleParams,
)

TICK_ARGUMENTS = ("state", "setpoint", "rotor_speeds", "gains", "memory", "dt", "vehicle", "out")
TICK_SIGNATURE = "void(f8[:], f8[:], f8[:], f8[:], f8[:], f8, f8[:], f8[:])"
"""The numba signature of every tick, for the ahead-of-time kernels of ``fc``."""
ENGINE_TICK_SIGNATURE = TICK_SIGNATURE.replace("f8[:]", "f8[::1]")
"""The same, on the contiguous arrays of the batched engine, which calls a law through its address
(``fc.kernels.jit.pointer_kernel``)."""
CAUGHT_TICK_SIGNATURE = ENGINE_TICK_SIGNATURE.replace("void(", "i8(", 1)
"""A guarded law's tick in the batched engine (``fc.control.law_loader.engine_tick(law, caught=True)``):
the same arguments, and 1 when the tick raised (0 when it returned)."""
DEFAULT_CLIMB_TIME_CONSTANT_S = 1.0


@dataclass(frozen=True)
class Gain:
    """One gain of a law: its default, unit, bounds (inclusive) and what it does."""

    default: float | None = None  # required: a law whose gain has none is refused (fc.control.law_loader)
    unit: str = ""
    minimum: float = -math.inf
    maximum: float = math.inf
    doc: str = ""
    parameter: str | None = None  # its MAVLink parameter name in fc (default: from the law's name)

    def check(self, name: str, value: float) -> None:
        if not math.isfinite(value):
            raise ValueError(f"gain {name} = {value} is not a finite number")
        if not self.minimum <= value <= self.maximum:
            raise ValueError(f"gain {name} = {value:g} is outside [{self.minimum:g}, {self.maximum:g}] {self.unit}")


def gain_index(gains: Mapping[str, Gain]) -> Any:
    """The gains' positions by name (``gains[G.kp]`` in a tick): a namedtuple, a constant to numba."""
    return namedtuple("GainIndex", list(gains))(*range(len(gains)))


@dataclass(frozen=True)
class ControlLaw:
    """A law as the flight controller, ``gcs sim`` and the batched engine fly it.

    ``prepare(values, vehicle)`` turns the named gains into the array the tick reads (the
    declared order by default; the paper's Nonlinear1 solves its LQR there) and raises
    ``ValueError`` for a value the law cannot fly; ``check_rate(values, vehicle, rate_hz)`` and
    ``climb_time_constant(values)`` as in the module docstring, with the gains by name."""

    name: str
    tick: Callable[..., None]
    gains: Mapping[str, Gain]
    memory_size: int = 0
    source: str = ""  # where it came from: a built-in's module, a file's path
    prepare: Callable[[dict[str, float], VehicleParams], np.ndarray] | None = None
    check_rate: Callable[[dict[str, float], VehicleParams, float], None] | None = None
    climb_time_constant: Callable[[dict[str, float]], float] | None = None
    builtin: bool = False
    doc: str = ""
    file_text: str | None = field(default=None, compare=False, repr=False)  # a file law's source

    def values(self, overrides: Mapping[str, float] | None = None) -> dict[str, float]:
        """The gains by name: the defaults, then ``overrides`` (an unknown name is refused)."""
        values = {name: float(g.default) for name, g in self.gains.items()}
        for name, value in (overrides or {}).items():
            if name not in self.gains:
                known = ", ".join(self.gains) or "none"
                raise ValueError(f"unknown gain '{name}' for {self.name}; known: {known}")
            values[name] = float(value)
        return values

    def gain_array(self, values: dict[str, float], vehicle: VehicleParams) -> np.ndarray:
        """What the tick reads as ``gains``, after each value is checked against its bounds."""
        for name, value in values.items():
            self.gains[name].check(name, value)
        if self.prepare is not None:
            return np.ascontiguousarray(self.prepare(values, vehicle), dtype=float)
        return np.array([values[name] for name in self.gains], dtype=float)

    def __reduce__(self) -> tuple:
        """A law pickles as where it comes from (a file's law as its text), so that a Dask worker
        that cannot see the file, or a process that never imported it, rebuilds the same law."""
        from fc.control import law_loader

        if self.file_text is not None:
            return law_loader.law_from_text, (self.file_text, self.source)
        return law_loader.load_law, (self.spec,)

    @property
    def spec(self) -> str:
        """What ``--controller`` takes to select this law again."""
        return self.name if self.builtin else self.source

    def climb_time_constant_s(self, values: dict[str, float]) -> float:
        if self.climb_time_constant is None:
            return DEFAULT_CLIMB_TIME_CONSTANT_S
        return float(self.climb_time_constant(values))


# ---- named views of the state, the setpoint and the vehicle (fc.model.signals's layout) -----
# Plain functions: numba compiles them into a tick that calls them (fc.control.law_loader), and
# plain Python runs them as they are.


def position_ned(state: np.ndarray) -> tuple[float, float, float]:
    """World NED position (m)."""
    return state[0], state[1], state[2]


def velocity_ned(state: np.ndarray) -> tuple[float, float, float]:
    """World NED velocity (m/s)."""
    return state[3], state[4], state[5]


def altitude(state: np.ndarray) -> float:
    """Altitude (m, up): ``-z``."""
    return -state[2]


def climb_rate(state: np.ndarray) -> float:
    """Climb rate (m/s, up): ``-vz``."""
    return -state[5]


def attitude(state: np.ndarray) -> tuple[float, float, float, float]:
    """Attitude quaternion ``[w, x, y, z]``, body (FRD) -> world (NED)."""
    return state[6], state[7], state[8], state[9]


def body_rates(state: np.ndarray) -> tuple[float, float, float]:
    """Body angular velocity ``[p, q, r]`` (rad/s, FRD)."""
    return state[10], state[11], state[12]


def target_attitude(setpoint: np.ndarray) -> tuple[float, float, float, float]:
    """Desired attitude quaternion ``q_d = [w, x, y, z]``."""
    return setpoint[0], setpoint[1], setpoint[2], setpoint[3]


def target_body_rates(setpoint: np.ndarray) -> tuple[float, float, float]:
    """Desired body angular velocity ``Omega_d`` (rad/s)."""
    return setpoint[4], setpoint[5], setpoint[6]


def target_angular_acceleration(setpoint: np.ndarray) -> tuple[float, float, float]:
    """``dOmega_d`` (rad/s^2)."""
    return setpoint[7], setpoint[8], setpoint[9]


def target_altitude(setpoint: np.ndarray) -> float:
    """``h_d`` (m, up)."""
    return setpoint[10]


def target_climb_rate(setpoint: np.ndarray) -> float:
    """``dh_d`` (m/s, up)."""
    return setpoint[11]


def target_climb_acceleration(setpoint: np.ndarray) -> float:
    """``ddh_d`` (m/s^2, up)."""
    return setpoint[12]


def mass(vehicle: np.ndarray) -> float:
    """Nominal mass (kg)."""
    return vehicle[P_M]


def gravity(vehicle: np.ndarray) -> float:
    """g (m/s^2)."""
    return vehicle[P_G]


def inertia(vehicle: np.ndarray) -> tuple[float, float, float]:
    """``Jx, Jy, Jz`` (kg m^2)."""
    return vehicle[P_JX], vehicle[P_JY], vehicle[P_JZ]


def rotor_inertia(vehicle: np.ndarray) -> float:
    """``J_r`` (kg m^2), of the gyroscopic term of Eq. (3)."""
    return vehicle[P_JR]


def arm_length(vehicle: np.ndarray) -> float:
    """``l`` (m)."""
    return vehicle[P_L]


def thrust_coefficient(vehicle: np.ndarray) -> float:
    """``k_f`` (N s^2): a rotor's thrust is ``k_f w^2``."""
    return vehicle[P_KF]


def torque_coefficient(vehicle: np.ndarray) -> float:
    """``k_M`` (N m s^2): a rotor's drag torque is ``k_M w^2``."""
    return vehicle[P_KM]


def rotational_drag(vehicle: np.ndarray) -> tuple[float, float, float]:
    """``k_r`` diagonal (N m s)."""
    return vehicle[P_KRX], vehicle[P_KRY], vehicle[P_KRZ]


def vertical_drag(vehicle: np.ndarray) -> float:
    """``k_t,z`` (N s/m)."""
    return vehicle[P_KTZ]


def max_rotor_speed(vehicle: np.ndarray) -> float:
    """The rotors' upper limit (rad/s)."""
    return vehicle[P_ROTOR_MAX]


def gyro_speed(rotor_speeds: np.ndarray) -> float:
    """``w_r = w1 - w2 + w3 - w4`` (rad/s), of the gyroscopic term of Eq. (3)."""
    return rotor_speeds[0] - rotor_speeds[1] + rotor_speeds[2] - rotor_speeds[3]


VIEWS: tuple[Callable, ...] = (
    position_ned,
    velocity_ned,
    altitude,
    climb_rate,
    attitude,
    body_rates,
    target_attitude,
    target_body_rates,
    target_angular_acceleration,
    target_altitude,
    target_climb_rate,
    target_climb_acceleration,
    mass,
    gravity,
    inertia,
    rotor_inertia,
    arm_length,
    thrust_coefficient,
    torque_coefficient,
    rotational_drag,
    vertical_drag,
    max_rotor_speed,
    gyro_speed,
)
"""Every view a tick may call; ``fc.control.law_loader`` makes them known to numba."""

# Quaternion helpers of fc.model.frames that a tick may call too (allocation-free, scalars in and
# out). Imported on first use: fc.model.frames is a kernel module, and importing it before the
# ``fc`` process has chosen its kernel backend (fc.kernels.jit.use) would choose it.
HELPER_NAMES = ("quat_product", "rotation_entries", "quat_to_euler_of")


def helpers() -> tuple[Callable, ...]:
    from fc.model import frames

    return tuple(getattr(frames, name) for name in HELPER_NAMES)


def __getattr__(name: str) -> Any:
    if name in HELPER_NAMES:
        from fc.model import frames

        return getattr(frames, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
