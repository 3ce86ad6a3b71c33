"""Setpoints from the ground station (SET_ATTITUDE_TARGET, SET_POSITION_TARGET_LOCAL_NED),
and the setpoint each mode flies."""

from __future__ import annotations

import math

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from fc.control.envelope import BODY_RATE_MAX_RADPS, VERTICAL_ACCEL_MAX_MPS2, fence_violation
from fc.model.frames import GPS_ORIGIN, euler_to_quat, geodetic_to_ned, quat_to_euler
from fc.model.signals import SETPOINT_SIZE
from fc.navigation.mission import MissionItem, check
from fc.navigation.targets import (
    GLOBAL_AMSL,
    GLOBAL_FRAMES,
    LOCAL_FRAMES,
    POSITION_LIMIT_M,
    Target,
    local_to_ned,
    velocity_to_ned,
)
from fc.process.autopilot.base import (
    ATT_IGNORE_ATTITUDE,
    ATT_IGNORE_PITCH_RATE,
    ATT_IGNORE_ROLL_RATE,
    ATT_IGNORE_THRUST,
    ATT_IGNORE_YAW_RATE,
    POS_IGNORE_AX,
    POS_IGNORE_AY,
    POS_IGNORE_AZ,
    POS_IGNORE_VX,
    POS_IGNORE_VY,
    POS_IGNORE_VZ,
    POS_IGNORE_YAW,
    POS_IGNORE_YAW_RATE,
    POS_IGNORE_Z,
    AltitudeTarget,
    AttitudeTarget,
    names_place,
)
from fc.process.modes import GUIDED_NOGPS, MODE_NAMES, SETPOINT_MODES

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
        if not self.for_us(msg) or not self._setpoint_mode("SET_ATTITUDE_TARGET", t):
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
        kind = "SET_POSITION_TARGET_LOCAL_NED"
        if not self.for_us(msg) or not self._setpoint_mode(kind, t):
            return
        frame = int(msg.coordinate_frame)
        if frame not in LOCAL_FRAMES:
            self.refusals.refuse("RJ_POS", f"{kind} ignored: frame {frame} is not a local frame", t)
            return
        here = self.state()
        yaw = quat_to_euler(here[6:10])[2] if here is not None else 0.0
        ned = (0.0, 0.0, 0.0) if here is None else (float(here[0]), float(here[1]), float(here[2]))
        north, east, down = local_to_ned(frame, msg.x, msg.y, msg.z, ned, yaw)
        vn, ve = velocity_to_ned(frame, msg.vx, msg.vy, yaw)
        an, ae = velocity_to_ned(frame, msg.afx, msg.afy, yaw)
        self._position_target(kind, msg, t, (north, east, down), (vn, ve, msg.vz), (an, ae, msg.afz))

    def _on_set_position_target_global_int(self, msg, t: float) -> None:
        kind = "SET_POSITION_TARGET_GLOBAL_INT"
        if not self.for_us(msg) or not self._setpoint_mode(kind, t):
            return
        frame = int(msg.coordinate_frame)
        if frame not in GLOBAL_FRAMES:
            self.refusals.refuse("RJ_POS", f"{kind} ignored: frame {frame} is not a global frame", t)
            return
        lat, lon = msg.lat_int * 1e-7, msg.lon_int * 1e-7
        if abs(lat) > 90.0 or abs(lon) > 180.0:
            self.refusals.refuse("RJ_POS", f"{kind} ignored: latitude {lat:g}, longitude {lon:g} is no place", t)
            return
        north, east, _ = geodetic_to_ned(lat, lon, 0.0)
        altitude = msg.alt - GPS_ORIGIN[2] if frame in GLOBAL_AMSL else msg.alt
        self._position_target(kind, msg, t, (north, east, -altitude), (msg.vx, msg.vy, msg.vz),
                              (msg.afx, msg.afy, msg.afz))  # fmt: skip

    def _position_target(self, kind: str, msg, t: float, p: tuple, v: tuple, a: tuple) -> None:
        """A position target in NED (the frame already applied): its vertical part as the altitude
        setpoint it has always been, its horizontal part for the position loop (GUIDED, OFFBOARD)."""
        m = int(msg.type_mask)
        used = [not m & POS_IGNORE_Z, not m & POS_IGNORE_VZ, not m & POS_IGNORE_AZ]
        bounds = (math.inf, self.params["ALT_VEL_MAX"], VERTICAL_ACCEL_MAX_MPS2)
        if any(u and not abs(x) <= b for u, x, b in zip(used, (p[2], v[2], a[2]), bounds, strict=True)):
            self.refusals.refuse(
                "RJ_ALT",
                f"{kind} ignored: z, vz, afz must be finite, |vz| <= ALT_VEL_MAX"
                f" ({bounds[1]:g} m/s), |afz| <= {bounds[2]:g} m/s^2",
                t,
            )
            return
        horizontal = self._horizontal_of(kind, m, p, v, a, t, msg)
        if horizontal is False:
            return
        outside = self._fence(-p[2]) if used[0] else None
        if outside:
            self.refusals.refuse("RJ_FENCE", f"altitude setpoint refused: {outside}", t)
            return
        if any(used):
            h = -p[2] if used[0] else (self.altitude_target.h if self.altitude_target else self.hold_altitude)
            if not used[0] and used[1]:  # a climb rate alone: flown from the altitude it has reached
                last = self.altitude_target
                h = last.h if last is not None and last.rate_only else self.altitude()
            self.climb = None
            self.altitude_target = AltitudeTarget(h, -v[2] if used[1] else 0.0, -a[2] if used[2] else 0.0, t,
                                                  rate_only=not used[0] and used[1])  # fmt: skip
        if horizontal is not None:
            self.horizontal_target = horizontal
            self.attitude_target = None
        # ArduCopter's horizontal targets hold until replaced (a velocity stops after GUID_TIMEOUT);
        # a stream that stops is a failsafe only for attitude, vertical-only and PX4's offboard targets
        one_shot = horizontal is not None and self.dialect.name == "ardupilot"
        self.setpoint_stream_seen = self.mode in SETPOINT_MODES and not one_shot

    def _horizontal_of(self, kind: str, m: int, p: tuple, v: tuple, a: tuple, t: float, msg):
        """The horizontal target of a type mask: None (vertical only), False (refused, counted),
        or a ``Target``. Yaw and yaw rate ride on it."""
        pos = names_place(m)
        vel = not m & (POS_IGNORE_VX | POS_IGNORE_VY)
        acc = not m & (POS_IGNORE_AX | POS_IGNORE_AY)
        yaw = None if m & POS_IGNORE_YAW else float(msg.yaw)
        yaw_rate = None if m & POS_IGNORE_YAW_RATE else float(msg.yaw_rate)
        if not (pos or vel or acc):
            if yaw is None and yaw_rate is None:
                return None
            if self.mode == GUIDED_NOGPS:
                return None
        if self.mode == GUIDED_NOGPS and (pos or vel or acc):
            self.refusals.refuse("RJ_POS", f"{kind} ignored: GUIDED_NOGPS flies no horizontal target", t)
            return False
        why = self.position_refusal(kind)
        if why:
            self.refusals.refuse("RJ_POS", f"{kind} ignored: {why}", t)
            return False
        checks = (
            (pos, p[0:2], POSITION_LIMIT_M, "x, y"),
            (vel, v[0:2], self.params["MPC_XY_VEL_MAX"], "vx, vy"),
            (acc, a[0:2], math.inf, "afx, afy"),
        )
        for on, values, bound, names in checks:
            if on and not all(abs(x) <= bound for x in values):
                self.refusals.refuse("RJ_POS", f"{kind} ignored: {names} must be finite and within {bound:g}", t)
                return False
        if acc and math.hypot(*a[0:2]) > self.position_loop.a_tilt_max:
            limit = self.position_loop.a_tilt_max
            self.refusals.refuse("RJ_POS", f"{kind} ignored: afx, afy above {limit:.1f} m/s^2 (MPC_TILTMAX_AIR)", t)
            return False
        if (yaw is not None and not abs(yaw) <= 2 * math.pi) or (yaw_rate is not None and not abs(yaw_rate) <= 10.0):
            self.refusals.refuse("RJ_POS", f"{kind} ignored: yaw within 2 pi rad, yaw rate within 10 rad/s", t)
            return False
        if pos:
            outside = self.radius_refusal(p[0], p[1])  # finite already; the altitude is checked with z
            if outside:
                self.refusals.refuse("RJ_FENCE", f"{kind} refused: {outside}", t)
                return False
        position = (p[0], p[1]) if pos else None
        expires = self.params["GUID_TIMEOUT"] if self.dialect.name == "ardupilot" and not pos else math.inf
        return Target(
            position, tuple(v[0:2]) if vel else None, tuple(a[0:2]) if acc else None,
            yaw=yaw, yaw_rate=yaw_rate, t=t, expires_s=expires,
        )  # fmt: skip

    def _guided_item(self, msg, t: float) -> None:
        """ArduPilot's guided MISSION_ITEM: current = 2 flies there, 3 changes the altitude only."""
        item = MissionItem.of(msg)
        north, east, altitude = item.ned()
        to = (msg.get_srcSystem(), msg.get_srcComponent())
        if msg.current == 3:
            north, east = self.here()[0:2]
        if item.frame not in GLOBAL_FRAMES + LOCAL_FRAMES or check(item) != mavlink.MAV_MISSION_ACCEPTED:
            self.replies.append(mavlink.MAVLink_mission_ack_message(*to, mavlink.MAV_MISSION_INVALID, 0))
            return
        result, text = self.go_to_command(north, east, altitude, t, math.nan, math.nan, "guided go-to")
        ok = result == mavlink.MAV_RESULT_ACCEPTED
        self.replies.append(mavlink.MAVLink_mission_ack_message(*to, 0 if ok else mavlink.MAV_MISSION_ERROR, 0))
        if not ok:
            self.refusals.refuse("RJ_POS", text, t)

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
                self.event(f"vertical axis: {VERTICAL_TEXT[source]}")
            if source == "climb":
                alt = self.altitude_target
                self.thrust_climb = (alt.h if alt is not None and alt.h is not None else self.hold_altitude, t)
            self.vertical = source
        alt = self.altitude_target
        if source == "altitude":
            if alt.rate_only:  # the altitude moves at the rate asked, and stops at the fence
                lo, hi = self.params["FENCE_ALT_MIN"], self.params["FENCE_ALT_MAX"]
                alt.h = min(max(alt.h + alt.dh / self.rate_hz, lo), hi)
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
        self._nav_setpoint(sp, t, x)
        if self.climb is not None:
            start, target, t0 = self.climb
            speed = self.params["TKOFF_SPEED"]
            h = start + speed * (t - t0)
            if h >= target:
                self.climb = None
                self.hold_altitude = target
                if self.nav.target is not None and self.nav.target.altitude is not None:
                    self.nav.target.altitude = target  # the hold goes on up there
                self.event(f"takeoff complete at {target:g} m")
                sp[10] = target
            else:
                sp[10], sp[11] = h, speed
        if self.land_start is not None:
            start, t0 = self.land_start
            speed = self.params["LAND_SPEED"]
            sp[10] = max(start - speed * (t - t0), -1.0)
            sp[11] = -speed if sp[10] > -1.0 else 0.0
        return sp
