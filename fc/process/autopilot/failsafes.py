"""Failsafes: silent setpoints, a silent ground station, silent sensors, a low battery, the fence;
touchdown in LAND. A part of the autopilot with its own memory (what fired, since when): it reads
the vehicle through the autopilot's queries and acts through its calls (set a mode, say an event,
disarm)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import common as mavlink

from fc.navigation.fence import outside
from fc.process.autopilot.base import (
    ON_GROUND_ALTITUDE_M,
    TOUCHDOWN_S,
)
from fc.process.modes import ALT_HOLD, LAND, RTL, SETPOINT_MODES

if TYPE_CHECKING:
    from fc.process.autopilot.core import Autopilot
    from fc.process.params import ParamTable


class Failsafes:
    """The failsafes of ``autopilot`` (fc.process.autopilot.core), checked every tick (``check``)."""

    def __init__(self, autopilot: Autopilot) -> None:
        self.ap = autopilot
        self.battery_low_since: float | None = None  # below a BATT_LOW_* threshold since then
        self.battery_fired = False  # once per flight, as ArduPilot's
        self.sensors_silent_from: float | None = None  # the last frame before a silence that fired
        self.fence_breached = False
        self.touchdown_since: float | None = None  # landing: on the ground and still since then

    @property
    def params(self) -> ParamTable:
        """The autopilot's parameters (FS_*, BATT_*, FENCE_*), as they are now."""
        return self.ap.params

    def check(self, t: float) -> None:
        """Every failsafe, at vehicle time ``t``."""
        ap = self.ap
        self._sensor_failsafe(t)
        self._fence_failsafe(t)
        self._battery_failsafe(t)
        streaming = ap.armed and ap.mode in SETPOINT_MODES and ap.setpoints.stream_seen
        if streaming and t - ap.setpoints.last_t() > self.params["FS_SP_TIMEOUT"]:
            ap.set_mode(ALT_HOLD, t, f"failsafe: setpoints silent for {self.params['FS_SP_TIMEOUT']:g} s")
        action = int(self.params["FS_GCS_ENABLE"])
        if (
            action
            and ap.armed
            and ap.mode not in (LAND, RTL)
            and ap.gcs_heartbeat_t is not None
            and t - ap.gcs_heartbeat_t > self.params["FS_GCS_TIMEOUT"]
        ):
            self._failsafe_action(action == 1, t, f"failsafe: no GCS heartbeat for {self.params['FS_GCS_TIMEOUT']:g} s")

    def _battery_failsafe(self, t: float) -> None:
        """ArduPilot's low-battery failsafe: the voltage below BATT_LOW_VOLT, or the capacity left
        below BATT_LOW_MAH (0: that check off), for BATT_LOW_TIMER seconds on end while armed (a
        sag under a climb is not a low battery): said as a CRITICAL STATUSTEXT, and BATT_FS_LOW_ACT
        1 lands. Once per flight, as ArduPilot's."""
        ap = self.ap
        b = ap.battery_now(t)
        if not ap.armed or b is None:
            self.battery_low_since = None
            if not ap.armed:
                self.battery_fired = False
            return
        volt, mah = self.params["BATT_LOW_VOLT"], self.params["BATT_LOW_MAH"]
        capacity = self.params["BATT_CAPACITY"]
        left = capacity - b.drawn_mah
        low = (volt > 0 and b.voltage_v < volt) or (mah > 0 and left < mah)
        if not low:
            self.battery_low_since = None
            return
        if self.battery_low_since is None:
            self.battery_low_since = t
        if self.battery_fired or t - self.battery_low_since < self.params["BATT_LOW_TIMER"]:
            return
        self.battery_fired = True
        ap.event(f"battery low: {b.voltage_v:.2f} V, {max(left, 0.0):.0f} mAh left", mavlink.MAV_SEVERITY_CRITICAL)
        action = int(self.params["BATT_FS_LOW_ACT"])
        if action and ap.mode not in (LAND, RTL):
            self._failsafe_action(action == 2, t, "failsafe: battery low (BATT_FS_LOW_ACT)")

    def _fence_failsafe(self, t: float) -> None:
        """Above FENCE_ALT_MAX, or farther than FENCE_RADIUS from home or outside an uploaded fence's
        zones (with a position), while armed: said, and FENCE_ACTION's mode brings the vehicle
        back (ArduPilot's breach action).
        Targets beyond the fence are refused before they fly, so a breach comes from thrust the
        script flies itself, an attitude stream, an overshoot or the wind. Said again when the
        vehicle is back inside."""
        ap = self.ap
        if not ap.armed:
            self.fence_breached = False
            return
        why = self.fence_breach(self.params["FENCE_MARGIN"] if self.fence_breached else 0.0)
        if why and not self.fence_breached:
            self.fence_breached = True
            ap.event(f"fence breach: {why}", mavlink.MAV_SEVERITY_CRITICAL)
            action = int(self.params["FENCE_ACTION"])
            if action != 0 and ap.mode not in (LAND, RTL):
                self._failsafe_action(action == 1, t, "fence breach (FENCE_ACTION)")
        elif not why and self.fence_breached:
            self.fence_breached = False
            ap.event("back inside the fence")

    def fence_breach(self, margin: float = 0.0) -> str | None:
        """How the vehicle is outside the fence now (or less than ``margin`` m inside a horizontal
        one: RTL after an altitude breach flies a metre under FENCE_ALT_MAX), or None."""
        fence = self.params["FENCE_ALT_MAX"]
        north, east, altitude = self.ap.here()  # one look at the estimate for every fence
        if altitude > fence:
            return f"altitude {altitude:.1f} m above FENCE_ALT_MAX {fence:g} m"
        if self.ap.position_known():
            home = self.ap.navigation.home
            away = math.hypot(north - home[0], east - home[1])
            if away > self.params["FENCE_RADIUS"] - margin:
                return f"{away:.0f} m from home, beyond FENCE_RADIUS {self.params['FENCE_RADIUS']:g} m"
            return outside(self.ap.missions.fence, north, east, margin)
        return None

    def _failsafe_action(self, rtl: bool, t: float, why: str) -> None:
        """RTL when asked for and the position is known (ArduPilot's RTL-or-LAND), else LAND."""
        self.ap.set_mode(RTL if rtl and self.ap.position_known() else LAND, t, why)

    def _sensor_failsafe(self, t: float) -> None:
        """Sensor frames silent for FS_SENS_TIMEOUT: CRITICAL, and LAND if armed (on the last
        estimate, which is all there is); said again when frames return. Vehicle time: in
        lockstep a silent plant stops the clock, so this fires only in real time."""
        ap = self.ap
        if ap.last_sensor_t is None:
            return
        silent = t - ap.last_sensor_t > self.params["FS_SENS_TIMEOUT"]
        if silent and self.sensors_silent_from is None:
            self.sensors_silent_from = ap.last_sensor_t
            timeout = self.params["FS_SENS_TIMEOUT"]
            ap.event(f"no sensor data for {timeout:g} s", mavlink.MAV_SEVERITY_CRITICAL)
            if ap.armed and ap.mode != LAND:
                ap.set_mode(LAND, t, f"failsafe: sensors silent for {timeout:g} s")
        elif not silent and self.sensors_silent_from is not None:
            ap.event(f"sensor data back after {ap.last_sensor_t - self.sensors_silent_from:.2f} s of silence")
            self.sensors_silent_from = None

    def mode_changed(self) -> None:
        """A new mode: a landing's touchdown is timed afresh."""
        self.touchdown_since = None

    def touchdown(self, t: float) -> None:
        """Landing: on the ground (below ON_GROUND_ALTITUDE_M, still) for TOUCHDOWN_S disarms."""
        if self.ap.altitude() < ON_GROUND_ALTITUDE_M and abs(self.ap.climb_rate()) < 0.2:
            if self.touchdown_since is None:
                self.touchdown_since = t
            elif t - self.touchdown_since >= TOUCHDOWN_S:
                self.ap.disarm(t, why="landed")
        else:
            self.touchdown_since = None
