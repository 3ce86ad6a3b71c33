"""The ahead-of-time kernels of the fc and sitl processes (fc/kernels/jit.py) are the JIT kernels: same
source, same options, same numbers, NaN for NaN where a pose or a sample is degenerate."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fc.control.controllers import make_controller
from fc.control.mixer import SATURATION_POLICIES
from fc.estimation.mahony import E_A_GPS, E_F_W, E_GPS_AGE, E_GPS_SAMPLES, E_Q, E_STARTED, ESTIMATOR_SIZE
from fc.kernels import jit
from fc.model.frames import euler_to_quat
from fc.model.signals import hover_state, level_setpoint
from fc.model.vehicle import VehicleParams
from fc.navigation.position_control import (
    GIVEN_ACCEL,
    GIVEN_POSITION,
    GIVEN_VELOCITY,
    STATE_SIZE,
    PositionController,
    PositionGains,
    gain_array,
)
from fc.process.profiles import load_profile
from sitl.sensors import imu_figures

VEHICLE = VehicleParams()
VP = VEHICLE.as_array()


def _state(roll: float = 0.3, pitch: float = -0.2, yaw: float = 0.5) -> np.ndarray:
    x = hover_state(1.5)
    x[3:6] = [0.2, -0.1, 0.3]
    x[6:10] = euler_to_quat(roll, pitch, yaw)
    x[10:13] = [0.4, -0.3, 0.2]
    return x


def _setpoint() -> np.ndarray:
    sp = level_setpoint(2.0)
    sp[0:4] = euler_to_quat(0.5, 0.1, -0.3)
    sp[4:7] = [0.1, 0.0, 0.05]
    sp[7:10] = [0.0, 0.2, 0.0]
    sp[11] = 0.3
    return sp


def _gains(name: str) -> np.ndarray:
    return make_controller(name, VEHICLE).gain_array


def _ekf_memory(frames: int) -> np.ndarray:
    """The EKF of the realistic profile after ``frames`` IMU frames of a hover with GPS (0: fresh)."""
    from fc.estimation.ekf import ekf_update
    from fc.estimation.estimator import SensorFigures, configured_ekf

    m = configured_ekf(SensorFigures.of(load_profile("realistic")), 9.81)
    for k in range(frames):
        gps = k % 25 == 0
        ekf_update(m, NOISE[0:3] * 0.01, np.array([0.0, 0.0, -9.81]) + NOISE[3:6] * 0.03, np.array([0.2, 0.0, 0.4]),
                   100.0 + 0.05 * NOISE[9], k % 5 == 0, NOISE[10:13] * 0.1, NOISE[7:10] * 0.05, gps, 0.004)  # fmt: skip
    return m


def _aided_memory() -> np.ndarray:
    """An estimator that has run for a while with GPS: the GPS-compensated branch."""
    e = np.zeros(ESTIMATOR_SIZE)
    e[E_Q : E_Q + 4] = euler_to_quat(0.2, -0.1, 0.3)
    e[E_STARTED], e[E_GPS_SAMPLES], e[E_GPS_AGE] = 1.0, 5.0, 0.1
    e[E_F_W : E_F_W + 3] = [0.9, -0.3, -9.7]
    e[E_A_GPS : E_A_GPS + 3] = [0.8, -0.2, 0.05]
    return e


ROTORS = np.array([300.0, 310.0, 290.0, 305.0])
NOISE = np.random.default_rng(3).standard_normal(13)
N3_STARTED = np.array([1.0, 0.1, 0.0, 0.0, 0.2, 0.1, 0.0, 0.0, 1.0])  # Nonlinear3's memory mid-flight
FLIP = _state(0.0, math.pi / 2, 0.0)  # Euler laws divide by cos(pitch) here


def _flown_memory(name: str) -> np.ndarray:
    """A robust law's memory after a few ticks of a roll step: its filters and observers started."""
    controller = make_controller(name, VEHICLE, 250.0)
    for _ in range(5):
        controller.update(_state(), _setpoint(), ROTORS)
    return controller.memory.copy()


POSITION_GAINS = gain_array(PositionGains(), 9.81)


def _flown_loop() -> np.ndarray:
    """The position loop's state after a second toward a far target: its integral, slope and
    derivative started, the acceleration at the tilt limit."""
    loop = PositionController(PositionGains(), 9.81)
    for _ in range(250):
        loop.update((0.0, 0.0), (0.0, 0.0), (math.cos(0.2), math.sin(0.2)), (100.0, -40.0))
    return loop.state.copy()


CASES = {
    **{
        f"fc__control__controllers__{module}__{module}_tick": [
            (x, _setpoint(), ROTORS, _gains(name), memory.copy(), 0.004, VP, np.zeros(4))
            for x in (_state(), FLIP)
            for memory in (np.zeros(make_controller(name, VEHICLE).memory.size), _flown_memory(name))
        ]
        for module, name in (("indi", "indi"), ("proposed_robust", "proposed-robust"), ("cascade", "cascade"))
    },
    **{
        f"fc__control__controllers__{module}__{module}{variant}_tick": [
            (x, _setpoint(), ROTORS, _gains(name), memory.copy(), 0.004, VP, np.zeros(4))
            for x in (_state(), FLIP)
            for memory in (np.zeros(9), N3_STARTED)
        ]
        for module, variant, name in (
            ("proposed", "", "proposed"),
            ("nonlinear1", "", "nonlinear1"),
            ("nonlinear2", "", "nonlinear2"),
            ("nonlinear2", "_derived", "nonlinear2-derived"),
            ("nonlinear3", "", "nonlinear3"),
        )
    },
    "fc__control__mixer__mix": [
        (np.array([w, 0.01, -0.02, 0.003]), VP, policy)
        for w in (3.0, 6.4, 30.0)
        for policy in SATURATION_POLICIES.values()
    ],
    "fc__estimation__mahony__estimator_update": [
        (
            memory.copy(),
            np.array([0.01, -0.02, 0.03]),
            np.array([0.1, 0.2, -9.8]),
            np.array([0.2, 0.0, 0.4]),
            12.0,
            has_baro,
            np.array([0.5, -0.2, 0.1]),
            has_gps,
            0.004,
            0.02,
            9.81,
        )
        for memory in (np.zeros(ESTIMATOR_SIZE), _aided_memory())
        for has_baro in (True, False)
        for has_gps in (True, False)
    ]
    + [
        (
            np.zeros(ESTIMATOR_SIZE),
            np.zeros(3),
            np.zeros(3),
            np.zeros(3),
            0.0,
            True,
            np.zeros(3),
            True,
            0.004,
            0.02,
            9.81,
        )
    ],  # 0/0
    "fc__estimation__ekf__ekf_update": [
        (
            memory.copy(),
            gyro,
            np.array([0.1, 0.2, -9.8]),
            np.array([0.2, 0.0, 0.4]),
            100.2,
            has_baro,
            np.array([0.5, -0.2, 0.1]),
            np.array([0.1, 0.0, -0.05]),
            has_gps,
            0.004,
        )
        for memory in (_ekf_memory(0), _ekf_memory(400))
        for has_baro, has_gps in ((True, True), (False, False))
        for gyro in (np.array([0.01, -0.02, 0.03]), np.array([math.nan, 0.0, math.inf]))
    ],
    "fc__model__frames__quat_to_euler": [(_state()[6:10],), (FLIP[6:10],)],
    "fc__model__frames__euler_to_quat": [(0.3, -1.2, 2.9)],
    "fc__model__frames__quat_to_rotation": [(_state()[6:10],)],
    "sitl__plant__advance": [
        (np.concatenate([_state(), ROTORS]), ROTORS * 1.01, VP, 0.001, 4, ground) for ground in (True, False)
    ],
    "sitl__plant__body_derivative": [
        (_state(), ROTORS, VP),
        (_state(), ROTORS, VEHICLE.as_array(wind=(3.0, -1.0, 0.5))),
    ],
    "fc__control__envelope__carrot": [(60.0, 2.0, 3.0), (-50.0, 2.0, 3.0), (2.5, 2.0, 3.0)],
    "fc__navigation__position_control__position_step": [
        (
            loop_state.copy(),
            POSITION_GAINS,
            1.0,
            -2.0,
            0.5,
            0.2,
            math.cos(0.4),
            math.sin(0.4),
            has,
            30.0,
            5.0,
            0.3,
            0.0,
            0.1,
            -0.2,
            speed,
            2.5,
            0.004,
        )
        for loop_state in (np.zeros(STATE_SIZE), _flown_loop())
        for has in (GIVEN_POSITION | GIVEN_VELOCITY, GIVEN_VELOCITY | GIVEN_ACCEL, GIVEN_ACCEL)
        for speed in (math.inf, 1.5)
    ],
    "sitl__sensors__imu_measure": [
        (_state(), np.array([0.3, -0.2, 1.1]), 9.81, imu_figures(load_profile(name)), NOISE, *np.zeros((3, 3)))
        for name in ("ideal", "realistic")
    ],
}


@pytest.fixture(scope="module")
def compiled():
    module = jit.compiled_module()
    assert module is not None, "the ahead-of-time build failed"
    return module


def test_every_exported_kernel_is_compared_here():
    assert sorted(CASES) == sorted(jit.exports())


def _copy(args: tuple) -> tuple:
    return tuple(a.copy() if isinstance(a, np.ndarray) else a for a in args)


@pytest.mark.parametrize("symbol", sorted(CASES))
def test_the_compiled_kernel_gives_the_jit_kernels_numbers(compiled, symbol):
    module_name, _, name = symbol.replace("__", ".").rpartition(".")
    jitted = getattr(__import__(module_name, fromlist=[name]), name)
    for args in CASES[symbol]:
        a, b = _copy(args), _copy(args)
        with np.errstate(all="ignore"):
            expected = jitted(*a)
            got = getattr(compiled, symbol)(*b)
        np.testing.assert_array_equal(np.asarray(got), np.asarray(expected))
        for before, after in zip(a, b, strict=True):  # kernels that work in place
            np.testing.assert_array_equal(after, before)


def test_a_failed_build_runs_the_kernels_as_plain_python(monkeypatch, capsys):
    def fail():
        raise jit.KernelBuildError("the ahead-of-time kernel build failed: gcc: not found")

    monkeypatch.setattr(jit, "_LOADED", False)
    monkeypatch.setattr(jit, "_MODULE", None)
    monkeypatch.setattr(jit, "_load_or_build", fail)
    _, fn = jit.EXPORTS["fc__control__mixer__mix"]
    kernel = jit.AotKernel("fc__control__mixer__mix", fn)
    wrench = np.array([6.4, 0.01, -0.02, 0.003])
    from fc.control.mixer import mix

    np.testing.assert_allclose(kernel(wrench, VP, 0), mix(wrench, VP, 0), rtol=1e-12)
    assert "gcc: not found; running the kernels as plain Python" in capsys.readouterr().err
