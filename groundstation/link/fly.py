"""``gcs fly``: a scenario file flown over MAVLink against a running ``fc``, as ``gcs sim`` flies it
in process.

The ground station arms, takes off to the scenario's start altitude, switches to GUIDED and
streams the scenario's references as SET_ATTITUDE_TARGET (quaternion and Omega_d) and
SET_POSITION_TARGET_LOCAL_NED (z, vz, afz), 50 pairs a second of the vehicle's own clock
(``time_boot_ms``), so it works at ``fc --speedup N`` and ``--lockstep`` too. Meanwhile it asks
for the judged streams at the loop rate. It then lands. The metrics come from the vehicle's
telemetry through ``groundstation.link.tlog.flight_report``: what was flown is judged against what
the vehicle said it was tracking.
"""

from __future__ import annotations

import contextlib
import gc
import math
import time
from collections.abc import Callable

import numpy as np

from fc.model.frames import quat_to_euler
from fc.process.autopilot import ATT_IGNORE_THRUST, POS_PLACE, POS_VERTICAL_ONLY
from fc.process.autopilot.base import names_place
from groundstation.link.client import (
    Vehicle,
    arm_when_ready,
    is_armed,
    land_and_wait,
    mavlink,
    mode_name,
    take_off,
)
from groundstation.link.tlog import flight_report
from groundstation.scenario import Scenario

SETPOINT_TABLE_HZ = 250.0
SETPOINT_SEND_HZ = 50.0
"""Setpoint pairs per second of vehicle time, as a ground station streams them."""
JUDGED_STREAMS = ("ATTITUDE", "ATTITUDE_TARGET", "LOCAL_POSITION_NED", "POSITION_TARGET_LOCAL_NED")
JUDGED_RATE_MAX_HZ = 125.0
"""The streams the metrics judge are asked for at the loop rate, at most 125 Hz, while a scenario
flies, then given back their default rates. At the default 50 and 10 Hz a step lands anywhere
between two reports, and the metrics move with the link's latency by up to a report period
(0.9 % of a roll step's IAE; 0.1 % at 125 Hz). At 250 Hz the telemetry cost a lockstep flight
(fc, sitl and the ground station on two cores) half its speed: 3-9x real time instead of 7-11x."""
SETPOINT_MODES = ("GUIDED", "GUIDED_NOGPS")
FIRST_SETPOINT_TRIES = 20
DEFAULT_START_ALTITUDE_M = 2.0
SETTLE_ALTITUDE_M, SETTLE_TILT_RAD, SETTLE_HOLD_S, SETTLE_TIMEOUT_S = 0.01, 0.01, 1.0, 15.0
"""Where a scenario starts: within 1 cm and 0.6 deg of a level hover for a second (the metrics'
fixed bands are 2 cm and 1 deg), or after 15 s of trying."""


def fly_scenario(
    v: Vehicle,
    scenario: Scenario,
    start_altitude: float | None = None,
    land: bool = True,
    say: Callable[[str], None] = print,
) -> dict:
    """Fly ``scenario`` on the vehicle; returns the report (``gcs sim --json``'s names where they
    apply), with ``diverged`` true when the vehicle left GUIDED or disarmed during the scenario."""
    v.record()
    v.mav.param_request_read_send(v.conn.target_system, v.conn.target_component, b"FC_CTRL", -1)
    v.mav.param_request_read_send(v.conn.target_system, v.conn.target_component, b"FC_RATE_HZ", -1)
    base = scenario.initial_altitude if scenario.initial_altitude > 0 else (start_altitude or DEFAULT_START_ALTITUDE_M)
    # before arming: building the table loads compiled kernels, a second in which we would not
    # read or heartbeat, which a lockstep vehicle lives as ten
    table = scenario.setpoints(SETPOINT_TABLE_HZ)
    places = scenario.position_references(SETPOINT_TABLE_HZ) if scenario.flies_position else None
    arm_when_ready(v, say)
    try:
        with no_collector_pauses():
            return _fly_armed(v, scenario, table, places, base, land, say)
    except BaseException:  # Ctrl-C or a lost link included: do not leave the vehicle in the air
        with contextlib.suppress(Exception):
            v.command(mavlink.MAV_CMD_NAV_LAND, timeout=1.0)
            say("gcs fly stopped early: LAND sent")
        raise


@contextlib.contextmanager
def no_collector_pauses():
    """Python's full garbage collection walks every message recorded so far: a tenth of a second
    by the middle of a flight, in which we neither read nor send, and which a lockstep vehicle
    lives as a second, its setpoint failsafe's timeout. Everything alive is set aside
    (``gc.freeze``) and the collector waits until the flight is over."""
    gc.freeze()
    gc.disable()
    try:
        yield
    finally:
        gc.enable()
        gc.unfreeze()


def _fly_armed(v: Vehicle, scenario: Scenario, table, places, base: float, land: bool, say) -> dict:
    take_off(v, base, say)
    v.set_mode("GUIDED")
    if not _settle(v, base):
        say(f"not settled within {SETTLE_TIMEOUT_S:g} s of GUIDED: flying the scenario anyway")
    _judged_streams(v, min(_loop_rate(v) or JUDGED_RATE_MAX_HZ, JUDGED_RATE_MAX_HZ))
    offset = base - scenario.initial_altitude
    held, held_place = scenario.setpoint_before()
    if places is None:

        def send(sp, place) -> None:
            send_setpoint(v, sp, offset)

    else:  # north and east from where the scenario starts: the hold point after the settle
        origin = _hold_point(v)

        def send(sp, place) -> None:
            send_place(v, sp, place, origin, offset)

    held_at = None if places is None else (origin[0] + held_place[0], origin[1] + held_place[1])
    _hold_before_start(v, lambda: send(held, (*held_place, 0.0, 0.0)), held, held_at)
    first = v.latest("ATTITUDE")
    if first is None:
        raise RuntimeError("no ATTITUDE from the vehicle: is its stream off?")
    t0 = first.time_boot_ms * 1e-3
    say(f"flying {scenario.name} ({scenario.duration:g} s) from {base:g} m")
    wall_start = time.monotonic()
    interrupted = None
    s = 0.0
    last_report = 0.0
    next_send = 0.0
    while s < scenario.duration:
        if s >= next_send - 1e-9:
            i = min(round(s * SETPOINT_TABLE_HZ), len(table) - 1)
            send(table[i], None if places is None else places[i])
            next_send = s + 1.0 / SETPOINT_SEND_HZ
        msg = v.latest("ATTITUDE")
        if msg is None:
            interrupted = f"the vehicle stopped reporting ATTITUDE at t = {s:.2f} s"
            break
        s = msg.time_boot_ms * 1e-3 - t0
        hb = v.vehicle_heartbeat
        if hb is not None and (mode_name(hb) not in SETPOINT_MODES or not is_armed(hb)):
            interrupted = f"the vehicle switched to {mode_name(hb)} at t = {s:.2f} s"
            break
        if s - last_report >= 5.0:
            say(f"t = {s:.0f} s")
            last_report = s
    wall = time.monotonic() - wall_start
    window = (t0, t0 + min(s, scenario.duration))
    with contextlib.suppress(Exception):  # a vehicle that stopped answering keeps its rates
        _judged_streams(v, None)
    if land:
        land_and_wait(v, say)
    report = flight_report(v.recording, window, position=places is not None)
    report.update(
        {
            "scenario": scenario.name,
            "duration_s": scenario.duration,
            "start_altitude_m": base,
            "wall_time_s": round(wall, 3),
            "real_time_factor": round(min(s, scenario.duration) / wall, 2) if wall > 0 else None,
            "diverged": interrupted is not None,
            "diverged_reason": interrupted,
        }
    )
    return report


def send_setpoint(v: Vehicle, sp, offset: float = 0.0) -> None:
    """One row of a scenario's setpoint table (``fc.model.signals`` layout) as SET_ATTITUDE_TARGET
    (quaternion and Omega_d) and SET_POSITION_TARGET_LOCAL_NED (z, vz, afz), the altitude moved
    up by ``offset``."""
    v.mav.set_attitude_target_send(
        0,
        v.conn.target_system,
        v.conn.target_component,
        ATT_IGNORE_THRUST,
        [float(x) for x in sp[0:4]],
        float(sp[4]),
        float(sp[5]),
        float(sp[6]),
        0.5,
    )
    v.mav.set_position_target_local_ned_send(
        0,
        v.conn.target_system,
        v.conn.target_component,
        mavlink.MAV_FRAME_LOCAL_NED,
        POS_VERTICAL_ONLY,
        0,
        0,
        -float(sp[10] + offset),
        0,
        0,
        -float(sp[11]),
        0,
        0,
        -float(sp[12]),
        0,
        0,
    )


def send_place(v: Vehicle, sp, place, origin: tuple[float, float], offset: float = 0.0) -> None:
    """A position scenario's row: SET_POSITION_TARGET_LOCAL_NED with north and east (``place``:
    ``Scenario.position_references``' row, from ``origin``) and the altitude, their rates, and the
    heading of the setpoint's quaternion. No attitude target: the position loop makes the tilt."""
    yaw = float(quat_to_euler(np.asarray(sp[0:4], dtype=float))[2])
    v.mav.set_position_target_local_ned_send(
        0,
        v.conn.target_system,
        v.conn.target_component,
        mavlink.MAV_FRAME_LOCAL_NED,
        POS_PLACE,
        origin[0] + float(place[0]),
        origin[1] + float(place[1]),
        -float(sp[10] + offset),
        float(place[2]),
        float(place[3]),
        -float(sp[11]),
        0,
        0,
        0,
        yaw,
        0,
    )


def _hold_before_start(v: Vehicle, send: Callable[[], None], row, place: tuple[float, float] | None) -> None:
    """Send what the scenario holds before it starts (``setpoint_before``: each channel's value
    before it moves) until the vehicle reports it as its target: the attitude target's
    quaternion, or (a position scenario) the position target's north and east.

    Until then the vehicle tracks GUIDED's own hold, whose lean of a tenth of a degree is not the
    scenario's reference. Were the scenario's clock to start on that hold, the judged reference
    would move at the first setpoint rather than at the scenario's step, and every metric would
    count the link's latency (a busy machine's few milliseconds, tens at lockstep speed)."""
    want = [float(x) for x in row[0:4]]
    for _ in range(FIRST_SETPOINT_TRIES):
        send()
        if place is None:
            target = v.latest("ATTITUDE_TARGET", timeout=0.5)
            if target is not None and max(abs(a - b) for a, b in zip(target.q, want, strict=True)) < 1e-5:
                return
        else:
            target = v.latest("POSITION_TARGET_LOCAL_NED", timeout=0.5)
            if target is not None and math.hypot(target.x - place[0], target.y - place[1]) < 1e-3:
                return


def _loop_rate(v: Vehicle) -> float | None:
    """FC_RATE_HZ as the vehicle said it (fly_scenario asked for it before arming)."""
    for _, m in reversed(v.recording or []):
        if m.get_type() == "PARAM_VALUE" and m.param_id == "FC_RATE_HZ":
            return float(m.param_value)
    return None


def _hold_point(v: Vehicle) -> tuple[float, float]:
    """Where GUIDED holds the vehicle (POSITION_TARGET_LOCAL_NED's place), or where it is when the
    vehicle reports none. Not where its estimate is at the moment: on a noisy profile that is 10-20
    cm from the hold point, and the scenario's first target would step there (a 6 deg tilt for a
    tenth of a second, before the scenario's own first change)."""
    target = v.latest("POSITION_TARGET_LOCAL_NED")
    if target is not None and names_place(target.type_mask):
        return target.x, target.y
    here = v.latest("LOCAL_POSITION_NED")
    if here is None:
        raise RuntimeError("no LOCAL_POSITION_NED from the vehicle: is its stream off?")
    return here.x, here.y


def _judged_streams(v: Vehicle, rate_hz: float | None) -> None:
    """JUDGED_STREAMS at ``rate_hz`` (None: back to their defaults)."""
    interval_us = 1e6 / rate_hz if rate_hz else 0.0
    for name in JUDGED_STREAMS:
        msgid = getattr(mavlink, f"MAVLINK_MSG_ID_{name}")
        v.command(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, msgid, interval_us)


def _settle(v: Vehicle, altitude: float) -> bool:
    """Wait (vehicle time) until the vehicle has hovered level at ``altitude`` for SETTLE_HOLD_S,
    the state a scenario starts from in ``gcs sim``; False after SETTLE_TIMEOUT_S."""
    start = since = None
    h = None
    while True:
        m = v.latest("ATTITUDE")
        pos = v.latest("LOCAL_POSITION_NED", timeout=0.1)
        if m is None:
            return False
        if pos is not None:
            h = -pos.z
        t = m.time_boot_ms * 1e-3
        start = t if start is None else start
        calm = (
            h is not None and abs(h - altitude) < SETTLE_ALTITUDE_M and max(abs(m.roll), abs(m.pitch)) < SETTLE_TILT_RAD
        )
        since = (since if since is not None else t) if calm else None
        if since is not None and t - since >= SETTLE_HOLD_S:
            return True
        if t - start > SETTLE_TIMEOUT_S:
            return False
