"""Where fc's EKF spends a frame: the cost of its parts, each timed alone in compiled loops.

    python bench/bench_ekf_steps.py [--frames 50000]

A hover at fc's 250 Hz IMU with the realistic profile's figures (GPS at 10 Hz, baro at 62.5 Hz,
the compass every frame), the filter converged first; then ``ekf_update`` over ``--frames`` frames
(the whole filter, its 125 Hz steps included), the same with the steps held off (what every frame
costs), and one step's parts alone: the prediction (``_predict``, the generated covariance
prediction inside it), one scalar fusion (``_fuse``), the health check (``_healthy``), the output
predictor's correction and its frame. Nanoseconds each, on one core. The batched engine's realistic
profile pays the frame's cost every control tick (docs/benchmarks.md).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from fc.estimation import ekf
from fc.estimation.ekf import _correct_output, _fuse, _healthy, _output_step, _predict, ekf_update
from fc.kernels.jit import njit

RATE_HZ = 250.0
GPS_EVERY, BARO_EVERY = 25, 4  # frames: 10 Hz and 62.5 Hz at 250 Hz


@njit
def _hover(m: np.ndarray, frames: int, gps_every: int) -> None:
    """``frames`` IMU frames of a still hover, with a little deterministic wobble in every sensor."""
    gyro, accel = np.zeros(3), np.array([0.0, 0.0, -9.81])
    mag, position, velocity = np.array([0.2, 0.0, 0.4]), np.zeros(3), np.zeros(3)
    for k in range(frames):
        gyro[0] = 0.001 * (k % 7 - 3)
        accel[1] = 0.01 * (k % 5 - 2)
        position[0] = 0.1 * (k % 3 - 1)
        baro, has_baro, has_gps = 100.0 + 0.01 * (k % 11), k % BARO_EVERY == 0, k % gps_every == 0
        ekf_update(m, gyro, accel, mag, baro, has_baro, position, velocity, has_gps, 1.0 / RATE_HZ)


@njit
def _predicts(m: np.ndarray, e: int, n: int) -> None:
    for _ in range(n):
        _predict(m, e)


@njit
def _fuses(m: np.ndarray, n: int) -> float:
    total = 0.0
    for _ in range(n):
        total += _fuse(m, 8, -1.0, -1, 0.0, 0.001, 1.0, True, -1, 0.0)
    return total


@njit
def _checks(m: np.ndarray, n: int) -> int:
    healthy = 0
    for _ in range(n):
        healthy += _healthy(m)
    return healthy


@njit
def _corrections(m: np.ndarray, n: int) -> None:
    for _ in range(n):
        _correct_output(m)


@njit
def _output_frames(m: np.ndarray, n: int) -> None:
    gyro, accel = np.zeros(3), np.array([0.0, 0.0, -9.81])
    for _ in range(n):
        _output_step(m, gyro, accel, 1.0 / RATE_HZ)


def _ns(run, n: int) -> float:
    start = time.perf_counter()
    run(n)
    return (time.perf_counter() - start) / n * 1e9


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=50_000, help="frames (and calls) per figure")
    n = parser.parse_args().frames
    m = np.zeros(ekf.ekf_size(RATE_HZ, 0.11))
    ekf.ekf_configure(m, RATE_HZ, 9.81, 0.003, 0.05, 0.01, 0.1, 0.1, 0.5, 0.11, True)
    _hover(m, int(30 * RATE_HZ), GPS_EVERY)  # converged, and every kernel compiled below before timing
    held = m.copy()
    held[ekf.K_PERIOD] = 1e9  # no filter step is ever due: what every frame costs by itself
    parts = {
        "ekf_update, a frame (its steps included)": lambda k: _hover(m.copy(), k, GPS_EVERY),
        "ekf_update, a frame with no step due": lambda k: _hover(held.copy(), k, GPS_EVERY),
        "_predict (one step; the covariance prediction in it)": lambda k: _predicts(m.copy(), ekf.IMU0, k),
        "_fuse (one scalar measurement)": lambda k: _fuses(m.copy(), k),
        "_healthy (every state finite)": lambda k: _checks(m, k),
        "_correct_output (a step's output correction)": lambda k: _corrections(m.copy(), k),
        "_output_step (a frame of the output predictor)": lambda k: _output_frames(m.copy(), k),
    }
    for run in parts.values():
        run(10)  # compiled (or loaded from numba's cache) before it is timed
    period = m[ekf.K_PERIOD] * RATE_HZ
    print(f"fc's EKF at {RATE_HZ:g} Hz IMU, a step every {period:g} frames; ns each, {n:,} calls")
    print("| part | ns |")
    print("| --- | --- |")
    for name, run in parts.items():
        print(f"| {name} | {_ns(run, n):.0f} |", flush=True)


if __name__ == "__main__":
    main()
