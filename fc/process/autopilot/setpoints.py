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
    ATT_IGNORE_YAW_RATE,
    POS_IGNORE_AZ,
    POS_IGNORE_VZ,
    POS_IGNORE_Z,
    AltitudeTarget,
    AttitudeTarget,
)
from fc.process.modes import MODE_NAMES, SETPOINT_MODES


class Setpoints:
    """A part of ``Autopilot`` (fc.process.autopilot.core), on its state."""

    def _setpoint_mode(self, kind: str, t: float) -> bool:
        if self.mode in SETPOINT_MODES:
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
        self.attitude_target = AttitudeTarget(q, rates, mask, t)
        self.setpoint_stream_seen = True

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
        self.setpoint_stream_seen = True

    def _fence(self, altitude: float) -> str | None:
        return fence_violation(altitude, self.params["FENCE_ALT_MIN"], self.params["FENCE_ALT_MAX"])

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
        alt = self.altitude_target
        if self.mode in SETPOINT_MODES and alt is not None:
            if alt.h is not None:
                sp[10] = alt.h
            sp[11], sp[12] = alt.dh, alt.ddh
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
