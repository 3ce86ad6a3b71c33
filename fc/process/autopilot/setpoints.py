"""Setpoints from the ground station (SET_ATTITUDE_TARGET, SET_POSITION_TARGET_LOCAL_NED),
and the setpoint each mode flies."""

from __future__ import annotations

import math

import numpy as np

from fc.control.envelope import BODY_RATE_MAX_RADPS, VERTICAL_ACCEL_MAX_MPS2, fence_violation
from fc.model.frames import euler_to_quat
from fc.model.signals import SETPOINT_SIZE
from fc.process.autopilot.base import (
    ATT_IGNORE_ATTITUDE,
    ATT_IGNORE_PITCH_RATE,
    ATT_IGNORE_ROLL_RATE,
    ATT_IGNORE_THRUST,
    ATT_IGNORE_YAW_RATE,
    POS_IGNORE_AZ,
    POS_IGNORE_VZ,
    POS_IGNORE_Z,
    AltitudeTarget,
    AttitudeTarget,
)
from fc.process.modes import MODE_NAMES, SETPOINT_MODES

VERTICAL_TEXT = {
    "altitude": "altitude setpoints",
    "climb": "SET_ATTITUDE_TARGET thrust as a climb rate (0.5 holds)",
    "thrust": "SET_ATTITUDE_TARGET thrust as collective thrust",
    "hold": "holding the altitude",
}


class Setpoints:
    """A part of ``Autopilot`` (fc.process.autopilot.core), on its state."""

    def _setpoint_mode(self, kind: str, t: float) -> bool:
        """Whether a setpoint is taken now. PX4's dialect takes them in any mode and keeps them
        (a script streams before it asks for OFFBOARD, which PX4 refuses without a stream);
        ArduCopter's refuses them outside GUIDED, counted."""
        if self.mode in SETPOINT_MODES or self.dialect.name == "px4":
            return True
        self.refusals.refuse("RJ_MODE", f"{kind} ignored: mode {MODE_NAMES[self.mode]}, setpoints need GUIDED", t)
        return False

    def _on_set_attitude_target(self, msg, t: float) -> None:
        if not self._for_us(msg) or not self._setpoint_mode("SET_ATTITUDE_TARGET", t):
            return
        mask = int(msg.type_mask)
        q = np.array(msg.q, dtype=float)
        rates = np.array([msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate], dtype=float)
        if not mask & ATT_IGNORE_ATTITUDE:
            n = math.sqrt(sum(v * v for v in msg.q))  # inf or NaN when a component is
            if not abs(n - 1.0) <= 1e-3:  # written so that NaN is refused too
                text = f"SET_ATTITUDE_TARGET ignored: |q| = {n:.4g}, not a unit quaternion"
                self.refusals.refuse("RJ_ATT_Q", text, t)
                return
            q /= n
        used = [not mask & bit for bit in (ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE)]
        if any(u and not abs(w) <= BODY_RATE_MAX_RADPS for u, w in zip(used, rates, strict=True)):
            text = f"SET_ATTITUDE_TARGET ignored: body rates must be finite, within {BODY_RATE_MAX_RADPS:g} rad/s"
            self.refusals.refuse("RJ_ATT_W", text, t)
            return
        thrust = None if mask & ATT_IGNORE_THRUST else float(msg.thrust)
        if thrust is not None and not 0.0 <= thrust <= 1.0:  # NaN fails this too
            self.refusals.refuse("RJ_ATT_T", f"SET_ATTITUDE_TARGET ignored: thrust {thrust:g} is not within [0, 1]", t)
            return
        direct = self.dialect.thrust_is_thrust(int(self.params["GUID_OPTIONS"]))
        self.attitude_target = AttitudeTarget(q, rates, mask, t, thrust, direct)
        self.setpoint_stream_seen = self.mode in SETPOINT_MODES

    def _on_set_position_target_local_ned(self, msg, t: float) -> None:
        if not self._for_us(msg) or not self._setpoint_mode("SET_POSITION_TARGET_LOCAL_NED", t):
            return
        m = int(msg.type_mask)
        used = [not m & POS_IGNORE_Z, not m & POS_IGNORE_VZ, not m & POS_IGNORE_AZ]
        bounds = (math.inf, self.params["ALT_VEL_MAX"], VERTICAL_ACCEL_MAX_MPS2)
        if any(u and not abs(v) <= b for u, v, b in zip(used, (msg.z, msg.vz, msg.afz), bounds, strict=True)):
            self.refusals.refuse(
                "RJ_ALT",
                "SET_POSITION_TARGET_LOCAL_NED ignored: z, vz, afz must be finite, |vz| <= ALT_VEL_MAX"
                f" ({bounds[1]:g} m/s), |afz| <= {bounds[2]:g} m/s^2",
                t,
            )
            return
        outside = self._fence(-msg.z) if used[0] else None
        if outside:
            self.refusals.refuse("RJ_FENCE", f"altitude setpoint refused: {outside}", t)
            return
        h = -msg.z if used[0] else (self.altitude_target.h if self.altitude_target else self.hold_altitude)
        self.climb = None
        self.altitude_target = AltitudeTarget(h, -msg.vz if used[1] else 0.0, -msg.afz if used[2] else 0.0, t)
        self.setpoint_stream_seen = self.mode in SETPOINT_MODES

    def _fence(self, altitude: float) -> str | None:
        return fence_violation(altitude, self.params["FENCE_ALT_MIN"], self.params["FENCE_ALT_MAX"])

    def _vertical_source(self, t: float) -> str:
        """What commands the vertical axis in a setpoint mode, by one rule: a takeoff while it
        climbs; else an altitude setpoint stream while it is fresh (within FS_SP_TIMEOUT); else a
        SET_ATTITUDE_TARGET thrust field, in its link's meaning; else the held altitude."""
        if self.climb is not None:
            return "takeoff"
        alt, att = self.altitude_target, self.attitude_target
        if alt is not None and t - alt.t <= self.params["FS_SP_TIMEOUT"]:
            return "altitude"
        if att is not None and att.thrust is not None:
            return "thrust" if att.thrust_is_thrust else "climb"
        return "hold"

    def _vertical_setpoint(self, sp: np.ndarray, t: float, x: np.ndarray) -> None:
        source = self._vertical_source(t)
        if source != self.vertical:
            if source in VERTICAL_TEXT and (self.vertical or source != "hold"):  # when it changes, or starts streamed
                self._event(f"vertical axis: {VERTICAL_TEXT[source]}")
            if source == "climb":
                alt = self.altitude_target
                self.thrust_climb = (alt.h if alt is not None and alt.h is not None else self.hold_altitude, t)
            self.vertical = source
        alt = self.altitude_target
        if source == "altitude":
            if alt.h is not None:
                sp[10] = alt.h
            sp[11], sp[12] = alt.dh, alt.ddh
        elif source == "climb":  # ArduCopter's: 0.5 holds, 0 and 1 descend and climb at ALT_VEL_MAX
            rate = (self.attitude_target.thrust - 0.5) * 2.0 * self.params["ALT_VEL_MAX"]
            h0, t0 = self.thrust_climb
            lo, hi = self.params["FENCE_ALT_MIN"], self.params["FENCE_ALT_MAX"]
            h = min(max(h0 + rate * (t - t0), lo), hi)  # a climb rate stops at the fence
            self.thrust_climb = (h, t)
            sp[10], sp[11] = h, rate if lo < h < hi else 0.0
        elif source == "thrust":  # the script flies the collective; the law keeps the attitude
            self.thrust_command = self.attitude_target.thrust * self.vehicle.thrust_max
            sp[10], sp[11] = -x[2], -x[5]
        elif alt is not None and alt.h is not None:  # a stale altitude stream: its last altitude
            sp[10] = alt.h

    def _build_setpoint(self, t: float, x: np.ndarray) -> np.ndarray:
        sp = np.zeros(SETPOINT_SIZE)
        sp[0:4] = euler_to_quat(0.0, 0.0, self.hold_yaw)
        sp[10] = self.hold_altitude
        att = self.attitude_target
        if self.mode in SETPOINT_MODES and att is not None:
            if not att.mask & ATT_IGNORE_ATTITUDE:
                sp[0:4] = att.q
            for i, bit in enumerate((ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE)):
                if not att.mask & bit:
                    sp[4 + i] = att.rates[i]
        self.thrust_command = None
        if self.mode in SETPOINT_MODES:
            self._vertical_setpoint(sp, t, x)
        if self.climb is not None:
            start, target, t0 = self.climb
            speed = self.params["TKOFF_SPEED"]
            h = start + speed * (t - t0)
            if h >= target:
                self.climb = None
                self.hold_altitude = target
                self._event(f"takeoff complete at {target:g} m")
                sp[10] = target
            else:
                sp[10], sp[11] = h, speed
        if self.land_start is not None:
            start, t0 = self.land_start
            speed = self.params["LAND_SPEED"]
            sp[10] = max(start - speed * (t - t0), -1.0)
            sp[11] = -speed if sp[10] > -1.0 else 0.0
        return sp
