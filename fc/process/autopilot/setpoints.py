"""Setpoints from a ground station (SET_ATTITUDE_TARGET, SET_POSITION_TARGET_LOCAL_NED and
_GLOBAL_INT, ArduPilot's guided MISSION_ITEM): what each stream asks for, and what of it a
setpoint mode flies."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from fc.control.envelope import BODY_RATE_MAX_RADPS, VERTICAL_ACCEL_MAX_MPS2
from fc.model.frames import GPS_ORIGIN, geodetic_to_ned, quat_to_euler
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

if TYPE_CHECKING:
    from fc.process.autopilot.core import Autopilot

VERTICAL_TEXT = {
    "altitude": "altitude setpoints",
    "climb": "SET_ATTITUDE_TARGET thrust as a climb rate (0.5 holds)",
    "thrust": "SET_ATTITUDE_TARGET thrust as collective thrust",
    "hold": "holding the altitude",
}
STREAMED_VERTICAL = ("altitude", "climb", "thrust")
"""The vertical axis's sources that a stream commands (not the held altitude, nor a takeoff)."""


class Setpoints:
    """A part of ``Autopilot`` (fc.process.autopilot.core) with its own memory: the newest target
    of each stream (attitude, altitude, horizontal), whether a stream flies the setpoint mode,
    and what commands its vertical axis. It reads the vehicle through the autopilot (its mode,
    dialect, parameters, estimate), refuses through its refusals, and hands a guided go-to to its
    ``go_to_command``."""

    def __init__(self, autopilot: Autopilot) -> None:
        self.ap = autopilot
        self.attitude: AttitudeTarget | None = None
        self.altitude: AltitudeTarget | None = None
        self.horizontal: Target | None = None  # GUIDED's own target, flown by the position loop
        self.stream_seen = False  # a stream flies the setpoint mode: its silence is a failsafe
        self.vertical = ""  # what commands the vertical axis in a setpoint mode (VERTICAL_TEXT)
        self.thrust_climb: tuple[float, float] | None = None  # (altitude target, time) of a climb-rate thrust

    def handlers(self) -> dict[str, Callable]:
        """The messages this part answers, by MAVLink name."""
        return {
            "SET_ATTITUDE_TARGET": self.on_set_attitude_target,
            "SET_POSITION_TARGET_LOCAL_NED": self.on_set_position_target_local_ned,
            "SET_POSITION_TARGET_GLOBAL_INT": self.on_set_position_target_global_int,
        }

    # -- what the streams asked for ------------------------------------------------------------

    def last_t(self) -> float:
        """When the newest target of any stream came (-inf: none)."""
        return max((s.t for s in (self.attitude, self.altitude, self.horizontal) if s is not None), default=-math.inf)

    def mode_changed(self, keep: bool) -> None:
        """A mode starts. ``keep``: the targets streamed before fly on (PX4's OFFBOARD, which a
        script enters while it streams); otherwise they are dropped."""
        if not keep:
            self.attitude = self.altitude = self.horizontal = None
        self.stream_seen = self.last_t() > -math.inf
        self.vertical = ""
        self.thrust_climb = None

    def drop(self) -> None:
        """Every target dropped: a command flies the vehicle now (a go-to)."""
        self.attitude = self.altitude = self.horizontal = None
        self.stream_seen = False

    def drop_altitude(self) -> None:
        """The altitude target dropped: a takeoff climbs now."""
        self.altitude = None

    def drop_horizontal(self) -> None:
        """The horizontal target dropped: a velocity target went silent (GUID_TIMEOUT)."""
        self.horizontal = None

    def shift(self, north: float, east: float) -> None:
        """The estimate's position jumped (an EKF reset): the horizontal target's place moves with it."""
        if self.horizontal is not None and self.horizontal.position is not None:
            n, e = self.horizontal.position
            self.horizontal.position = (n + north, e + east)

    def horizontal_source(self) -> str:
        """What flies the horizontal in GUIDED: the newest of an attitude target and a position
        target, or the navigator (a hold, a go-to)."""
        att, hor = self.attitude, self.horizontal
        if att is not None and (hor is None or att.t > hor.t):
            return "attitude"
        return "target" if hor is not None else "navigator"

    @property
    def streamed_vertical(self) -> bool:
        """Whether a stream commands the vertical axis (so a navigator's altitude does not)."""
        return self.vertical in STREAMED_VERTICAL

    def _setpoint_mode(self, kind: str, t: float) -> bool:
        """Whether a setpoint is taken now. PX4's dialect takes them in any mode and keeps them
        (a script streams before it asks for OFFBOARD, which PX4 refuses without a stream);
        ArduCopter's refuses them outside GUIDED, counted."""
        ap = self.ap
        if ap.mode in SETPOINT_MODES or ap.dialect.name == "px4":
            return True
        ap.refusals.refuse("RJ_MODE", f"{kind} ignored: mode {MODE_NAMES[ap.mode]}, setpoints need GUIDED", t)
        return False

    def on_set_attitude_target(self, msg, t: float) -> None:
        ap = self.ap
        if not ap.for_us(msg) or not self._setpoint_mode("SET_ATTITUDE_TARGET", t):
            return
        mask = int(msg.type_mask)
        q = np.array(msg.q, dtype=float)
        rates = np.array([msg.body_roll_rate, msg.body_pitch_rate, msg.body_yaw_rate], dtype=float)
        if not mask & ATT_IGNORE_ATTITUDE:
            n = math.sqrt(sum(v * v for v in msg.q))  # inf or NaN when a component is
            if not abs(n - 1.0) <= 1e-3:  # written so that NaN is refused too
                text = f"SET_ATTITUDE_TARGET ignored: |q| = {n:.4g}, not a unit quaternion"
                ap.refusals.refuse("RJ_ATT_Q", text, t)
                return
            q /= n
        used = [not mask & bit for bit in (ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE)]
        if any(u and not abs(w) <= BODY_RATE_MAX_RADPS for u, w in zip(used, rates, strict=True)):
            text = f"SET_ATTITUDE_TARGET ignored: body rates must be finite, within {BODY_RATE_MAX_RADPS:g} rad/s"
            ap.refusals.refuse("RJ_ATT_W", text, t)
            return
        thrust = None if mask & ATT_IGNORE_THRUST else float(msg.thrust)
        if thrust is not None and not 0.0 <= thrust <= 1.0:  # NaN fails this too
            ap.refusals.refuse("RJ_ATT_T", f"SET_ATTITUDE_TARGET ignored: thrust {thrust:g} is not within [0, 1]", t)
            return
        direct = ap.dialect.thrust_is_thrust(int(ap.params["GUID_OPTIONS"]))
        self.attitude = AttitudeTarget(q, rates, mask, t, thrust, direct)
        self.stream_seen = ap.mode in SETPOINT_MODES

    def on_set_position_target_local_ned(self, msg, t: float) -> None:
        ap = self.ap
        kind = "SET_POSITION_TARGET_LOCAL_NED"
        if not ap.for_us(msg) or not self._setpoint_mode(kind, t):
            return
        frame = int(msg.coordinate_frame)
        if frame not in LOCAL_FRAMES:
            ap.refusals.refuse("RJ_POS", f"{kind} ignored: frame {frame} is not a local frame", t)
            return
        here = ap.state()
        yaw = quat_to_euler(here[6:10])[2] if here is not None else 0.0
        ned = (0.0, 0.0, 0.0) if here is None else (float(here[0]), float(here[1]), float(here[2]))
        north, east, down = local_to_ned(frame, msg.x, msg.y, msg.z, ned, yaw)
        vn, ve = velocity_to_ned(frame, msg.vx, msg.vy, yaw)
        an, ae = velocity_to_ned(frame, msg.afx, msg.afy, yaw)
        self._position_target(kind, msg, t, (north, east, down), (vn, ve, msg.vz), (an, ae, msg.afz))

    def on_set_position_target_global_int(self, msg, t: float) -> None:
        ap = self.ap
        kind = "SET_POSITION_TARGET_GLOBAL_INT"
        if not ap.for_us(msg) or not self._setpoint_mode(kind, t):
            return
        frame = int(msg.coordinate_frame)
        if frame not in GLOBAL_FRAMES:
            ap.refusals.refuse("RJ_POS", f"{kind} ignored: frame {frame} is not a global frame", t)
            return
        lat, lon = msg.lat_int * 1e-7, msg.lon_int * 1e-7
        if abs(lat) > 90.0 or abs(lon) > 180.0:
            ap.refusals.refuse("RJ_POS", f"{kind} ignored: latitude {lat:g}, longitude {lon:g} is no place", t)
            return
        north, east, _ = geodetic_to_ned(lat, lon, 0.0)
        altitude = msg.alt - GPS_ORIGIN[2] if frame in GLOBAL_AMSL else msg.alt
        self._position_target(kind, msg, t, (north, east, -altitude), (msg.vx, msg.vy, msg.vz),
                              (msg.afx, msg.afy, msg.afz))  # fmt: skip

    def _position_target(self, kind: str, msg, t: float, p: tuple, v: tuple, a: tuple) -> None:
        """A position target in NED (the frame already applied): its vertical part as the altitude
        setpoint it has always been, its horizontal part for the position loop (GUIDED, OFFBOARD)."""
        ap = self.ap
        m = int(msg.type_mask)
        used = [not m & POS_IGNORE_Z, not m & POS_IGNORE_VZ, not m & POS_IGNORE_AZ]
        bounds = (math.inf, ap.params["ALT_VEL_MAX"], VERTICAL_ACCEL_MAX_MPS2)
        if any(u and not abs(x) <= b for u, x, b in zip(used, (p[2], v[2], a[2]), bounds, strict=True)):
            ap.refusals.refuse(
                "RJ_ALT",
                f"{kind} ignored: z, vz, afz must be finite, |vz| <= ALT_VEL_MAX"
                f" ({bounds[1]:g} m/s), |afz| <= {bounds[2]:g} m/s^2",
                t,
            )
            return
        horizontal = self._horizontal_of(kind, m, p, v, a, t, msg)
        if horizontal is False:
            return
        outside = ap.fence_refusal(-p[2]) if used[0] else None
        if outside:
            ap.refusals.refuse("RJ_FENCE", f"altitude setpoint refused: {outside}", t)
            return
        if any(used):
            h = -p[2] if used[0] else (self.altitude.h if self.altitude else ap.hold_altitude)
            if not used[0] and used[1]:  # a climb rate alone: flown from the altitude it has reached
                last = self.altitude
                h = last.h if last is not None and last.rate_only else ap.altitude()
            ap.stop_takeoff()
            self.altitude = AltitudeTarget(h, -v[2] if used[1] else 0.0, -a[2] if used[2] else 0.0, t,
                                                  rate_only=not used[0] and used[1])  # fmt: skip
        if horizontal is not None:
            self.horizontal = horizontal
            self.attitude = None
        # ArduCopter's horizontal targets hold until replaced (a velocity stops after GUID_TIMEOUT);
        # a stream that stops is a failsafe only for attitude, vertical-only and PX4's offboard targets
        one_shot = horizontal is not None and ap.dialect.name == "ardupilot"
        self.stream_seen = ap.mode in SETPOINT_MODES and not one_shot

    def _horizontal_of(self, kind: str, m: int, p: tuple, v: tuple, a: tuple, t: float, msg):
        """The horizontal target of a type mask: None (vertical only), False (refused, counted),
        or a ``Target``. Yaw and yaw rate ride on it."""
        ap = self.ap
        pos = names_place(m)
        vel = not m & (POS_IGNORE_VX | POS_IGNORE_VY)
        acc = not m & (POS_IGNORE_AX | POS_IGNORE_AY)
        yaw = None if m & POS_IGNORE_YAW else float(msg.yaw)
        yaw_rate = None if m & POS_IGNORE_YAW_RATE else float(msg.yaw_rate)
        if not (pos or vel or acc):
            if yaw is None and yaw_rate is None:
                return None
            if ap.mode == GUIDED_NOGPS:
                return None
        if ap.mode == GUIDED_NOGPS and (pos or vel or acc):
            ap.refusals.refuse("RJ_POS", f"{kind} ignored: GUIDED_NOGPS flies no horizontal target", t)
            return False
        why = ap.position_refusal(kind)
        if why:
            ap.refusals.refuse("RJ_POS", f"{kind} ignored: {why}", t)
            return False
        checks = (
            (pos, p[0:2], POSITION_LIMIT_M, "x, y"),
            (vel, v[0:2], ap.params["MPC_XY_VEL_MAX"], "vx, vy"),
            (acc, a[0:2], math.inf, "afx, afy"),
        )
        for on, values, bound, names in checks:
            if on and not all(abs(x) <= bound for x in values):
                ap.refusals.refuse("RJ_POS", f"{kind} ignored: {names} must be finite and within {bound:g}", t)
                return False
        if acc and math.hypot(*a[0:2]) > ap.navigation.position_loop.a_tilt_max:
            limit = ap.navigation.position_loop.a_tilt_max
            ap.refusals.refuse("RJ_POS", f"{kind} ignored: afx, afy above {limit:.1f} m/s^2 (MPC_TILTMAX_AIR)", t)
            return False
        if (yaw is not None and not abs(yaw) <= 2 * math.pi) or (yaw_rate is not None and not abs(yaw_rate) <= 10.0):
            ap.refusals.refuse("RJ_POS", f"{kind} ignored: yaw within 2 pi rad, yaw rate within 10 rad/s", t)
            return False
        if pos:
            outside = ap.navigation.beyond_fence(p[0], p[1])  # finite already; the altitude is checked with z
            if outside:
                ap.refusals.refuse("RJ_FENCE", f"{kind} refused: {outside}", t)
                return False
        position = (p[0], p[1]) if pos else None
        expires = ap.params["GUID_TIMEOUT"] if ap.dialect.name == "ardupilot" and not pos else math.inf
        return Target(
            position, tuple(v[0:2]) if vel else None, tuple(a[0:2]) if acc else None,
            yaw=yaw, yaw_rate=yaw_rate, t=t, expires_s=expires,
        )  # fmt: skip

    def guided_item(self, msg, t: float) -> None:
        """ArduPilot's guided MISSION_ITEM: current = 2 flies there, 3 changes the altitude only."""
        ap = self.ap
        item = MissionItem.of(msg)
        north, east, altitude = item.ned()
        to = (msg.get_srcSystem(), msg.get_srcComponent())
        if msg.current == 3:
            north, east = ap.here()[0:2]
        if item.frame not in GLOBAL_FRAMES + LOCAL_FRAMES or check(item) != mavlink.MAV_MISSION_ACCEPTED:
            ap.replies.append(mavlink.MAVLink_mission_ack_message(*to, mavlink.MAV_MISSION_INVALID, 0))
            return
        result, text = ap.navigation.go_to_command(north, east, altitude, t, math.nan, math.nan, "guided go-to")
        ok = result == mavlink.MAV_RESULT_ACCEPTED
        ap.replies.append(mavlink.MAVLink_mission_ack_message(*to, 0 if ok else mavlink.MAV_MISSION_ERROR, 0))
        if not ok:
            ap.refusals.refuse("RJ_POS", text, t)

    def _vertical_source(self, t: float) -> str:
        """What commands the vertical axis in a setpoint mode, by one rule: a takeoff while it
        climbs; else an altitude setpoint stream while it is fresh (within FS_SP_TIMEOUT); else a
        SET_ATTITUDE_TARGET thrust field, in its link's meaning; else the held altitude."""
        ap = self.ap
        if ap.climb is not None:
            return "takeoff"
        alt, att = self.altitude, self.attitude
        if alt is not None and t - alt.t <= ap.params["FS_SP_TIMEOUT"]:
            return "altitude"
        if att is not None and att.thrust is not None:
            return "thrust" if att.thrust_is_thrust else "climb"
        return "hold"

    def _vertical(self, sp: np.ndarray, t: float, x: np.ndarray) -> float | None:
        """The vertical axis of ``_vertical_source`` in ``sp``; a direct collective thrust (N), or None."""
        ap = self.ap
        source = self._vertical_source(t)
        if source != self.vertical:
            if source in VERTICAL_TEXT and (self.vertical or source != "hold"):  # when it changes, or starts streamed
                ap.event(f"vertical axis: {VERTICAL_TEXT[source]}")
            if source == "climb":
                alt = self.altitude
                self.thrust_climb = (alt.h if alt is not None and alt.h is not None else ap.hold_altitude, t)
            self.vertical = source
        alt = self.altitude
        if source == "altitude":
            if alt.rate_only:  # the altitude moves at the rate asked, and stops at the fence
                lo, hi = ap.params["FENCE_ALT_MIN"], ap.params["FENCE_ALT_MAX"]
                alt.h = min(max(alt.h + alt.dh / ap.rate_hz, lo), hi)
            if alt.h is not None:
                sp[10] = alt.h
            sp[11], sp[12] = alt.dh, alt.ddh
        elif source == "climb":  # ArduCopter's: 0.5 holds, 0 and 1 descend and climb at ALT_VEL_MAX
            rate = (self.attitude.thrust - 0.5) * 2.0 * ap.params["ALT_VEL_MAX"]
            h0, t0 = self.thrust_climb
            lo, hi = ap.params["FENCE_ALT_MIN"], ap.params["FENCE_ALT_MAX"]
            h = min(max(h0 + rate * (t - t0), lo), hi)  # a climb rate stops at the fence
            self.thrust_climb = (h, t)
            sp[10], sp[11] = h, rate if lo < h < hi else 0.0
        elif source == "thrust":  # the script flies the collective; the law keeps the attitude
            sp[10], sp[11] = -x[2], -x[5]
            return self.attitude.thrust * ap.vehicle.thrust_max
        elif alt is not None and alt.h is not None:  # a stale altitude stream: its last altitude
            sp[10] = alt.h
        return None

    def fly(self, sp: np.ndarray, t: float, x: np.ndarray) -> float | None:
        """What the streams ask for, in ``sp`` (the hold's setpoint of a setpoint mode): the
        attitude target's quaternion and body rates, and the vertical axis of ``_vertical_source``.
        Returns the direct collective thrust (N) of this tick, or None."""
        att = self.attitude
        if att is not None:
            if not att.mask & ATT_IGNORE_ATTITUDE:
                sp[0:4] = att.q
            for i, bit in enumerate((ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE)):
                if not att.mask & bit:
                    sp[4 + i] = att.rates[i]
        return self._vertical(sp, t, x)
