"""``gcs replay FILE.tlog --refly``: fly the setpoints a tlog recorded again, against a running fc
(another controller, other gains, another profile), and judge both flights the same way.

The setpoints are the ground station's own SET_ATTITUDE_TARGET and SET_POSITION_TARGET_LOCAL_NED
in the log (``gcs fly --tlog`` and ``fc --tlog`` both keep them), held between messages, at the
recorded pace. They are flown through ``groundstation.link.fly`` as a scenario would be: arm, take
off to the first altitude target, settle, stream them, land. Both flights are judged by
``groundstation.link.tlog.flight_report`` over their setpoint windows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fc.model.signals import SETPOINT_SIZE
from fc.process.autopilot import (
    ATT_IGNORE_ATTITUDE,
    ATT_IGNORE_PITCH_RATE,
    ATT_IGNORE_ROLL_RATE,
    ATT_IGNORE_YAW_RATE,
    POS_IGNORE_AZ,
    POS_IGNORE_VZ,
    POS_IGNORE_Z,
)
from groundstation.link.tlog import flight_report


@dataclass(frozen=True)
class RecordedSetpoints:
    """A tlog's setpoints as ``groundstation.link.fly`` flies a scenario: ``setpoints(rate)`` is the
    (n, 13) table of what was held at each tick, from the first setpoint on."""

    name: str
    times: np.ndarray  # s from the first setpoint (unix time of the recording)
    table: np.ndarray  # (len(times), 13): what was held from that time on
    window: tuple[float, float]  # the vehicle time the setpoints covered, in the recorded flight

    @property
    def duration(self) -> float:
        return float(self.times[-1]) if len(self.times) else 0.0

    @property
    def initial_altitude(self) -> float:
        return float(self.table[0, 10])

    flies_position = False  # what a ground station held: attitude and altitude, as gcs fly sends them

    def setpoint_before(self) -> tuple[np.ndarray, tuple[float, float]]:
        """What is held before the setpoints start: the first one held (``Scenario``'s method)."""
        return self.table[0], (0.0, 0.0)

    def setpoints(self, rate_hz: float) -> np.ndarray:
        t = np.arange(int(self.duration * rate_hz) + 1) / rate_hz
        idx = np.clip(np.searchsorted(self.times, t, side="right") - 1, 0, len(self.times) - 1)
        return self.table[idx]


def recorded_setpoints(messages: list, name: str) -> RecordedSetpoints:
    """The ground station's setpoints in a tlog's ``(unix time, message)`` records."""
    sp = np.zeros(SETPOINT_SIZE)
    sp[0] = 1.0
    altitude_seen = False
    times, rows = [], []
    vehicle_t = None
    first_vehicle_t = last_vehicle_t = None
    for stamp, m in messages:
        kind = m.get_type()
        if kind == "ATTITUDE" and m.get_srcComponent() == 1:
            vehicle_t = m.time_boot_ms * 1e-3
            continue
        if m.get_srcComponent() == 1 or kind not in ("SET_ATTITUDE_TARGET", "SET_POSITION_TARGET_LOCAL_NED"):
            continue
        if kind == "SET_ATTITUDE_TARGET":
            mask = m.type_mask
            if not mask & ATT_IGNORE_ATTITUDE:
                sp[0:4] = m.q
            for i, (bit, rate) in enumerate(
                zip((ATT_IGNORE_ROLL_RATE, ATT_IGNORE_PITCH_RATE, ATT_IGNORE_YAW_RATE),
                    (m.body_roll_rate, m.body_pitch_rate, m.body_yaw_rate), strict=True)
            ):  # fmt: skip
                sp[4 + i] = 0.0 if mask & bit else rate
        else:
            mask = m.type_mask
            if not mask & POS_IGNORE_Z:
                sp[10] = -m.z
                altitude_seen = True
            sp[11] = 0.0 if mask & POS_IGNORE_VZ else -m.vz
            sp[12] = 0.0 if mask & POS_IGNORE_AZ else -m.afz
        if not altitude_seen:
            continue  # the flight is replayed from its first altitude target on
        times.append(stamp)
        rows.append(sp.copy())
        if vehicle_t is not None:
            first_vehicle_t = vehicle_t if first_vehicle_t is None else first_vehicle_t
            last_vehicle_t = vehicle_t
    if len(times) < 2 or first_vehicle_t is None:
        raise ValueError("the tlog holds no ground-station setpoints to fly again (SET_POSITION_TARGET_LOCAL_NED)")
    t = np.array(times) - times[0]
    return RecordedSetpoints(name, t, np.array(rows), (first_vehicle_t, last_vehicle_t))


def refly(v, messages: list, name: str, say=print) -> tuple[dict, dict]:
    """Fly a tlog's setpoints again on vehicle ``v``; the (recorded, new) flight reports."""
    from groundstation.link.fly import fly_scenario

    recorded = recorded_setpoints(messages, name)
    before = flight_report(messages, recorded.window)
    after = fly_scenario(v, recorded, start_altitude=recorded.initial_altitude, say=say)
    return before, after
