"""The batched engine: many flights of one scenario and one controller per call, each vehicle
with its own truth (mass, inertia, rotors, drag, motor lag, actuator delay) and its own air
(mean wind, Dryden turbulence, a 1-cos gust), the metrics computed as the flight runs.

It flies the same kernels as ``gcs sim`` (``sitl.lockstep.fly`` with ``fc.control.flight_controller``):
the control law's tick (``fc.control.contract``, any law: the paper's four or a user's file),
``fc.control.envelope.carrot``, ``fc.control.mixer.mix`` and
``sitl.plant.advance``, in the same order; and it judges the flight as
``groundstation.metrics.channel_metrics`` does, sample by sample instead of on a stored trace.
One vehicle with the nominal truth and still air gives ``gcs sim``'s metrics (a test holds it to
1e-9). The controllers keep the nominal vehicle: they and the mixer read ``nominal_vp``, the
plant reads each vehicle's ``truth_vp``.

Wind acts through the plant's drag on the air-relative velocity (``fc.model.vehicle.P_WIND_*``).
Dryden turbulence (MIL-F-8785C, low altitude) is generated in ``air`` from seeded white noise, at most
``TURBULENCE_RATE_HZ`` (every tick up to 1 kHz); the caller gives its intensities and scales
(``groundstation.campaign.draws.dryden``).

Its room: ``layout`` (the arrays' rows and columns, the numbers every part agrees on), ``air``
(wind, turbulence, gust), ``sensing`` (the truth's sensors into fc's estimator), ``loop`` (the
flight loop, a kernel) and here ``fly_batch``, which allocates the loop's scratch and calls it
with a flight's four parts: the ``Course`` (what every vehicle flies), the ``Fleet`` (the
vehicles and their air), the ``Autopilot`` (what flies them) and the ``Results`` (where the
metrics go).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np

from fc.control.contract import CAUGHT_TICK_SIGNATURE, ENGINE_TICK_SIGNATURE
from fc.kernels.jit import pointer_kernel
from sitl.batch.layout import CHANNELS, G_ON, GUARD_SIZE, SENSE_ON, WORK_COLS, WORK_ROWS
from sitl.batch.loop import flight_loop
from sitl.batch.sensing import sensing_scratch, sensing_step


class Course(NamedTuple):
    """What every vehicle of a batch flies: ``setpoints`` (n, 13) a tick each, at ``rate_hz``
    with ``steps`` plant steps a tick, from ``initial_state`` (fc.model.signals); ``references``
    (7, n) each channel's reference (deg, m; attitude 0) and ``judge`` (7, JUDGE_SIZE) each
    channel's band, the time its reference first moves, whether overshoot is judged, its
    direction, final value and the step it is judged against (``groundstation.metrics``' rules);
    ``places`` (n, 4) a position scenario's north, east and their rates
    (``Scenario.position_references``), or no rows: an attitude scenario's."""

    setpoints: np.ndarray
    references: np.ndarray
    judge: np.ndarray
    rate_hz: float
    steps: int
    initial_state: np.ndarray
    places: np.ndarray = np.zeros((0, 4))


class Fleet(NamedTuple):
    """The vehicles: each row ``b`` of ``truth_vp`` (B, P: fc.model.vehicle's array) a truth,
    with its actuator delay in ticks, its air (AIR_SIZE: ``sitl.batch.air``) and its sensors'
    noise seed."""

    truth_vp: np.ndarray
    delay_ticks: np.ndarray
    air: np.ndarray
    noise_seeds: np.ndarray


class Autopilot(NamedTuple):
    """What flies them, as fc.control.flight_controller.FlightController does: the law's ``tick``
    (``fc.control.contract``; a plain function numba knows, ``fc.control.law_loader.engine_tick``,
    caught when guarded)
    with ``memory_size`` floats of memory and ``gains``, designed on the nominal vehicle
    ``nominal_vp``; the mixer's saturation ``policy``; the altitude carrot's ``reach``; the
    nominal ``hover_speed`` (the controller's idea of its last command before the first tick, as
    FlightController.reset). ``guard`` (GUARD_SIZE) with ``guard[G_ON]`` and ``fallback`` (a
    memoryless law's tick and its gains): the law flies under fc's guard (``fc.control.guard``)
    without its time budget: a non-finite wrench, or the envelope left for the hold time, hands
    the vehicle to the fallback law from that tick on (it starts cold: it has no memory to keep
    warm, so it flies as fc's warm one does). ``position_gains``: fc's position loop
    (``fc.navigation.position_control.gain_array``), for a course with places."""

    tick: Callable
    memory_size: int
    gains: np.ndarray
    nominal_vp: np.ndarray
    policy: int
    reach: float
    hover_speed: float
    guard: np.ndarray | None = None
    fallback: tuple[Callable, np.ndarray] | None = None
    position_gains: np.ndarray = np.zeros(1)


class Results(NamedTuple):
    """Where a batch's figures go: ``out`` (B, 7, 4) per channel the settling time (NaN: never
    settles), the overshoot % (NaN: not judged), the IAE and the maximum error (north and east
    all NaN but for a position scenario); ``status`` (B, STATUS_SIZE) the DIVERGED_* code, when
    (s), the plant steps flown, and the guard's GUARD_* code and when it tripped (s); ``trace``
    (n, 21) or (0, 21): when it has rows, vehicle 0's plant state (13 + 4 rotor speeds) before
    each tick and the tick's command (no trajectory is kept otherwise)."""

    out: np.ndarray
    status: np.ndarray
    trace: np.ndarray


def fly_batch(autopilot: Autopilot, course: Course, fleet: Fleet, sense: np.ndarray, results: Results) -> int:
    """Fly every vehicle of ``fleet`` through ``course`` with ``autopilot``, its figures into
    ``results``; returns the vehicle-steps flown. ``sense`` (SENSE_SIZE, ``sitl.batch.sensing``):
    with ``sense[SENSE_ON]``, the autopilot flies on fc's estimator, fed every tick with the
    truth's sensors, instead of on the truth. On a course with places, fc's position loop
    (``position_step``, as fc's GUIDED flies a streamed position target) makes each tick's roll
    and pitch, at the setpoint's heading, and north and east are judged too.

    Allocates what the flight loop needs and flies it: the loop (``sitl.batch.loop.flight_loop``),
    compiled without numba's reference counting (``fc.kernels.jit.njit``), the sensing step apart
    (``sitl.batch.sensing.sensing_kernel``), and the law's tick and the fallback's apart
    (``fc.kernels.jit.pointer_kernel``); all are called through their addresses."""
    a, c, f = autopilot, course, fleet
    guarding = a.guard is not None and a.guard[G_ON] != 0.0
    sensing = sense[SENSE_ON] != 0.0
    loop = flight_loop(sensing, guarding, c.places.shape[0] > 0)
    law = pointer_kernel(a.tick, CAUGHT_TICK_SIGNATURE if guarding else ENGINE_TICK_SIGNATURE)
    fallback, fallback_gains = 0, a.gains
    if guarding:
        fallback_tick, fallback_gains = a.fallback
        fallback = pointer_kernel(fallback_tick, ENGINE_TICK_SIGNATURE)
    memory_size = max(1, a.memory_size)
    flying = (
        np.ascontiguousarray(a.gains, dtype=float),
        np.ascontiguousarray(a.nominal_vp, dtype=float),
        memory_size,
        a.policy,
        a.reach,
        a.hover_speed,
        np.zeros(GUARD_SIZE) if a.guard is None else a.guard,
        np.ascontiguousarray(fallback_gains, dtype=float),
        np.ascontiguousarray(a.position_gains, dtype=float),
    )
    flown_course = (c.setpoints, c.references, c.judge, np.ascontiguousarray(c.places, dtype=float), c.rate_hz, c.steps)
    scratch = (
        np.zeros((WORK_ROWS, max(WORK_COLS, memory_size))),
        np.empty(len(CHANNELS), dtype=np.int64),
        np.empty((1 + int(f.delay_ticks.max(initial=0)), 4)),
        np.empty(f.truth_vp.shape[1]),
        np.empty((6, 3)),  # C-contiguous rows of the sensors: gyro, accel, mag, GPS velocity, acceleration, fix
        np.zeros(max(1, sensing_scratch(sense))),
    )
    return loop(
        law,
        fallback,
        sensing_step() if sensing else 0,
        sense,
        flown_course,
        (f.truth_vp, f.delay_ticks, f.air, f.noise_seeds, c.initial_state),
        flying,
        tuple(results),
        scratch,
    )
