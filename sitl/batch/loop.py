"""The batched engine's flight loop: every vehicle of a batch through the scenario, tick by tick
(sensing, the law, the mixer, the actuator delay, the air, the plant), judged as it flies."""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from fc.control.envelope import carrot
from fc.control.guard import envelope_violation
from fc.control.mixer import mix_into
from fc.kernels.jit import njit
from fc.model.frames import quat_product, quat_to_euler_of
from fc.model.signals import STATE_SIZE
from fc.model.vehicle import P_G, P_KF, P_M, P_WIND_D, P_WIND_E, P_WIND_N
from fc.navigation import position_control
from fc.navigation.position_control import GIVEN_POSITION, GIVEN_VELOCITY, K_ACC_MAX, heading_of, position_step
from sitl.batch.air import TURBULENCE_RATE_HZ, dryden_gains, dryden_step, wind_at
from sitl.batch.layout import (
    A_HEADING,
    A_SIGMA_U,
    ATTITUDE_CHANNELS,
    CHANNELS,
    DIVERGED_CHATTER,
    DIVERGED_COMMAND,
    DIVERGED_NONE,
    DIVERGED_RUNAWAY,
    DIVERGED_STATE,
    DIVERGED_TUMBLING,
    G_ALT_ERR_M,
    G_HOLD_S,
    G_RATE_MAX_DPS,
    G_TILT_MAX_DEG,
    GUARD_NONE,
    GUARD_NOT_FINITE,
    GUARD_RAISED,
    J_BAND,
    J_DIRECTION,
    J_FINAL,
    J_OVERSHOOT,
    J_STEP,
    J_T_MOVE,
    SENSE_ON,
    SENSE_SETTLE_TICKS,
    W_ABS_E,
    W_APPLIED,
    W_COMMAND,
    W_D,
    W_IAE,
    W_LAST,
    W_MAX_E,
    W_MEMORY,
    W_NOISE,
    W_OVER,
    W_POSITION,
    W_PREV_ABS,
    W_SENSOR_NOISE,
    W_SETPOINT,
    W_STATE,
    W_TURB,
    W_WIND,
    W_WRENCH,
    W_X_EST,
)
from sitl.batch.sensing import estimated_state, start_sensing
from sitl.lockstep import CHATTER_S, RUNAWAY_ALTITUDE, TUMBLING_RATE
from sitl.plant import (
    EVENT_NOT_FINITE,
    EVENT_ROTOR_JUMP,
    PLANT_STATE_SIZE,
    advance_blended,
    motor_blend,
)

_LOOPS: dict[tuple[bool, bool, bool], Callable] = {}


def flight_loop(sensing: bool, guarding: bool = False, positioning: bool = False) -> Callable:
    """fly_batch's flight loop, with fc's estimator in it (``sensing``: the one ``sense[SENSE_ON]``
    names, SENSE_MAHONY or SENSE_EKF) or on the truth, the law under fc's guard or not, with fc's
    position loop over the law (a position scenario) or not; made once a process for each.

    A loop is the same kernel for every law: it takes the law's tick as its first argument,
    compiled alone (``fc.kernels.jit.pointer_kernel``), and calls it through its address. A guarded
    loop takes the tick caught (``fc.control.law_loader.engine_tick(law, caught=True)``: it says
    whether the tick raised, which the guard counts as a trip) and the fallback law's tick, both by
    their addresses; so a user's law, which campaigns guard, compiles in about a second, as a
    built-in law does, not the 10-30 s of a loop of its own. ``sensing``, ``guarding`` and
    ``positioning`` are constants of the compiled kernel: numba prunes the estimator's branches
    from the ideal loop, the guard's from an unguarded one and the position loop's from an
    attitude scenario's.

    The plant's, the air's and the sensors' helpers (sitl.plant, this package) are compiled once
    and called, not inlined by numba into the loop (LLVM still inlines them when it links the
    loop): the sensing loop compiled in 20 s with them inlined and in 13.5 s without, and flies as
    fast. With the law's tick out of it too, a law after the first compiles in about 1 s, not
    10-14 s (docs/benchmarks.md, "A campaign's first run")."""
    key = (bool(sensing), bool(guarding), bool(positioning))
    if key not in _LOOPS:
        _LOOPS[key] = _flight_loop(*key)
    return _LOOPS[key]


@njit
def _start_vehicle(
    state: np.ndarray,
    initial_state: np.ndarray,
    vp: np.ndarray,
    hover_speed: float,
    queue: np.ndarray,
    delay: int,
    last: np.ndarray,
    memory: np.ndarray,
    turb: np.ndarray,
    loop_state: np.ndarray,
) -> None:
    """A vehicle at the course's start: hovering in its truth (rotor speeds), the actuator queue
    and the law's last command at the nominal hover speed (as FlightController.reset), the law's
    memory, the turbulence and the position loop at rest."""
    for i in range(delay + 1):
        for j in range(4):
            queue[i, j] = hover_speed
    for i in range(STATE_SIZE):
        state[i] = initial_state[i]
    w_hover = math.sqrt(vp[P_M] * vp[P_G] / (4.0 * vp[P_KF]))
    for i in range(STATE_SIZE, PLANT_STATE_SIZE):
        state[i] = w_hover
    for i in range(4):
        last[i] = hover_speed
    for i in range(memory.shape[0]):
        memory[i] = 0.0
    for i in range(turb.shape[0]):
        turb[i] = 0.0
    for i in range(loop_state.shape[0]):
        loop_state[i] = 0.0


@njit
def _start_judging(
    last_out: np.ndarray, over: np.ndarray, iae: np.ndarray, max_e: np.ndarray, prev_abs: np.ndarray
) -> None:
    """No sample yet outside a band, no overshoot, no error."""
    for i in range(last_out.shape[0]):
        last_out[i] = -1
        over[i] = -np.inf
        iae[i] = 0.0
        max_e[i] = 0.0
        prev_abs[i] = 0.0


@njit(inline=True)  # every tick: a call cost the ideal loop 10 % of its speed
def _judge_tick(
    response: tuple,
    k: int,
    dt: float,
    references: np.ndarray,
    judge: np.ndarray,
    judged: int,
    last_out: np.ndarray,
    abs_e: np.ndarray,
    prev_abs: np.ndarray,
    over: np.ndarray,
    iae: np.ndarray,
    max_e: np.ndarray,
) -> None:
    """Tick ``k``'s sample of the first ``judged`` channels, as groundstation.metrics.channel_metrics
    reads a trace: the last tick outside the band, the overshoot past the final value, the IAE
    (trapezoidal) and the largest error; angles' errors wrapped as metrics.wrap_angle does."""
    for ch in range(judged):
        e = response[ch] - references[ch, k]
        if ch < 3 and not -180.0 <= e < 180.0:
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


@njit
def _write_metrics(
    out: np.ndarray,
    b: int,
    judged: int,
    ticks: int,
    dt: float,
    judge: np.ndarray,
    last_out: np.ndarray,
    over: np.ndarray,
    iae: np.ndarray,
    max_e: np.ndarray,
) -> None:
    """Vehicle ``b``'s metrics after ``ticks`` ticks: the settling time (NaN if its last tick was
    outside the band), the overshoot % of the step (NaN when not judged), the IAE and the largest
    error; the channels past ``judged`` (north and east of an attitude course) all NaN."""
    for ch in range(judged, out.shape[1]):
        for j in range(out.shape[2]):
            out[b, ch, j] = np.nan
    for ch in range(judged):
        if last_out[ch] < 0:
            settling = 0.0
        elif last_out[ch] == ticks - 1:
            settling = np.nan
        else:
            settling = max(0.0, (last_out[ch] + 1) * dt - judge[ch, J_T_MOVE])
        out[b, ch, 0] = settling
        out[b, ch, 1] = max(0.0, over[ch]) / judge[ch, J_STEP] * 100.0 if judge[ch, J_OVERSHOOT] else np.nan
        out[b, ch, 2] = iae[ch]
        out[b, ch, 3] = max_e[ch]


@njit(inline=True)
def _delayed(queue: np.ndarray, slot: int, delay: int, command: np.ndarray, applied: np.ndarray) -> int:
    """The actuator delay: ``command`` queued, ``applied`` the command of ``delay`` ticks ago;
    returns the queue's next slot."""
    for i in range(4):
        queue[slot, i] = command[i]
    slot = slot + 1 if slot < delay else 0
    if delay > 0:
        for i in range(4):
            applied[i] = queue[slot, i]
    else:
        for i in range(4):
            applied[i] = command[i]
    return slot


def _flight_loop(sensing: bool, guarding: bool, positioning: bool) -> Callable:
    judged = len(CHANNELS) if positioning else ATTITUDE_CHANNELS

    @njit(refcounted=False)
    def fly_vehicles(
        law: Callable,
        fallback: Callable | int,
        sense_step: Callable | int,
        sense: np.ndarray,
        course: tuple,
        fleet: tuple,
        flying: tuple,
        results: tuple,
        scratch: tuple,
    ) -> int:
        """``sitl.batch.fly_batch``'s vehicles, its parts as tuples: ``course`` (setpoints,
        references, judge, places, rate_hz, steps), ``fleet`` (truth_vp, delay_ticks, air,
        noise_seeds, initial_state), ``flying`` (the autopilot: gains, nominal_vp, memory_size,
        policy, reach, hover_speed, guard, fallback_gains, position_gains), ``results`` (out,
        status, trace) and the loop's ``scratch``: ``work`` (WORK_ROWS, WORK_COLS), ``last_out``
        (7, int), ``queue`` (the longest delay + 1, 4), ``vp`` (P,), ``sensed`` (6, 3: gyro,
        accel, mag, GPS velocity, the truth's acceleration, the GPS fix) and ``estimate`` (the
        estimator's scratch, ``sensing_scratch``)."""
        setpoints, references, judge, places, rate_hz, steps = course
        truth_vp, delay_ticks, air, noise_seeds, initial_state = fleet
        gains, nominal_vp, memory_size, policy, reach, hover_speed, guard, fallback_gains, position_gains = flying
        out, status, trace = results
        work, last_out, queue, vp, sensed, estimate = scratch
        n = setpoints.shape[0]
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
        for b in range(truth_vp.shape[0]):
            for i in range(vp.shape[0]):
                vp[i] = truth_vp[b, i]
            a = air[b]
            delay = delay_ticks[b]
            blend = motor_blend(vp, plant_dt)
            _start_vehicle(state, initial_state, vp, hover_speed, queue, delay, last, memory, turb, loop_state)
            np.random.seed(noise_seeds[b])
            heading_c, heading_s = math.cos(a[A_HEADING]), math.sin(a[A_HEADING])
            dryden = dryden_gains(a, turbulence_dt)
            frame = 0
            slot = 0
            turbulence_tick = 0
            if sensing:  # fc's estimator has had SETTLE_TICKS of the hover before the flight starts
                start_sensing(state, sense, estimate, estimator, noise_seeds[b])
                for _ in range(int(sense[SENSE_SETTLE_TICKS])):
                    sense_step(
                        state, vp, nominal_vp[P_G], sense, frame, dt, estimate, sensed, sensor_noise, d_work, estimator
                    )
                    frame += 1
            _start_judging(last_out, over, iae, max_e, prev_abs)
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
                    estimated_state(estimate, estimator, x_est)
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
                        loop_state, position_gains, xc[0], xc[1], xc[3], xc[4], hc, hs, GIVEN_POSITION | GIVEN_VELOCITY,
                        places[k, 0], places[k, 1], places[k, 2], places[k, 3], 0.0, 0.0, math.inf,
                        position_gains[K_ACC_MAX], dt,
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
                _judge_tick(response, k, dt, references, judge, judged, last_out, abs_e, prev_abs, over, iae, max_e)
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
                        elif law(xc, c, last, gains, memory, dt, nominal_vp, wrench) != 0:  # it raised
                            guard_code, guard_at = GUARD_RAISED, t + dt
                        elif not math.isfinite(wrench[0] + wrench[1] + wrench[2] + wrench[3]):
                            guard_code, guard_at = GUARD_NOT_FINITE, t + dt
                        if guard_code != GUARD_NONE:
                            fallback(xc, c, last, fallback_gains, memory, dt, nominal_vp, wrench)
                    else:
                        fallback(xc, c, last, fallback_gains, memory, dt, nominal_vp, wrench)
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
                slot = _delayed(queue, slot, delay, command, applied)
                # the air over this tick
                if a[A_SIGMA_U] > 0.0 and turbulence_tick == 0:
                    noise[0] = np.random.standard_normal()
                    noise[1] = np.random.standard_normal()
                    noise[2] = np.random.standard_normal()
                    dryden_step(turb, a, dryden, noise, turbulence_dt)
                turbulence_tick = turbulence_tick + 1 if turbulence_tick + 1 < turbulence_every else 0
                wind_at(a, turb, t, heading_c, heading_s, wind)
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
            _write_metrics(out, b, judged, m, dt, judge, last_out, over, iae, max_e)
        return flown

    return fly_vehicles
