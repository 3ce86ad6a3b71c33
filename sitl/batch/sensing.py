"""The batched engine's sensing step: the truth's sensors (sitl.sensors) into fc's estimator
(fc.estimation), one frame a tick, compiled alone and called by the flight loop through its address;
and ``sense_array``, what the step reads of a timing profile (its layout: sitl.batch.layout)."""

from __future__ import annotations

import contextlib
import math
from collections.abc import Callable, Iterator
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from fc.estimation import ekf, mahony
from fc.estimation.ekf import SETTLE_S, ekf_update
from fc.estimation.estimator import EST_EKF, ESTIMATOR_NAMES, SensorFigures, configured_ekf
from fc.estimation.mahony import estimator_update
from fc.kernels.jit import njit, pointer_cached, pointer_kernel
from fc.model.signals import STATE_SIZE
from fc.model.vehicle import P_G, VehicleParams
from sitl.batch.layout import (
    SENSE_BARO_DT,
    SENSE_BARO_EVERY,
    SENSE_BARO_NOISE,
    SENSE_EKF,
    SENSE_GPS_DELAY,
    SENSE_GPS_EVERY,
    SENSE_GPS_NOISE,
    SENSE_GPS_WANDER,
    SENSE_GPS_WANDER_A,
    SENSE_IMU,
    SENSE_IMU_EVERY,
    SENSE_MAHONY,
    SENSE_MEMORY,
    SENSE_MEMORY_SIZE,
    SENSE_ON,
    SENSE_SETTLE_TICKS,
    SENSE_SIZE,
)
from sitl.batch.noise import STREAM_SIZE, normal, normals_into, start_stream
from sitl.plant import (
    derivative_into,
)
from sitl.sensors import FIELD_ALTITUDE_MSL_M, IMU_SIZE, imu_figures, imu_measure

if TYPE_CHECKING:
    from fc.process.profiles import Profile

SENSE_SIGNATURE = "void(f8[::1], f8[::1], f8, f8[::1], i8, f8, f8[::1], f8[:, ::1], f8[::1], f8[::1], i8)"
"""``_sense`` as the flight loop calls it, through its address (``sensing_kernel``)."""


def _sense(
    state: np.ndarray,
    vp: np.ndarray,
    g_nominal: float,
    sense: np.ndarray,
    frame: int,
    dt: float,
    estimate: np.ndarray,
    sensed: np.ndarray,
    noise: np.ndarray,
    d_work: np.ndarray,
    kind: int,
) -> None:
    """One frame of the truth's sensors (sitl.sensors: IMU every tick, the baro and the GPS every
    so many, the fix ``SENSE_GPS_DELAY`` ticks late and wandering as sitl's) into fc's estimator
    (``kind``: fc.estimation.mahony's or fc.estimation.ekf's). ``estimate`` holds the estimator's
    memory, then the truth's recent position and velocity (a ring of the delay's length), then the
    fix's wander.

    The IMU reads the truth every tick; its noise is drawn at the profile's IMU rate (every
    ``SENSE_IMU_EVERY`` ticks, held between: band-limited as a real IMU's low-pass filter makes
    it), the baro's and the GPS's only on their own frames, all from the vehicle's own stream
    (sitl.batch.noise). numba's normal draw cost 40 ns here: 13 of them a tick were 520 of the
    790 ns a tick of sensing cost at 2 kHz; held they are 1.2.

    Compiled once and called, not inlined into the flight loop: the loop then compiled in 14 s
    instead of 20 s on this VM, and the call costs nothing measurable (2.69 M vehicle-steps/s at
    250 Hz against 2.65 M inlined)."""
    x = state[:STATE_SIZE]
    derivative_into(x, state[STATE_SIZE:], vp, d_work)
    for i in range(3):
        sensed[4, i] = d_work[3 + i]
    size = int(sense[SENSE_MEMORY_SIZE])
    delay = int(sense[SENSE_GPS_DELAY])
    ring = size
    wander = size + 6 * max(delay, 1)
    stream = wander + 3
    if frame % int(sense[SENSE_IMU_EVERY]) == 0:
        normals_into(estimate, stream, noise, 0, 9)
    imu_measure(x, sensed[4], vp[P_G], sense[SENSE_IMU : SENSE_IMU + IMU_SIZE], noise, sensed[0], sensed[1], sensed[2])
    has_baro = frame % int(sense[SENSE_BARO_EVERY]) == 0
    if has_baro:
        noise[9] = normal(estimate, stream)
    baro = FIELD_ALTITUDE_MSL_M - x[2] + sense[SENSE_BARO_NOISE] * noise[9]
    every = int(sense[SENSE_GPS_EVERY])
    has_gps = every > 0 and frame % every == 0
    if has_gps:
        normals_into(estimate, stream, noise, 10, 3)
    # the fix of the truth SENSE_GPS_DELAY ticks ago: the ring's slot of this frame holds it
    slot = ring + 6 * (frame % max(delay, 1))
    for i in range(3):
        then_p, then_v = x[i], x[3 + i]
        if delay > 0:
            then_p, then_v = estimate[slot + i], estimate[slot + 3 + i]
            estimate[slot + i], estimate[slot + 3 + i] = x[i], x[3 + i]
        sensed[3, i] = then_v + sense[SENSE_GPS_NOISE] * noise[10 + i]
        sensed[5, i] = then_p + estimate[wander + i]
    if has_gps and sense[SENSE_GPS_WANDER] > 0.0:  # sitl.sensors.SensorModel._gps_wander
        a = sense[SENSE_GPS_WANDER_A]
        for i in range(3):
            sigma = sense[SENSE_GPS_WANDER] * (1.5 if i == 2 else 1.0)
            estimate[wander + i] = a * estimate[wander + i] + math.sqrt(1.0 - a * a) * sigma * normal(estimate, stream)
    if kind == SENSE_EKF:
        ekf_update(estimate, sensed[0], sensed[1], sensed[2], baro, has_baro, sensed[5], sensed[3], has_gps, dt)
    else:
        estimator_update(
            estimate, sensed[0], sensed[1], sensed[2], baro, has_baro, sensed[3], has_gps, dt, sense[SENSE_BARO_DT],
            g_nominal,
        )  # fmt: skip


@njit
def start_sensing(state: np.ndarray, sense: np.ndarray, estimate: np.ndarray, kind: int, seed: int) -> None:
    """The estimator's memory as ``sense`` gives it, the GPS ring full of the start (at rest: the
    truth's position and velocity), the sensors' noise stream started from ``seed``
    (sitl.batch.noise), the fix's wander drawn stationary from it."""
    size = int(sense[SENSE_MEMORY_SIZE])
    for i in range(size):
        estimate[i] = sense[SENSE_MEMORY + i]
    if kind == SENSE_MAHONY:
        estimate[mahony.E_H] = -state[2]
    delay = max(int(sense[SENSE_GPS_DELAY]), 1)
    for k in range(delay):
        for i in range(6):
            estimate[size + 6 * k + i] = state[i]
    wander = size + 6 * delay
    stream = wander + 3
    start_stream(estimate, stream, seed)
    normals_into(estimate, stream, estimate, wander, 3)
    for i in range(3):
        estimate[wander + i] *= sense[SENSE_GPS_WANDER] * (1.5 if i == 2 else 1.0)


@njit
def estimated_state(estimate: np.ndarray, kind: int, x_est: np.ndarray) -> None:
    """What the controller flies on, from the estimator's memory (fc.estimation.estimator.Estimator.state)."""
    if kind == SENSE_EKF:
        for i in range(3):
            x_est[i] = estimate[ekf.O_P + i]
            x_est[3 + i] = estimate[ekf.O_V + i]
            x_est[10 + i] = estimate[ekf.K_RATE + i]
        for i in range(4):
            x_est[6 + i] = estimate[ekf.O_Q + i]
    else:
        x_est[2] = -estimate[mahony.E_H]
        x_est[5] = -estimate[mahony.E_DH]
        for i in range(4):
            x_est[6 + i] = estimate[mahony.E_Q + i]
        for i in range(3):
            x_est[10 + i] = estimate[mahony.E_RATE + i]


def sensing_kernel() -> Callable:
    """The sensing step, with fc's estimators in it, compiled alone (``fc.kernels.jit.pointer_kernel``)
    for the flight loop, which calls it through its address: so the two compile apart, and side by
    side (``groundstation.campaign.runner.CompileAside``). A cold sensing loop took 36 s on this
    VM, 21 s of it this step."""
    return pointer_kernel(_sense, SENSE_SIGNATURE)


_STAND_IN: list[Callable] = []


@contextlib.contextmanager
def sensing_stand_in() -> Iterator[None]:
    """Within it, this process's sensing flights call a step that senses nothing (``_sense_nothing``)
    in place of ``sensing_kernel``: a flight then compiles the loop, which is the same kernel
    whichever step it is handed, without compiling the step (which
    ``groundstation.campaign.runner.CompileAside`` has compiled aside). What such a flight returns
    means nothing."""
    _STAND_IN.append(pointer_kernel(_sense_nothing, SENSE_SIGNATURE))
    try:
        yield
    finally:
        _STAND_IN.pop()


def _sense_nothing(state, vp, g_nominal, sense, frame, dt, estimate, sensed, noise, d_work, kind) -> None:
    """``_sense``'s arguments, and nothing sensed."""


def sensing_step() -> Callable:
    """The step a sensing flight calls: ``sensing_kernel``'s, or within ``sensing_stand_in`` its stand-in's."""
    return _STAND_IN[-1] if _STAND_IN else sensing_kernel()


def sensing_compiled() -> bool:
    """Whether numba's cache holds the sensing step (``fc.kernels.jit.pointer_cached``)."""
    return pointer_cached(_sense)


def sensing_scratch(sense: np.ndarray) -> int:
    """Floats of a flight's estimator scratch: its memory, the GPS ring, the fix's wander, the
    sensors' noise stream (sitl.batch.noise)."""
    if sense[SENSE_ON] == 0.0:
        return 0
    return int(sense[SENSE_MEMORY_SIZE]) + 6 * max(int(sense[SENSE_GPS_DELAY]), 1) + 3 + STREAM_SIZE


def sense_array(profile: Profile, rate_hz: float, estimator: str = "ekf") -> np.ndarray:
    """The engine's sensors for a timing ``profile`` and fc's ``estimator`` (``ekf`` or ``mahony``,
    fc's EST_TYPE): none for a profile that flies on the truth.

    The estimator runs every control tick on sensors sampled every tick (an IMU read at the loop
    rate, as real ones are at 1-8 kHz), their noise the profile's, drawn at its IMU rate and held
    between (band-limited, as an IMU's low-pass filter makes it; the estimator told the noise
    density that is), the baro and GPS at the profile's own rates, the fix as late as
    the profile says (in whole ticks) and wandering as sitl's, and one second
    (fc.estimation.ekf.SETTLE_S) of the start hover before the flight begins, as fc has on the
    ground before it arms. The profile's motor lag and latency are not applied: they are the
    campaign's own uncertainties."""
    if estimator not in ESTIMATOR_NAMES:
        raise ValueError(f"unknown estimator '{estimator}'; choose one of {', '.join(ESTIMATOR_NAMES)}")
    if profile.truth_to_controller:
        return np.zeros(SENSE_SIZE)
    gps_every = max(1, round(rate_hz / profile.gps_rate_hz)) if profile.gps_rate_hz > 0 else 0
    delay_ticks = round(profile.gps_delay_s * rate_hz)
    kind = SENSE_EKF if ESTIMATOR_NAMES[estimator] == EST_EKF else SENSE_MAHONY
    # the estimator as fc would make it for an IMU read every tick, the baro at the origin: the
    # held noise integrates over a second as white noise of sqrt(rate / IMU rate) times the
    # profile's figure a tick would; the magnetometer's last sample of a filter step is fused,
    # and it carries the profile's figure
    scale = math.sqrt(rate_hz / profile.imu_rate_hz)
    figures = replace(
        SensorFigures.of(profile),
        imu_rate_hz=rate_hz,
        gyro_noise=profile.gyro_noise * scale,
        accel_noise=profile.accel_noise * scale,
        gps_delay_s=delay_ticks / rate_hz,
    )
    if kind == SENSE_EKF:
        memory = configured_ekf(figures, VehicleParams().g)
        memory[ekf.K_H0], memory[ekf.K_HAS_H0] = FIELD_ALTITUDE_MSL_M, 1.0  # h is altitude, as fc's on the ground
        memory[ekf.K_BARO_N] = ekf.BARO_ORIGIN_SAMPLES
    else:
        memory = np.zeros(mahony.ESTIMATOR_SIZE)
        memory[mahony.E_Q], memory[mahony.E_H0], memory[mahony.E_HAS_H0] = 1.0, FIELD_ALTITUDE_MSL_M, 1.0
    sense = np.zeros(SENSE_SIZE + memory.size)
    sense[SENSE_ON] = kind
    sense[SENSE_IMU : SENSE_IMU + IMU_SIZE] = imu_figures(profile)
    sense[SENSE_IMU_EVERY] = max(1, round(rate_hz / profile.imu_rate_hz))
    sense[SENSE_BARO_NOISE] = profile.baro_noise_m
    sense[SENSE_BARO_EVERY] = max(1, round(rate_hz / profile.baro_rate_hz))
    sense[SENSE_GPS_EVERY] = gps_every
    sense[SENSE_GPS_NOISE] = profile.gps_velocity_noise
    sense[SENSE_BARO_DT] = sense[SENSE_BARO_EVERY] / rate_hz
    sense[SENSE_SETTLE_TICKS] = round(SETTLE_S * rate_hz)
    sense[SENSE_GPS_WANDER] = profile.gps_position_noise
    sense[SENSE_GPS_WANDER_A] = math.exp(-gps_every / rate_hz / profile.gps_position_tau) if gps_every else 0.0
    sense[SENSE_GPS_DELAY] = delay_ticks
    sense[SENSE_MEMORY_SIZE] = memory.size
    sense[SENSE_MEMORY:] = memory
    return sense
