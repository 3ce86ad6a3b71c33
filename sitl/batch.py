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
Dryden turbulence (MIL-F-8785C, low altitude) is generated here from seeded white noise, at most
``TURBULENCE_RATE_HZ`` (every tick up to 1 kHz); the caller gives its intensities and scales
(``groundstation.campaign.draws.dryden``).
"""

from __future__ import annotations

import contextlib
import math
import warnings
from collections.abc import Callable, Iterator

import numpy as np

from fc.control.contract import ENGINE_TICK_SIGNATURE
from fc.control.envelope import carrot
from fc.control.guard import ENVELOPE_ALTITUDE, ENVELOPE_OK, ENVELOPE_RATE, ENVELOPE_TILT, envelope_violation
from fc.control.mixer import mix_into
from fc.estimation import ekf, mahony
from fc.estimation.ekf import ekf_update
from fc.estimation.mahony import estimator_update
from fc.kernels.jit import njit, pointer_cached, pointer_kernel
from fc.model.frames import quat_product, quat_to_euler_of
from fc.model.signals import STATE_SIZE
from fc.model.vehicle import P_G, P_KF, P_M, P_WIND_D, P_WIND_E, P_WIND_N
from fc.navigation import position_control
from fc.navigation.position_control import K_ACC_MAX, heading_of, position_step
from sitl.lockstep import CHATTER_S, RUNAWAY_ALTITUDE, TUMBLING_RATE
from sitl.plant import (
    EVENT_NOT_FINITE,
    EVENT_ROTOR_JUMP,
    PLANT_STATE_SIZE,
    advance_blended,
    derivative_into,
    motor_blend,
)
from sitl.sensors import FIELD_ALTITUDE_MSL_M, IMU_SIZE, imu_measure

# Divergence reasons, as sitl.lockstep.fly words them.
DIVERGED_NONE, DIVERGED_COMMAND, DIVERGED_STATE, DIVERGED_CHATTER, DIVERGED_TUMBLING, DIVERGED_RUNAWAY = range(6)
DIVERGED_REASONS = {
    DIVERGED_COMMAND: "controller produced a non-finite rotor command",
    DIVERGED_STATE: "state became non-finite (NaN or inf)",
    DIVERGED_CHATTER: (
        "rotor chatter: rotor commands jump across their range tick after tick"
        " (a sampled-data limit cycle that only the rotor limits bound)"
    ),
    DIVERGED_TUMBLING: f"tumbling: body rate above {TUMBLING_RATE:g} rad/s",
    DIVERGED_RUNAWAY: f"altitude ran away: more than {RUNAWAY_ALTITUDE:g} m from the setpoint",
}

# fc's guard (fc.control.guard) as the engine flies it: the envelope, and what tripped it
G_ON, G_TILT_MAX_DEG, G_RATE_MAX_DPS, G_ALT_ERR_M, G_HOLD_S = range(5)
GUARD_SIZE = 5
GUARD_NONE, GUARD_TILT, GUARD_RATE, GUARD_ALTITUDE = ENVELOPE_OK, ENVELOPE_TILT, ENVELOPE_RATE, ENVELOPE_ALTITUDE
GUARD_NOT_FINITE = 4
GUARD_RAISED = 5
GUARD_REASONS = {
    GUARD_NOT_FINITE: "tick returned a non-finite wrench",
    GUARD_RAISED: "raised (the engine's compiled code keeps no message: fly the law in gcs sim to read it)",
    GUARD_TILT: "left the envelope (tilt)",
    GUARD_RATE: "left the envelope (body rate)",
    GUARD_ALTITUDE: "left the envelope (altitude error)",
}
STATUS_SIZE = 5  # DIVERGED_* code, when, plant steps flown, GUARD_* code, when

CHANNELS = ("roll", "pitch", "yaw", "altitude", "attitude", "north", "east")
ATTITUDE_CHANNELS = 5
"""The channels every flight judges; a position scenario's also north and east (m, from the start)."""
METRICS = ("settling_time", "overshoot_pct", "iae", "max_error")
# per-channel judging constants, from groundstation.metrics (the same rules)
J_BAND, J_T_MOVE, J_OVERSHOOT, J_DIRECTION, J_FINAL, J_STEP = range(6)
JUDGE_SIZE = 6

# the air of one flight: mean wind (NED), the gust's direction (unit, NED) and shape, Dryden
A_MEAN_N, A_MEAN_E, A_MEAN_D, A_GUST_N, A_GUST_E, A_GUST_AMP, A_GUST_T0, A_GUST_LEN = range(8)
A_SIGMA_U, A_SIGMA_V, A_SIGMA_W, A_TAU_U, A_TAU_V, A_TAU_W, A_HEADING = range(8, 15)
AIR_SIZE = 15

# the sensors of a realistic profile (sitl.sensors), sampled every tick: which estimator (SENSE_ON:
# 0 none, the truth; SENSE_MAHONY; SENSE_EKF), the IMU figures (sitl.sensors.imu_figures, its noise
# scaled to the tick), the baro, the GPS (velocity noise, the fix's wander and its correlation, its
# delay in ticks), then the estimator's memory as it starts every flight (SENSE_MEMORY on)
SENSE_ON, SENSE_IMU = 0, 1
SENSE_MAHONY, SENSE_EKF = 1, 2
(
    SENSE_BARO_NOISE,
    SENSE_BARO_EVERY,
    SENSE_GPS_EVERY,
    SENSE_GPS_NOISE,
    SENSE_BARO_DT,
    SENSE_SETTLE_TICKS,
    SENSE_GPS_WANDER,
    SENSE_GPS_WANDER_A,
    SENSE_GPS_DELAY,
    SENSE_MEMORY_SIZE,
    SENSE_IMU_EVERY,
) = range(1 + IMU_SIZE, 12 + IMU_SIZE)
SENSE_MEMORY = 12 + IMU_SIZE
SENSE_SIZE = SENSE_MEMORY  # and the memory after it

TURBULENCE_RATE_HZ = 1000.0
"""The Dryden filters advance, on fresh white noise, at most this often (every
``round(rate / TURBULENCE_RATE_HZ)`` ticks, the air held between): their time constants are at
least 0.3 s (``groundstation.campaign.draws.dryden``), so 1 kHz resolves them a thousand times
over, and at 4 kHz the three normal draws a tick were a sixth of the engine's time."""


# the rows of the flight loop's scratch, which fly_batch allocates (the loop cannot: no reference counting)
(
    W_STATE,
    W_LAST,
    W_MEMORY,
    W_TURB,
    W_NOISE,
    W_WIND,
    W_SETPOINT,
    W_COMMAND,
    W_WRENCH,
    W_APPLIED,
    W_ABS_E,
    W_PREV_ABS,
    W_OVER,
    W_IAE,
    W_MAX_E,
    W_X_EST,
    W_D,
    W_SENSOR_NOISE,
    W_POSITION,
) = range(19)
WORK_ROWS = W_POSITION + 1
WORK_COLS = max(PLANT_STATE_SIZE, mahony.ESTIMATOR_SIZE, 13, position_control.STATE_SIZE)


@njit
def _dryden_gains(air: np.ndarray, dt: float) -> tuple:
    """The turbulence filters' constant factors of one flight (``_dryden_step``), once a flight
    instead of every tick: sigma_u sqrt(2 tau_u), sigma_v sqrt(tau_v), sigma_w sqrt(tau_w),
    sqrt(3) tau_v, sqrt(3) tau_w and the white noise's 1/sqrt(dt)."""
    tu, tv, tw = air[A_TAU_U], air[A_TAU_V], air[A_TAU_W]
    return (
        air[A_SIGMA_U] * math.sqrt(2.0 * tu),
        air[A_SIGMA_V] * math.sqrt(tv),
        air[A_SIGMA_W] * math.sqrt(tw),
        math.sqrt(3.0) * tv,
        math.sqrt(3.0) * tw,
        1.0 / math.sqrt(dt),
    )


@njit
def _dryden_step(s: np.ndarray, air: np.ndarray, gains: tuple, noise: np.ndarray, dt: float) -> None:
    """Advance the turbulence filters one tick (state ``s``: u, v1, v2, w1, w2), driven by white
    noise of unit spectral density (``noise`` ~ N(0, 1), scaled by 1/sqrt(dt)); ``gains`` from
    ``_dryden_gains``.

    MIL-F-8785C forms: u is first order, sigma_u sqrt(2 tau_u) / (1 + tau_u s); v and w are
    sigma sqrt(tau) (1 + sqrt(3) tau s) / (1 + tau s)^2, with tau = L / V."""
    gain_u, gain_v, gain_w, lead_v, lead_w, scale = gains
    tu, tv, tw = air[A_TAU_U], air[A_TAU_V], air[A_TAU_W]
    s[0] += dt * (-s[0] + gain_u * noise[0] * scale) / tu
    for j, tau, gain, lead, n in ((1, tv, gain_v, lead_v, noise[1]), (3, tw, gain_w, lead_w, noise[2])):
        # (1 + tau s) a = sigma sqrt(tau) n, then (1 + tau s) y = a + sqrt(3) tau da
        da = (-s[j] + gain * n * scale) / tau
        dy = (-s[j + 1] + s[j] + lead * da) / tau
        s[j] += dt * da
        s[j + 1] += dt * dy


@njit
def _wind(air: np.ndarray, turb: np.ndarray, t: float, c: float, s: float, out: np.ndarray) -> None:
    """The air's velocity (NED) at time ``t``: mean + turbulence (along/across the mean wind,
    whose heading has cosine ``c`` and sine ``s``, and vertical) + the 1-cos gust."""
    u, v, w = turb[0], turb[2], turb[4]
    out[0] = air[A_MEAN_N] + c * u - s * v
    out[1] = air[A_MEAN_E] + s * u + c * v
    out[2] = air[A_MEAN_D] + w
    t0, length = air[A_GUST_T0], air[A_GUST_LEN]
    if air[A_GUST_AMP] != 0.0 and t0 <= t <= t0 + length:
        g = 0.5 * air[A_GUST_AMP] * (1.0 - math.cos(2.0 * math.pi * (t - t0) / length))
        out[0] += g * air[A_GUST_N]
        out[1] += g * air[A_GUST_E]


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
    it), the baro's and the GPS's only on their own frames. A normal draw costs 40 ns here: 13 of
    them a tick were 520 of the 790 ns a tick of sensing cost at 2 kHz, and held they are 1.2.

    Compiled once and called, not inlined into the flight loop: the loop then compiled in 14 s
    instead of 20 s on this VM, and the call costs nothing measurable (2.69 M vehicle-steps/s at
    250 Hz against 2.65 M inlined)."""
    x = state[:STATE_SIZE]
    derivative_into(x, state[STATE_SIZE:], vp, d_work)
    for i in range(3):
        sensed[4, i] = d_work[3 + i]
    if frame % int(sense[SENSE_IMU_EVERY]) == 0:
        for i in range(9):
            noise[i] = np.random.standard_normal()
    imu_measure(x, sensed[4], vp[P_G], sense[SENSE_IMU : SENSE_IMU + IMU_SIZE], noise, sensed[0], sensed[1], sensed[2])
    has_baro = frame % int(sense[SENSE_BARO_EVERY]) == 0
    if has_baro:
        noise[9] = np.random.standard_normal()
    baro = FIELD_ALTITUDE_MSL_M - x[2] + sense[SENSE_BARO_NOISE] * noise[9]
    every = int(sense[SENSE_GPS_EVERY])
    has_gps = every > 0 and frame % every == 0
    if has_gps:
        for i in range(3):
            noise[10 + i] = np.random.standard_normal()
    # the fix of the truth SENSE_GPS_DELAY ticks ago: the ring's slot of this frame holds it
    size = int(sense[SENSE_MEMORY_SIZE])
    delay = int(sense[SENSE_GPS_DELAY])
    ring = size
    wander = size + 6 * max(delay, 1)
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
            estimate[wander + i] = (
                a * estimate[wander + i] + math.sqrt(1.0 - a * a) * sigma * np.random.standard_normal()
            )
    if kind == SENSE_EKF:
        ekf_update(estimate, sensed[0], sensed[1], sensed[2], baro, has_baro, sensed[5], sensed[3], has_gps, dt)
    else:
        estimator_update(
            estimate, sensed[0], sensed[1], sensed[2], baro, has_baro, sensed[3], has_gps, dt, sense[SENSE_BARO_DT],
            g_nominal,
        )  # fmt: skip


@njit
def _start_sensing(state: np.ndarray, sense: np.ndarray, estimate: np.ndarray, kind: int) -> None:
    """The estimator's memory as ``sense`` gives it, the GPS ring full of the start (at rest: the
    truth's position and velocity), the fix's wander drawn stationary."""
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
    for i in range(3):
        sigma = sense[SENSE_GPS_WANDER] * (1.5 if i == 2 else 1.0)
        estimate[wander + i] = sigma * np.random.standard_normal() if sigma > 0.0 else 0.0


@njit
def _estimated_state(estimate: np.ndarray, kind: int, x_est: np.ndarray) -> None:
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


def sensing_compiled() -> bool:
    """Whether numba's cache holds the sensing step (``fc.kernels.jit.pointer_cached``)."""
    return pointer_cached(_sense)


def sensing_scratch(sense: np.ndarray) -> int:
    """Floats of a flight's estimator scratch: its memory, the GPS ring, the fix's wander."""
    if sense[SENSE_ON] == 0.0:
        return 0
    return int(sense[SENSE_MEMORY_SIZE]) + 6 * max(int(sense[SENSE_GPS_DELAY]), 1) + 3


def fly_batch(
    tick: Callable,
    memory_size: int,
    gains: np.ndarray,
    nominal_vp: np.ndarray,
    truth_vp: np.ndarray,
    delay_ticks: np.ndarray,
    air: np.ndarray,
    noise_seeds: np.ndarray,
    initial_state: np.ndarray,
    setpoints: np.ndarray,
    references: np.ndarray,
    judge: np.ndarray,
    rate_hz: float,
    steps: int,
    policy: int,
    reach: float,
    hover_speed: float,
    sense: np.ndarray,
    out: np.ndarray,
    status: np.ndarray,
    trace: np.ndarray,
    guard: np.ndarray | None = None,
    fallback: tuple[Callable, np.ndarray] | None = None,
    position: tuple[np.ndarray, np.ndarray] | None = None,
) -> int:
    """Fly every vehicle ``b`` of ``truth_vp`` (B, P) through ``setpoints`` (n, 13) with the
    control law whose tick is ``tick`` (``fc.control.contract``; a plain function numba knows,
    ``fc.control.law_loader.engine_tick``), ``memory_size`` floats of memory and ``gains``;
    returns the vehicle-steps flown.

    ``references`` (7, n): each channel's reference (deg, m; attitude 0). ``judge`` (7, JUDGE_SIZE):
    each channel's band, time the reference first moves, whether overshoot is judged, its
    direction, final value and the step it is judged against. ``out`` (B, 7, 4) receives per channel the settling time
    (NaN: never settles), the overshoot % (NaN: not judged), the IAE and the maximum error (north
    and east all NaN but for a position scenario);
    ``status`` (B, STATUS_SIZE) the DIVERGED_* code, when (s), the plant steps flown, and the guard's
    GUARD_* code and when it tripped (s). ``hover_speed``: the nominal vehicle's,
    the controller's idea of its last command before the first tick (as FlightController.reset).
    ``trace`` (n, 21) or (0, 21): when it has rows, vehicle 0's plant state (13 + 4 rotor speeds)
    before each tick and the tick's command; no trajectory is kept otherwise. ``sense``
    (SENSE_SIZE): with ``sense[SENSE_ON]``, the controller flies on fc's estimator, fed every tick
    with the truth's sensors (``_sense``), instead of on the truth. ``position`` (a position
    scenario's ``places`` (n, 4): north, east and their rates, ``Scenario.position_references``; and
    the loop's ``position_control.gain_array``): fc's position loop (``position_step``, as fc's
    GUIDED flies a streamed position target) makes each tick's roll and pitch, at the setpoint's
    heading, and north and east are judged too. ``guard`` (GUARD_SIZE) with
    ``guard[G_ON]`` and ``fallback`` (a memoryless law's tick and its gains): the law flies under fc's
    guard (``fc.control.guard``) without its time budget: a non-finite wrench, or the envelope left
    for the hold time, hands the vehicle to the fallback law from that tick on. The fallback starts
    cold (it has no memory to keep warm), so it flies as fc's warm one does.

    Allocates what the flight loop needs and flies it: the loop (``flight_loop``), compiled
    without numba's reference counting (``fc.kernels.jit.njit``), the sensing loop too (fc's
    estimator allocates nothing), and the law's tick apart (``fc.kernels.jit.pointer_kernel``)."""
    guarding = guard is not None and guard[G_ON] != 0.0
    fallback_tick, fallback_gains = fallback if guarding and fallback is not None else (tick, gains)
    places, position_gains = position if position is not None else (np.zeros((0, 4)), np.zeros(1))
    sensing = sense[SENSE_ON] != 0.0
    loop = flight_loop(tick, sensing, fallback_tick if guarding else None, places.shape[0] > 0)
    law = 0 if guarding else pointer_kernel(tick, ENGINE_TICK_SIGNATURE)  # a guarded loop has its ticks in it
    sense_step = (_STAND_IN[-1] if _STAND_IN else sensing_kernel()) if sensing else 0
    memory_size = max(1, memory_size)
    with warnings.catch_warnings():
        if guarding:
            # numba's SSA check is pedantic about the fallback's tick inlined into a branch of the
            # loop ("variable ... is not in scope"); the code is right (tests/test_user_controller)
            warnings.filterwarnings("ignore", message=r".*variable .* is not in scope")  # after its ANSI bold
        return loop(
            law,
            sense_step,
            np.ascontiguousarray(gains, dtype=float),
            np.ascontiguousarray(nominal_vp, dtype=float),
            truth_vp,
            delay_ticks,
            air,
            noise_seeds,
            initial_state,
            setpoints,
            references,
            judge,
            rate_hz,
            steps,
            policy,
            reach,
            hover_speed,
            sense,
            out,
            status,
            trace,
            np.zeros(GUARD_SIZE) if guard is None else guard,
            np.ascontiguousarray(fallback_gains, dtype=float),
            np.ascontiguousarray(places, dtype=float),
            np.ascontiguousarray(position_gains, dtype=float),
            memory_size,
            np.zeros((WORK_ROWS, max(WORK_COLS, memory_size))),
            np.empty(len(CHANNELS), dtype=np.int64),
            np.empty((1 + int(delay_ticks.max(initial=0)), 4)),
            np.empty(truth_vp.shape[1]),
            np.empty((6, 3)),  # C-contiguous rows of the sensors: gyro, accel, mag, GPS velocity, acceleration, fix
            np.zeros(max(1, sensing_scratch(sense))),
        )


_LOOPS: dict[tuple[Callable | None, bool, Callable | None, bool], Callable] = {}


def flight_loop(tick: Callable, sensing: bool, fallback: Callable | None = None, positioning: bool = False) -> Callable:
    """fly_batch's flight loop, with fc's estimator in it (``sensing``: the one ``sense[SENSE_ON]``
    names, SENSE_MAHONY or SENSE_EKF) or on the truth, guarded by the law of ``fallback`` or not,
    with fc's position loop over the law (a position scenario) or not; made once a process for each.

    An unguarded loop is the same kernel for every law: it takes the law's tick as its first
    argument, compiled alone (``fc.kernels.jit.pointer_kernel``), and calls it through its address.
    A guarded loop has ``tick`` and ``fallback`` in it (its first argument unused): numba catches
    what a called tick raises only when the call is compiled into the ``try``, so the guard sees a
    raise as a trip; such a loop is compiled for each user's law (campaigns guard only those).
    ``sensing``, ``fallback`` and ``positioning`` are constants of the compiled kernel: numba
    prunes the estimator's branches from the ideal loop, the guard's from an unguarded one and the
    position loop's from an attitude scenario's. numba's on-disk cache keys the loop by them (a
    tick by its module and name: ``fc.control.law_loader`` names a file's module by its text's hash).

    The plant's, the air's and the sensors' helpers (sitl.plant, this module) are compiled once
    and called, not inlined by numba into the loop (LLVM still inlines them when it links the
    loop): the sensing loop compiled in 20 s with them inlined and in 13.5 s without, and flies as
    fast. With the law's tick out of it too, a law after the first compiles in about 1 s, not
    10-14 s (docs/benchmarks.md, "A campaign's first run")."""
    key = (tick if fallback is not None else None, bool(sensing), fallback, bool(positioning))
    if key not in _LOOPS:
        _LOOPS[key] = _flight_loop(*key)
    return _LOOPS[key]


def _flight_loop(tick: Callable | None, sensing: bool, fallback: Callable | None, positioning: bool) -> Callable:
    guarding = fallback is not None
    judged = len(CHANNELS) if positioning else ATTITUDE_CHANNELS
    fallback_tick = fallback if guarding else tick

    @njit(refcounted=False)
    def fly_vehicles(
        law: Callable | int,
        sense_step: Callable | int,
        gains: np.ndarray,
        nominal_vp: np.ndarray,
        truth_vp: np.ndarray,
        delay_ticks: np.ndarray,
        air: np.ndarray,
        noise_seeds: np.ndarray,
        initial_state: np.ndarray,
        setpoints: np.ndarray,
        references: np.ndarray,
        judge: np.ndarray,
        rate_hz: float,
        steps: int,
        policy: int,
        reach: float,
        hover_speed: float,
        sense: np.ndarray,
        out: np.ndarray,
        status: np.ndarray,
        trace: np.ndarray,
        guard: np.ndarray,
        fallback_gains: np.ndarray,
        places: np.ndarray,
        position_gains: np.ndarray,
        memory_size: int,
        work: np.ndarray,
        last_out: np.ndarray,
        queue: np.ndarray,
        vp: np.ndarray,
        sensed: np.ndarray,
        estimate: np.ndarray,
    ) -> int:
        """The vehicles of ``fly_batch``, in its scratch: ``work`` (WORK_ROWS, WORK_COLS), ``last_out``
        (7, int), ``queue`` (the longest delay + 1, 4), ``vp`` (P,), ``sensed`` (6, 3: gyro,
        accel, mag, GPS velocity, the truth's acceleration, the GPS fix) and ``estimate`` (the
        estimator's scratch, ``sensing_scratch``)."""
        n = setpoints.shape[0]
        n_vehicles = truth_vp.shape[0]
        estimator = int(sense[SENSE_ON])  # read, not a constant: one loop for both estimators
        dt = 1.0 / rate_hz
        plant_dt = dt / steps
        chatter_limit = max(1.0, CHATTER_S * rate_hz)
        turbulence_every = max(1, round(rate_hz / TURBULENCE_RATE_HZ))
        turbulence_dt = turbulence_every * dt
        flown = 0
        state, last, memory, turb = (
            work[W_STATE, :PLANT_STATE_SIZE],
            work[W_LAST, :4],
            work[W_MEMORY, :memory_size],
            work[W_TURB, :5],
        )
        noise, wind, sp = work[W_NOISE, :3], work[W_WIND, :3], work[W_SETPOINT, :13]
        wrench, applied, command = work[W_WRENCH, :4], work[W_APPLIED, :4], work[W_COMMAND, :4]
        judged_all = len(CHANNELS)
        abs_e, prev_abs = work[W_ABS_E, :judged_all], work[W_PREV_ABS, :judged_all]
        over, iae, max_e = work[W_OVER, :judged_all], work[W_IAE, :judged_all], work[W_MAX_E, :judged_all]
        x_est, d_work = work[W_X_EST, :STATE_SIZE], work[W_D, :STATE_SIZE]
        sensor_noise = work[W_SENSOR_NOISE, :13]
        loop_state = work[W_POSITION, : position_control.STATE_SIZE]
        for b in range(n_vehicles):
            for i in range(vp.shape[0]):
                vp[i] = truth_vp[b, i]
            a = air[b]
            delay = delay_ticks[b]
            blend = motor_blend(vp, plant_dt)
            for i in range(delay + 1):
                for j in range(4):
                    queue[i, j] = hover_speed
            for i in range(STATE_SIZE):
                state[i] = initial_state[i]
            w_hover = math.sqrt(vp[P_M] * vp[P_G] / (4.0 * vp[P_KF]))  # hovering, in its truth
            for i in range(STATE_SIZE, PLANT_STATE_SIZE):
                state[i] = w_hover
            for i in range(4):
                last[i] = hover_speed
            for i in range(memory_size):
                memory[i] = 0.0
            for i in range(5):
                turb[i] = 0.0
            for i in range(len(CHANNELS)):
                prev_abs[i] = 0.0
            for i in range(position_control.STATE_SIZE):
                loop_state[i] = 0.0
            np.random.seed(noise_seeds[b])
            heading_c, heading_s = math.cos(a[A_HEADING]), math.sin(a[A_HEADING])
            dryden = _dryden_gains(a, turbulence_dt)
            frame = 0
            slot = 0
            turbulence_tick = 0
            if sensing:  # fc's estimator has had SETTLE_TICKS of the hover before the flight starts
                _start_sensing(state, sense, estimate, estimator)
                for _ in range(int(sense[SENSE_SETTLE_TICKS])):
                    sense_step(
                        state, vp, nominal_vp[P_G], sense, frame, dt, estimate, sensed, sensor_noise, d_work, estimator
                    )
                    frame += 1
            # metrics, channel by channel: last sample outside the band, overshoot, IAE, max |e|
            for i in range(judged_all):
                last_out[i] = -1
                over[i] = -np.inf
                iae[i] = 0.0
                max_e[i] = 0.0
            yaw_prev = 0.0
            yaw_offset = 0.0
            chatter = 0.0
            guard_code = GUARD_NONE
            guard_at = np.nan
            outside_s = 0.0
            code = DIVERGED_NONE
            at = np.nan
            m = n
            for k in range(n):
                t = k * dt
                # the truth: the plant state, whose first STATE_SIZE entries are the fc.model.signals
                # state (no view of it: a view costs two reference-count calls a tick)
                x = state
                xc = x  # what the controller flies on: the truth, or fc's estimate of it
                if sensing:
                    sense_step(
                        state, vp, nominal_vp[P_G], sense, frame, dt, estimate, sensed, sensor_noise, d_work, estimator
                    )
                    frame += 1
                    _estimated_state(estimate, estimator, x_est)
                    xc = x_est
                # the response, as groundstation.metrics.response_channels reads a trace
                roll, pitch, yaw = quat_to_euler_of(x[6], x[7], x[8], x[9])
                if k > 0:
                    d = yaw - yaw_prev  # np.unwrap, one sample at a time
                    if abs(d) >= math.pi:
                        dd = ((d + math.pi) % (2.0 * math.pi)) - math.pi
                        if dd == -math.pi and d > 0:
                            dd = math.pi
                        yaw_offset += dd - d
                yaw_prev = yaw
                c = sp  # scratch for the setpoint of this tick
                for i in range(13):
                    c[i] = setpoints[k, i]
                if positioning:  # fc's GUIDED on a streamed position target: the loop's tilt, the target's heading
                    hc, hs = heading_of(xc[6], xc[7], xc[8], xc[9])
                    tilt = position_step(
                        loop_state, position_gains, xc[0], xc[1], xc[3], xc[4], hc, hs, 1.0, places[k, 0],
                        places[k, 1], places[k, 2], places[k, 3], 0.0, 0.0, math.inf, position_gains[K_ACC_MAX], dt,
                    )  # fmt: skip
                    # the setpoint's quaternion is its heading alone (a position scenario gives no roll or pitch)
                    c[0], c[1], c[2], c[3] = quat_product(c[0], c[1], c[2], c[3], tilt[0], tilt[1], tilt[2], tilt[3])
                dot = abs(x[6] * c[0] + x[7] * c[1] + x[8] * c[2] + x[9] * c[3])
                response = (
                    math.degrees(roll),
                    math.degrees(pitch),
                    math.degrees(yaw + yaw_offset),
                    -x[2],
                    math.degrees(2.0 * math.acos(min(max(dot, 0.0), 1.0))),
                    x[0],
                    x[1],
                )
                for ch in range(judged):
                    e = response[ch] - references[ch, k]
                    if ch < 3 and not -180.0 <= e < 180.0:  # wrapped as metrics.wrap_angle does
                        e = math.degrees(((math.radians(e) + math.pi) % (2.0 * math.pi)) - math.pi)
                    ae = abs(e)
                    abs_e[ch] = ae
                    if ae > judge[ch, J_BAND]:
                        last_out[ch] = k
                    if judge[ch, J_OVERSHOOT] != 0.0:
                        past = judge[ch, J_DIRECTION] * (response[ch] - judge[ch, J_FINAL])
                        if past > over[ch]:
                            over[ch] = past
                    if k > 0:
                        iae[ch] += 0.5 * (prev_abs[ch] + ae) * dt
                    if ae > max_e[ch]:
                        max_e[ch] = ae
                    prev_abs[ch] = ae
                # the tick: fc.control.flight_controller.FlightController.tick
                target = carrot(c[10], -xc[2], reach)
                if target != c[10]:
                    c[10] = target
                    c[11] = 0.0
                    c[12] = 0.0
                if guarding:  # a constant: numba prunes the branch not taken
                    if guard_code == GUARD_NONE:  # fc.control.guard.GuardedController.update
                        limits = guard[G_TILT_MAX_DEG], guard[G_RATE_MAX_DPS], guard[G_ALT_ERR_M]
                        outside = envelope_violation(xc, c, limits[0], limits[1], limits[2])[0]
                        outside_s = outside_s + dt if outside != GUARD_NONE else 0.0
                        if outside != GUARD_NONE and outside_s >= guard[G_HOLD_S] - 1e-12:
                            guard_code, guard_at = outside, t + dt  # in ticks flown, as the guard's clock
                        else:
                            raised = False
                            try:  # a call (engine_tick(law, called=True)): numba catches what it raises
                                tick(xc, c, last, gains, memory, dt, nominal_vp, wrench)
                            except Exception:  # numba binds no exception object: the code says what happened
                                raised = True
                            if raised:
                                guard_code, guard_at = GUARD_RAISED, t + dt
                            elif not math.isfinite(wrench[0] + wrench[1] + wrench[2] + wrench[3]):
                                guard_code, guard_at = GUARD_NOT_FINITE, t + dt
                        if guard_code != GUARD_NONE:
                            fallback_tick(xc, c, last, fallback_gains, memory, dt, nominal_vp, wrench)
                    else:
                        fallback_tick(xc, c, last, fallback_gains, memory, dt, nominal_vp, wrench)
                else:  # the law through its address
                    law(xc, c, last, gains, memory, dt, nominal_vp, wrench)
                mix_into(wrench, nominal_vp, policy, command)
                for i in range(4):
                    last[i] = command[i]
                if b == 0 and trace.shape[0] > k:
                    for i in range(PLANT_STATE_SIZE):
                        trace[k, i] = state[i]
                    for i in range(4):
                        trace[k, PLANT_STATE_SIZE + i] = command[i]
                if not math.isfinite(command[0] + command[1] + command[2] + command[3]):
                    code, at, m = DIVERGED_COMMAND, t, k + 1
                    break
                # the actuator delay: the rotors get the command of ``delay`` ticks ago
                for i in range(4):
                    queue[slot, i] = command[i]
                slot = slot + 1 if slot < delay else 0
                if delay > 0:
                    for i in range(4):
                        applied[i] = queue[slot, i]
                else:
                    for i in range(4):
                        applied[i] = command[i]
                # the air over this tick
                if a[A_SIGMA_U] > 0.0 and turbulence_tick == 0:
                    noise[0] = np.random.standard_normal()
                    noise[1] = np.random.standard_normal()
                    noise[2] = np.random.standard_normal()
                    _dryden_step(turb, a, dryden, noise, turbulence_dt)
                turbulence_tick = turbulence_tick + 1 if turbulence_tick + 1 < turbulence_every else 0
                _wind(a, turb, t, heading_c, heading_s, wind)
                vp[P_WIND_N] = wind[0]
                vp[P_WIND_E] = wind[1]
                vp[P_WIND_D] = wind[2]
                event = advance_blended(state, applied, vp, plant_dt, steps, False, blend)
                flown += steps
                if event & EVENT_NOT_FINITE:
                    code, at, m = DIVERGED_STATE, t + dt, k + 1
                    break
                if event & EVENT_ROTOR_JUMP:
                    chatter += 1.0
                    if chatter >= chatter_limit:
                        code, at, m = DIVERGED_CHATTER, t + dt, k + 1
                        break
                elif chatter > 0.0:
                    chatter = max(0.0, chatter - 0.25)
                if abs(state[10]) > TUMBLING_RATE or abs(state[11]) > TUMBLING_RATE or abs(state[12]) > TUMBLING_RATE:
                    code, at, m = DIVERGED_TUMBLING, t + dt, k + 1
                    break
                if abs(-state[2] - setpoints[k, 10]) > RUNAWAY_ALTITUDE:
                    code, at, m = DIVERGED_RUNAWAY, t + dt, k + 1
                    break
            status[b, 0] = code
            status[b, 1] = at
            status[b, 2] = m * steps
            status[b, 3] = guard_code
            status[b, 4] = guard_at
            for ch in range(judged, judged_all):
                for j in range(len(METRICS)):
                    out[b, ch, j] = np.nan
            for ch in range(judged):
                if last_out[ch] < 0:
                    settling = 0.0
                elif last_out[ch] == m - 1:
                    settling = np.nan
                else:
                    settling = max(0.0, (last_out[ch] + 1) * dt - judge[ch, J_T_MOVE])
                out[b, ch, 0] = settling
                out[b, ch, 1] = max(0.0, over[ch]) / judge[ch, J_STEP] * 100.0 if judge[ch, J_OVERSHOOT] else np.nan
                out[b, ch, 2] = iae[ch]
                out[b, ch, 3] = max_e[ch]
        return flown

    return fly_vehicles
