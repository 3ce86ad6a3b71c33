"""The ground station's ``Vehicle``, connected in memory to fc's autopilot and sitl's plant in
this process (``sitl.inprocess``) instead of over UDP.

What the ground station sends is packed by pymavlink, parsed again and handled by the autopilot at
the current vehicle time; what the autopilot sends is packed as fc packs it and parsed as a ground
station parses it. Waiting is in vehicle time: ``pump(seconds)`` flies ``seconds`` of it. So
``gcs fly``'s own sequence (arm, take off, settle, stream the scenario, judge the telemetry) runs
unchanged, deterministically, with no wire in between: this is ``gcs sim --profile``.
"""

from __future__ import annotations

from collections import deque

from pymavlink.dialects.v20 import common as mavlink

from fc.process.autopilot import COMPONENT_ID, SYSTEM_ID
from groundstation.link.client import Vehicle, VehicleError, is_vehicle_heartbeat
from sitl.inprocess import InProcessVehicle

GCS_SYSTEM, GCS_COMPONENT = 255, 190
"""The ids ``groundstation.link.client.Vehicle`` sends with."""
HEARTBEAT_PERIOD_S = 0.5
BOOT_LIMIT_S = 10.0
"""Vehicle seconds to wait for the autopilot's first ready heartbeat."""


class _ToAutopilot:
    """The ground station's "socket": every packet it writes is parsed and handled at once."""

    def __init__(self, core: InProcessVehicle) -> None:
        self.core = core
        self.parser = mavlink.MAVLink(None)
        self.parser.robust_parsing = True

    def write(self, data: bytes) -> None:
        for msg in self.parser.parse_buffer(data) or []:
            self.core.autopilot.handle(msg, self.core.t)


class _Connection:
    """What ``Vehicle`` uses of a pymavlink connection."""

    def __init__(self, core: InProcessVehicle) -> None:
        self.mav = mavlink.MAVLink(_ToAutopilot(core), srcSystem=GCS_SYSTEM, srcComponent=GCS_COMPONENT)
        self.target_system = SYSTEM_ID
        self.target_component = COMPONENT_ID


class SimulatedVehicle(Vehicle):
    """A ``Vehicle`` whose other end is ``core``, flown frame by frame as the client waits."""

    def __init__(self, core: InProcessVehicle) -> None:
        self.core = core
        self.conn = _Connection(core)
        self._start_session()  # never asked for TIMESYNC in memory: nothing is held
        self._inbox: deque = deque()
        self._packer = mavlink.MAVLink(None, srcSystem=SYSTEM_ID, srcComponent=COMPONENT_ID)
        self._parser = mavlink.MAVLink(None)
        core.on_send = self._deliver
        heartbeat = self.pump(
            BOOT_LIMIT_S, "HEARTBEAT", lambda m: is_vehicle_heartbeat(m) and m.system_status != mavlink.MAV_STATE_BOOT
        )
        if heartbeat is None:
            raise VehicleError(f"the simulated vehicle did not become ready within {BOOT_LIMIT_S:g} s")
        self.heartbeat = heartbeat

    def _deliver(self, messages: list) -> None:
        data = b"".join(m.pack(self._packer) for m in messages)
        self._inbox.extend(self._parser.parse_buffer(data) or [])

    def keepalive(self, now: bool = False) -> None:
        """A GCS heartbeat every 0.5 s of vehicle time (wall time plays no part in memory)."""
        t = self.core.t
        if now or t - self._last_heartbeat_vehicle >= HEARTBEAT_PERIOD_S:
            self.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            self._last_heartbeat_vehicle = t

    def pump(self, seconds: float, kind: str | None = None, condition=None):
        """Fly up to ``seconds`` of vehicle time; return the first ``kind`` message meeting ``condition``."""
        end = self.core.t + seconds
        while True:
            while self._inbox:
                m = self._inbox.popleft()
                self._take(m)
                if kind is not None and m.get_type() == kind and (condition is None or condition(m)):
                    return m
            if self.core.t >= end - 1e-9:
                return None
            self.keepalive()
            self.core.step()

    def latest(self, kind: str, timeout: float = 2.0):
        """The next ``kind`` message, or a newer one already delivered with it."""
        m = self.pump(timeout, kind)
        while m is not None and self._inbox:
            queued = self._inbox.popleft()
            self._take(queued)
            if queued.get_type() == kind:
                m = queued
        return m
