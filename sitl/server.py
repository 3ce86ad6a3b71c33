"""The plant process: physics, sensors and motor timing behind the HIL MAVLink messages.

sitl -> fc, one datagram per IMU frame: ODOMETRY (the truth, world NED, float precision) then
HIL_SENSOR (gyro, accel, mag, baro, with ``fields_updated``). fc -> sitl: HIL_ACTUATOR_CONTROLS,
``controls[0..3]`` = rotor speed command / rotor_max, armed in ``mode``, lockstep in ``flags``.

- Lockstep: ``time_usec`` of the frames is the clock. sitl sends frame k and waits for the reply
  that echoes its ``time_usec``; only then it steps. A lost datagram (either way) is repaired by
  resending frame k after ``RESEND_S``; fc answers a repeated frame with its previous reply.
- Real time: sitl steps on the wall clock (times ``speedup``) and uses the newest command.
"""

from __future__ import annotations

import gc
import math
import select
import time
from collections import deque
from collections.abc import Callable

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from fc.model.battery import Battery, BatteryParams
from fc.model.frames import ned_to_geodetic
from fc.model.signals import hover_state
from fc.model.vehicle import P_WIND_D, P_WIND_N, VehicleParams
from fc.process.link import LOCKSTEP_SPIN_S, UdpLink, wait_readable
from fc.process.power import BatteryReading, battery_status
from fc.process.profiles import Profile
from sitl.faults import FaultyLink, LinkFaults
from sitl.plant import EVENT_GROUND_CONTACT, Plant, body_derivative
from sitl.sensor_faults import SensorFaults
from sitl.sensors import BARO_BITS, SensorModel
from sitl.wind import Wind

RESEND_S = 0.05
FC_SILENT_EXIT_S = 10.0
LOCKSTEP_FLAG = 1  # HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP
ARMED_FLAG = mavlink.MAV_MODE_FLAG_SAFETY_ARMED


BATTERY_RATE_HZ = 10.0
"""BATTERY_STATUS on the plant link, as a power module reports."""


def battery_message(b: Battery):
    """BATTERY_STATUS of the pack, as a power module reports it (the message fc also sends on)."""
    return battery_status(BatteryReading(b.voltage_v, b.current_a, b.drawn_mah, round(b.soc * 100.0), b.params.cells))


class PlantServer:
    def __init__(
        self,
        fc_address: tuple[str, int],
        profile: Profile,
        lockstep: bool = False,
        speedup: float = 1.0,
        ground: bool = True,
        altitude: float = 0.0,
        seed: int = 0,
        log: Callable[[str], None] = print,
        vehicle: VehicleParams | None = None,
        faults: LinkFaults | None = None,
        battery: BatteryParams | None = None,
        sensor_faults: list | None = None,
    ) -> None:
        self.profile = profile
        self.lockstep = lockstep
        self.speedup = speedup
        self.log = log
        self.vehicle = (vehicle or VehicleParams()).with_overrides(motor_tau=profile.motor_tau)
        steps = profile.physics_rate_hz / profile.imu_rate_hz
        if abs(steps - round(steps)) > 1e-9 or steps < 1:
            raise ValueError(
                f"profile {profile.name}: physics rate {profile.physics_rate_hz:g} Hz must be a whole"
                f" multiple of the IMU rate {profile.imu_rate_hz:g} Hz"
            )
        self.steps = round(steps)
        self.frame_dt = 1.0 / profile.imu_rate_hz
        on_ground = ground and altitude <= 0.0
        self.plant = Plant(self.vehicle, profile.physics_rate_hz, ground=ground, state=hover_state(max(altitude, 0.0)))
        if on_ground:
            self.plant.reset(self.plant.body.copy(), rotor_speed=0.0)
        self.sensors = SensorModel(profile, self.vehicle.g, seed)
        self.sensor_faults = SensorFaults(sensor_faults or [])  # bad data on demand (--sensor-fault)
        self.battery = Battery(battery)  # drawn by the rotors (fc.model.battery); BATTERY_STATUS at 10 Hz
        self.battery_every = max(1, round(profile.imu_rate_hz / BATTERY_RATE_HZ))
        link = UdpLink(("127.0.0.1", 0), [fc_address], system=1, component=51, learn_peers=False)
        self.link: UdpLink | FaultyLink = FaultyLink(link, faults) if faults is not None and faults.any else link
        self.vp = self.vehicle.as_array()
        self.command = np.zeros(4)
        self.pending: deque[np.ndarray] = deque([np.zeros(4)] * profile.actuator_latency_frames)
        self.frame = 0
        self.stop = False
        self.ground_accel: np.ndarray | None = None  # the last frame's mean acceleration, when it touched the ground
        self.wind = Wind(seed)  # SIM_WIND_*, as fc sends them (sitl.wind)
        self._windy = False

    def frame_messages(self, time_usec: int) -> tuple:
        x = self.plant.body
        if self.ground_accel is not None:
            # the ground acted during the last frame (a touchdown's shock, the friction of a slide,
            # or holding it at rest): the accelerometer reads the frame's mean acceleration, as a real
            # IMU's delta velocity does; the forces of the rotors alone would miss what the ground did
            accel, self.ground_accel = self.ground_accel, None
        else:
            accel = body_derivative(x, self.plant.rotor_speeds, self.vp)[3:6]
            if self.plant.ground and x[2] >= 0.0 and accel[2] > 0.0:
                accel = np.zeros(3)  # resting on the ground: the ground pushes back
        s = self.sensors.measure(x, accel)
        s, x = self.sensor_faults.apply(self.frame * self.frame_dt, s, x)
        odometry = mavlink.MAVLink_odometry_message(
            time_usec,
            mavlink.MAV_FRAME_LOCAL_NED,
            mavlink.MAV_FRAME_LOCAL_NED,
            x[0],
            x[1],
            x[2],
            [float(v) for v in x[6:10]],
            x[3],
            x[4],
            x[5],
            x[10],
            x[11],
            x[12],
            [math.nan] * 21,
            [math.nan] * 21,
            0,
            mavlink.MAV_ESTIMATOR_TYPE_NAIVE,
            100,
        )
        sensor = mavlink.MAVLink_hil_sensor_message(
            time_usec,
            *s.accel,
            *s.gyro,
            *s.mag,
            s.abs_pressure,
            0.0,
            s.pressure_alt,
            s.temperature,
            s.fields_updated,
            0,
        )
        frame: tuple = (sensor,)
        if s.gps_velocity is not None:
            frame = (self._hil_gps(time_usec, s.gps_position, s.gps_velocity), *frame)
        if self.frame % self.battery_every == 0:
            frame = (battery_message(self.battery), *frame)
        # The truth goes every frame when the controller flies on it (ideal), else with the baro.
        if self.profile.truth_to_controller or s.fields_updated & BARO_BITS:
            frame = (odometry, *frame)
        return frame

    @staticmethod
    def _hil_gps(time_usec: int, position: np.ndarray, velocity: np.ndarray):
        """HIL_GPS: a 3D fix at ``position`` (NED about GPS_ORIGIN: the truth of the fix's time and its error) and the
        measured velocity. eph and epv are dilutions of precision (HDOP and VDOP x 100) of a good fix."""
        lat, lon, alt = ned_to_geodetic(float(position[0]), float(position[1]), float(position[2]))
        vn, ve, vd = (round(float(v) * 100.0) for v in velocity)
        return mavlink.MAVLink_hil_gps_message(
            time_usec,
            3,  # 3D fix
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000.0),
            80,  # eph, epv: HDOP 0.8, VDOP 1.2
            120,
            round(math.hypot(vn, ve)),
            vn,
            ve,
            vd,
            round(math.degrees(math.atan2(ve, vn)) % 360.0 * 100.0),
            12,
        )

    def handle(self, msg) -> bool:
        """A message from fc: True for the rotor command (HIL_ACTUATOR_CONTROLS, ``apply``); a
        PARAM_SET of SIM_WIND_* sets the wind (``sitl.wind``)."""
        kind = msg.get_type()
        if kind == "HIL_ACTUATOR_CONTROLS":
            self.apply(msg)
            return True
        if kind == "PARAM_SET":
            name = msg.param_id.decode() if isinstance(msg.param_id, bytes) else msg.param_id
            self.wind.set(name.rstrip("\x00"), float(msg.param_value))
        return False

    def apply(self, msg) -> None:
        """The newest rotor command (disarmed, or not finite: rotors stop)."""
        armed = bool(msg.mode & ARMED_FLAG)
        controls = np.array(msg.controls[:4], dtype=float) * self.vehicle.rotor_max
        self.latest = controls if armed and np.all(np.isfinite(controls)) else np.zeros(4)

    latest = np.zeros(4)

    def step(self) -> None:
        """One IMU frame of physics, under the command of ``actuator_latency_frames`` frames ago."""
        self.pending.append(self.latest)
        self.command = self.pending.popleft()
        before = self.plant.body[3:6].copy()
        if self._windy or not self.wind.calm:  # still air costs nothing
            air = self.wind.step(self.frame_dt)
            self.plant.set_wind(air)
            self.vp[P_WIND_N : P_WIND_D + 1] = air  # the accelerometer reads the drag of this air too
            self._windy = not self.wind.calm
        event = self.plant.step(self.command, self.steps)
        if event & EVENT_GROUND_CONTACT:
            self.ground_accel = (self.plant.body[3:6] - before) / self.frame_dt
        self.battery.step(self.plant.rotor_speeds, self.vehicle.kM, self.frame_dt)
        self.frame += 1

    def _pumped(self, timeout: float) -> float:
        """Send the delayed datagrams now due (``--delay``); how long to wait for the link at most."""
        if isinstance(self.link, FaultyLink):
            due = self.link.pump()
            if due is not None:
                return min(timeout, due)
        return timeout

    def time_usec(self) -> int:
        return round(self.frame * self.frame_dt * 1e6)

    def run(self, duration: float | None = None) -> None:
        try:
            if self.lockstep:
                self._run_lockstep(duration)
            else:
                self._run_realtime(duration)
        finally:
            self.link.close()

    def _run_lockstep(self, duration: float | None) -> None:
        last_reply = time.monotonic()
        gc.freeze()
        gc.disable()  # young objects are collected between frames, not whenever they pile up
        while not self.stop and (duration is None or self.frame * self.frame_dt < duration):
            stamp = self.time_usec()
            frame = self.frame_messages(stamp)
            self.link.send(*frame)
            sent = time.monotonic()
            replied = False
            while not replied and not self.stop:
                ready = wait_readable([self.link.sock], self._pumped(RESEND_S), spin=LOCKSTEP_SPIN_S)
                if ready:
                    for msg, _ in self.link.receive():
                        if msg.get_type() == "HIL_ACTUATOR_CONTROLS" and msg.time_usec != stamp:
                            continue  # an old frame's reply
                        if self.handle(msg):
                            replied = True
                            last_reply = time.monotonic()
                if not replied and time.monotonic() - sent >= RESEND_S:
                    if time.monotonic() - last_reply > FC_SILENT_EXIT_S:
                        self.log(f"sitl: no reply from fc for {FC_SILENT_EXIT_S:g} s; stopping")
                        return
                    self.link.send(*frame)  # the same frame again: the reply or the frame was lost
                    sent = time.monotonic()
            if replied:
                self.step()
                if gc.get_count()[0] > 2000:
                    gc.collect(0)

    def _run_realtime(self, duration: float | None) -> None:
        period = self.frame_dt / self.speedup
        start = time.monotonic()
        last_reply = start
        while not self.stop and (duration is None or self.frame * self.frame_dt < duration):
            self.link.send(*self.frame_messages(self.time_usec()))
            deadline = start + (self.frame + 1) * period
            while True:  # until the frame's wall-clock deadline, taking commands as they come
                for msg, _ in self.link.receive():
                    if self.handle(msg):
                        last_reply = time.monotonic()
                wait = deadline - time.monotonic()
                if wait <= 0:
                    break
                select.select([self.link.sock], [], [], self._pumped(wait))
            self.step()
            if time.monotonic() - last_reply > FC_SILENT_EXIT_S:
                self.log(f"sitl: no command from fc for {FC_SILENT_EXIT_S:g} s; stopping")
                return
