"""A MAVProxy module that drives headless MAVProxy against fc for tests/test_clients.py.

Loaded with ``mavproxy.py --non-interactive --cmd "module load mavproxy_quadsitl_probe"`` (this
folder on PYTHONPATH). It types MAVProxy's own commands, as a user would, one step at a time, and
prints one ``PROBE`` line per step for the test to read: the parameters listed (and how long
after the first heartbeat), ``param show FC_CTRL``, ``bat`` (its battery module's report, once a
BATTERY_STATUS came), ``status GLOBAL_POSITION_INT`` (the position its map draws, once one came:
a profile with a GPS), ``status EKF_STATUS_REPORT`` (fc's EKF as ArduPilot reports it, once one
came with the attitude and velocities: a sensing profile, aligned), ``mode GUIDED``, ``arm throttle``,
``disarm``, then ``PROBE done``. With ``QUADSITL_PROBE_SET="NAME VALUE"`` in the environment, it
types ``param set NAME VALUE`` while armed and waits for fc's PARAM_VALUE before it disarms.
"""

from __future__ import annotations

import os
import time

from MAVProxy.modules.lib import mp_module
from pymavlink import mavutil

STEP_TIMEOUT_S = 20.0
EKF_WAIT_S = 15.0
"""How long the probe waits for a converged EKF_STATUS_REPORT (then the test finds none, and fails)."""


class QuadsitlProbe(mp_module.MPModule):
    def __init__(self, mpstate) -> None:
        super().__init__(mpstate, "quadsitl_probe", "drives a quadsitl test")
        self.first_heartbeat: float | None = None
        self.param_count: int | None = None
        self.step = "wait params"
        self.step_t = time.monotonic()
        self.armed = False
        self.mode: int | None = None
        self.to_set = os.environ.get("QUADSITL_PROBE_SET", "").split()
        self.param_values: dict[str, float] = {}
        self.battery_seen = False
        self.position_seen = False
        self.ekf_seen = False
        self.arm_tried = 0.0

    def say(self, text: str) -> None:
        print(f"PROBE {text}", flush=True)

    def command(self, line: str) -> None:
        self.mpstate.functions.process_stdin(line)

    def next(self, step: str) -> None:
        self.step = step
        self.step_t = time.monotonic()

    def mavlink_packet(self, m) -> None:
        kind = m.get_type()
        if kind == "HEARTBEAT" and m.get_srcSystem() == 1 and m.type != mavutil.mavlink.MAV_TYPE_GCS:
            if self.first_heartbeat is None:
                self.first_heartbeat = time.monotonic()
            self.armed = bool(m.base_mode & mavutil.mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            self.mode = m.custom_mode
        elif kind == "PARAM_VALUE":
            self.param_count = m.param_count
            self.param_values[m.param_id] = m.param_value
        elif kind == "STATUSTEXT":
            self.say(f"statustext {m.text}")
        elif kind == "BATTERY_STATUS":
            self.battery_seen = True
        elif kind == "GLOBAL_POSITION_INT":
            self.position_seen = True
        elif kind == "EKF_STATUS_REPORT" and m.flags & 0b111 == 0b111:
            # a report once fc's EKF has its attitude and velocities: before, it is aligning (flags 0),
            # and a loaded machine brings the parameters in before the plant connects
            self.ekf_seen = True

    def idle_task(self) -> None:
        now = time.monotonic()
        if now - self.step_t > STEP_TIMEOUT_S:
            self.say(f"timeout in step '{self.step}'")
            self.next("done")
        if self.step == "wait params":
            have = len(self.mav_param)
            if self.first_heartbeat is not None and self.param_count and have >= self.param_count:
                self.say(f"params {have} of {self.param_count} in {now - self.first_heartbeat:.2f} s")
                self.command("param show FC_CTRL")
                self.next("battery")
        elif self.step == "battery" and self.battery_seen:
            self.command("bat")
            self.next("position")
        elif self.step == "position" and (self.position_seen or now - self.step_t > 3.0):
            if self.position_seen:
                self.command("status GLOBAL_POSITION_INT")
            self.next("ekf")
        elif self.step == "ekf" and (self.ekf_seen or now - self.step_t > EKF_WAIT_S):
            if self.ekf_seen:
                self.command("status EKF_STATUS_REPORT")
            self.next("guided")
        elif self.step == "guided" and now - self.step_t > 0.5:
            self.command("mode GUIDED")
            self.next("wait guided")
        elif self.step == "wait guided" and self.mode == 4:
            self.say("mode GUIDED")
            self.command("arm throttle")
            self.arm_tried = now
            self.next("wait armed")
        elif self.step == "wait armed" and not self.armed and now - self.arm_tried > 2.0:
            self.command("arm throttle")  # a pre-arm check may still fail while the estimator settles
            self.arm_tried = now
        elif self.step == "wait armed" and self.armed:
            self.say("armed")
            if self.to_set:
                name, value = self.to_set
                self.param_values.pop(name, None)
                self.command(f"param set {name} {value}")
                self.next("wait set")
            else:
                self.command("disarm")
                self.next("wait disarmed")
        elif self.step == "wait set" and self.to_set[0] in self.param_values:
            name = self.to_set[0]
            self.say(f"set {name} {self.param_values[name]:g} armed {self.armed}")
            self.command("disarm")
            self.next("wait disarmed")
        elif self.step == "wait disarmed" and not self.armed:
            self.say("disarmed")
            self.next("done")
        elif self.step == "done":
            self.say("done")
            self.next("finished")


def init(mpstate):
    return QuadsitlProbe(mpstate)
