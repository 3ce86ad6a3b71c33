"""fc's autopilot and sitl's plant in one process, in lockstep, with a real GCS socket.

The same pieces as the ``fc`` and ``sitl`` processes (``PlantServer``'s frames and physics, the
plant link's decoding, ``Autopilot``, ``UdpLink``), without the plant link's sockets: each IMU
frame goes straight to the autopilot, and every datagram waiting on the GCS socket is read and
handled between two frames. So a test or a benchmark can throw 100,000 datagrams at the
autopilot and be sure that each one was parsed and handled, at a known vehicle time, while the
vehicle flies; over UDP to a real-time ``fc`` the kernel would drop most of a flood unread.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from fc.model.vehicle import VehicleParams
from fc.process.autopilot import Autopilot
from fc.process.dialects import DIALECTS
from fc.process.link import UdpLink
from fc.process.params import PLANT_PARAMETERS, ParamTable
from fc.process.plant_link import sensor_frames, sensor_input
from fc.process.profiles import load_profile
from sitl.server import PlantServer


class InProcessVehicle:
    """``fc`` + ``sitl`` in lockstep in this process; ``gcs_port`` is the GCS socket to write to."""

    def __init__(
        self,
        profile: str = "ideal",
        altitude: float = 0.0,
        seed: int = 0,
        params: str | ParamTable | None = None,
        vehicle: VehicleParams | None = None,
        gcs_socket: bool = True,
        dialect: str = "ardupilot",
    ) -> None:
        self.profile = load_profile(profile)
        self.lines: list[str] = []
        self.vehicle = vehicle or VehicleParams()
        self.plant = PlantServer(
            ("127.0.0.1", 9),
            self.profile,
            lockstep=True,
            altitude=altitude,
            seed=seed,
            log=self.lines.append,
            vehicle=self.vehicle,
        )
        self.plant.link.close()  # frames go straight to the autopilot
        table = params if isinstance(params, ParamTable) else ParamTable(params)
        self.dialect = DIALECTS[dialect]  # the GCS socket's: fc's GCS link's, or its offboard API link's
        self.autopilot = Autopilot(table, self.vehicle, self.profile, log=self.lines.append)
        self.gcs = UdpLink(("127.0.0.1", 0), []) if gcs_socket else None
        self.t = 0.0
        self._next_tick = 0.0
        self._plant_settings: tuple = ()
        self.sent: list = []  # every message the autopilot sent, in order
        self.on_send: Callable[[list], None] = self.sent.extend
        """Where the autopilot's messages go, a frame's worth at a time (default: ``sent``)."""
        self.on_tick: Callable[[float], None] | None = None
        """Called after each control tick with its time (a trace records the truth there)."""

    @property
    def gcs_port(self) -> int:
        if self.gcs is None:
            raise RuntimeError("this in-process vehicle has no GCS socket")
        return self.gcs.port

    @property
    def state(self) -> np.ndarray:
        """The plant's truth (fc.model.signals layout)."""
        return self.plant.plant.body

    def run(self, seconds: float, between_frames: Callable[[InProcessVehicle], None] | None = None) -> None:
        """Fly ``seconds`` of vehicle time; ``between_frames(self)`` runs before each frame's GCS
        datagrams are read (a test sends its datagrams there)."""
        end = self.t + seconds
        while self.t < end - 1e-12:
            self.step(between_frames)

    def step(self, between_frames: Callable[[InProcessVehicle], None] | None = None) -> None:
        """One IMU frame: the sensors to the autopilot, its ticks, the ground station's datagrams,
        its telemetry, then the plant's physics to the next frame."""
        ap = self.autopilot
        stamp = self.plant.time_usec()
        self.t = stamp * 1e-6
        for msg, truth, gps, battery in sensor_frames(self.plant.frame_messages(stamp)):
            ap.on_sensor(sensor_input(msg, truth, gps, self.profile, battery), self.t)
        while self.t + 1e-9 >= self._next_tick:
            ap.tick(self._next_tick)
            ap.health.record(self._next_tick, 0.0, 0.0)
            if self.on_tick is not None:
                self.on_tick(self._next_tick)
            self._next_tick += 1.0 / ap.rate_hz
        self.plant.latest = ap.command.copy() if ap.armed else np.zeros(4)
        settings = tuple(ap.params[name] for name in PLANT_PARAMETERS)
        if settings != self._plant_settings:  # the plant's parameters (SIM_WIND_*), as the plant link carries them
            for msg in ap.plant_settings():
                self.plant.handle(msg)
            self._plant_settings = settings
        if between_frames is not None:
            between_frames(self)
        if self.gcs is not None:
            self.service_gcs()
        out = ap.streams.due(self.t)
        out.extend(ap.replies)  # one link here: the answers and the events go the same way
        out.extend(ap.outbox)
        ap.replies = []
        ap.outbox = []
        if out:
            self.on_send(ap.streams.for_link(out, ap.gcs_dialect))
        self.plant.step()

    def command(self, command: int, *params: float) -> int:
        """A COMMAND_LONG handed to the autopilot now, as a ground station sends it; its result."""
        p = [*params, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0][:7]
        self.autopilot.handle(mavlink.MAVLink_command_long_message(1, 1, command, 0, *p), self.t)
        acks = [m for m in self.autopilot.replies if m.get_type() == "COMMAND_ACK" and m.command == command]
        return acks[-1].result if acks else -1

    def take_off(self, altitude: float, settle_s: float = 2.0) -> None:
        """GUIDED, armed, NAV_TAKEOFF to ``altitude`` (m), then ``settle_s`` of hover."""
        for command, params in (
            (mavlink.MAV_CMD_DO_SET_MODE, (1, 4)),
            (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1,)),
            (mavlink.MAV_CMD_NAV_TAKEOFF, (0, 0, 0, 0, 0, 0, altitude)),
        ):
            result = self.command(command, *params)
            if result != mavlink.MAV_RESULT_ACCEPTED:
                raise RuntimeError(f"command {command} refused ({result}): {self.lines[-1:]}")
        self.run(altitude / self.autopilot.params["TKOFF_SPEED"] + settle_s)

    def service_gcs(self) -> None:
        """Every datagram waiting on the GCS socket, parsed and handled now."""
        while True:
            before = self.gcs.datagrams
            for msg, _ in self.gcs.receive():
                self.autopilot.handle(msg, self.t, self.dialect)
            self.autopilot.link_errors(self.gcs, self.t)
            if self.gcs.datagrams == before:
                return

    def messages(self, kind: str) -> list:
        return [m for m in self.sent if m.get_type() == kind]

    def statustexts(self) -> list[str]:
        """Every STATUSTEXT, its MAVLink 2 chunks joined again."""
        texts: list[str] = []
        for m in self.messages("STATUSTEXT"):
            text = m.text.decode() if isinstance(m.text, bytes) else m.text
            if m.id and m.chunk_seq > 0 and texts:
                texts[-1] += text
            else:
                texts.append(text)
        return texts

    def close(self) -> None:
        if self.gcs is not None:
            self.gcs.close()
