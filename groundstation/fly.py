"""``gcs fly``: a scenario file flown over MAVLink against a running ``fc``, as ``gcs sim`` flies it
in process.

The ground station arms, takes off to the scenario's start altitude, switches to GUIDED and
streams the scenario's references as SET_ATTITUDE_TARGET (quaternion and Omega_d) and
SET_POSITION_TARGET_LOCAL_NED (z, vz, afz), one pair per ATTITUDE report, paced by the vehicle's
own clock (``time_boot_ms``), so it works at ``fc --speedup N`` too. It then lands. The metrics
come from the vehicle's telemetry through ``groundstation.tlog.flight_report``: what was flown
is judged against what the vehicle said it was tracking.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable

from fc.autopilot import ATT_IGNORE_THRUST, POS_VERTICAL_ONLY
from groundstation.client import (
    Vehicle,
    arm_when_ready,
    is_armed,
    is_vehicle_heartbeat,
    land_and_wait,
    mavlink,
    mode_name,
    take_off,
)
from groundstation.scenario import Scenario
from groundstation.tlog import flight_report

SETPOINT_TABLE_HZ = 250.0
SETPOINT_MODES = ("GUIDED", "GUIDED_NOGPS")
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
    arm_when_ready(v, say)
    try:
        return _fly_armed(v, scenario, base, land, say)
    except BaseException:  # Ctrl-C or a lost link included: do not leave the vehicle in the air
        with contextlib.suppress(Exception):
            v.command(mavlink.MAV_CMD_NAV_LAND, timeout=1.0)
            say("gcs fly stopped early: LAND sent")
        raise


def _fly_armed(v: Vehicle, scenario: Scenario, base: float, land: bool, say) -> dict:
    take_off(v, base, say)
    v.set_mode("GUIDED")
    if not _settle(v, base):
        say(f"not settled within {SETTLE_TIMEOUT_S:g} s of GUIDED: flying the scenario anyway")
    table = scenario.setpoints(SETPOINT_TABLE_HZ)
    first = v.latest("ATTITUDE")
    if first is None:
        raise RuntimeError("no ATTITUDE from the vehicle: is its stream off?")
    t0 = first.time_boot_ms * 1e-3
    say(f"flying {scenario.name} ({scenario.duration:g} s) from {base:g} m")
    wall_start = time.monotonic()
    interrupted = None
    s = 0.0
    last_report = 0.0
    while s < scenario.duration:
        k = min(round(s * SETPOINT_TABLE_HZ), len(table) - 1)
        sp = table[k]
        h = sp[10] - scenario.initial_altitude + base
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
            -float(h),
            0,
            0,
            -float(sp[11]),
            0,
            0,
            -float(sp[12]),
            0,
            0,
        )
        msg = v.latest("ATTITUDE")
        if msg is None:
            interrupted = f"the vehicle stopped reporting ATTITUDE at t = {s:.2f} s"
            break
        s = msg.time_boot_ms * 1e-3 - t0
        hb = _last_vehicle_heartbeat(v.recording)
        if hb is not None and (mode_name(hb) not in SETPOINT_MODES or not is_armed(hb)):
            interrupted = f"the vehicle switched to {mode_name(hb)} at t = {s:.2f} s"
            break
        if s - last_report >= 5.0:
            say(f"t = {s:.0f} s")
            last_report = s
    wall = time.monotonic() - wall_start
    window = (t0, t0 + min(s, scenario.duration))
    if land:
        land_and_wait(v, say)
    report = flight_report(v.recording, window)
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


def _last_vehicle_heartbeat(recording: list):
    for _, m in reversed(recording[-200:]):
        if is_vehicle_heartbeat(m):
            return m
    return None
