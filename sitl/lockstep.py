"""The in-process lockstep runner: one plant, one flight-controller tick, no network.

Each control period the flight controller ticks on the plant's truth state (the ``ideal``
profile), then the plant advances ``plant_rate / control_rate`` steps under that command. The run
is deterministic and as fast as the kernels allow. A run that leaves the flight envelope stops
and says why and when; it never raises.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from fc.control.flight_controller import FlightController
from fc.model.signals import SETPOINT_SIZE, STATE_SIZE
from sitl.plant import EVENT_GROUND_CONTACT, EVENT_NOT_FINITE, EVENT_ROTOR_JUMP, Plant

TUMBLING_RATE = 60.0
"""rad/s about any axis: past it the vehicle is tumbling (the paper's manoeuvres stay under 10)."""
RUNAWAY_ALTITUDE = 100.0
"""m of altitude error past which the vehicle has run away."""
CRASH_SPEED = 2.0
"""m/s of descent at ground contact that counts as a crash (a landing is slower)."""
CHATTER_S = 0.5
"""Rotor chatter: a rotor command that jumps across a quarter of its range on most ticks (a
score that rises 1 per jumping tick and falls 1/4 per calm one, so a jump on more than 1 tick in
5) for this long. That is a sampled-data instability that the rotor limits bound: attitude can
look fine while the rotors bang between 0 and their limit, and no real motor follows. Steps
jump for a few ticks; sustained thrust saturation (a flip) does not jump at all."""


@dataclass
class FlightRecord:
    """What a run produced, sampled at every control tick (before the tick's command)."""

    t: np.ndarray  # (n,) s
    state: np.ndarray  # (n, 13) truth, fc.model.signals layout
    rotor_speeds: np.ndarray  # (n, 4) actual rotor speeds, rad/s
    command: np.ndarray  # (n, 4) commanded rotor speeds, rad/s
    setpoints: np.ndarray  # (n, 13)
    control_rate_hz: float
    plant_rate_hz: float
    wall_time_s: float
    diverged_reason: str | None = None
    diverged_at: float | None = None

    @property
    def diverged(self) -> bool:
        return self.diverged_reason is not None

    @property
    def duration_s(self) -> float:
        return float(len(self.t)) / self.control_rate_hz

    @property
    def real_time_factor(self) -> float:
        return self.duration_s / self.wall_time_s if self.wall_time_s > 0 else math.inf


def substeps(control_rate_hz: float, plant_rate_hz: float) -> int:
    """Plant steps per control period; the plant rate must be a whole multiple of the control rate."""
    ratio = plant_rate_hz / control_rate_hz
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * ratio:
        raise ValueError(
            f"plant rate {plant_rate_hz:g} Hz must be a whole multiple of the control rate"
            f" {control_rate_hz:g} Hz (e.g. --plant-rate {control_rate_hz * max(1, math.ceil(ratio)):g})"
        )
    return n


def fly(plant: Plant, fc: FlightController, setpoints: np.ndarray) -> FlightRecord:
    """Fly ``setpoints`` (n, 13), one per control tick, from the plant's current state."""
    if setpoints.ndim != 2 or setpoints.shape[1] != SETPOINT_SIZE:
        raise ValueError(f"setpoints must be (n, {SETPOINT_SIZE}), got {setpoints.shape}")
    n = setpoints.shape[0]
    steps = substeps(fc.rate_hz, plant.rate_hz)
    dt = 1.0 / fc.rate_hz
    chatter = 0.0
    chatter_limit = max(1.0, CHATTER_S * fc.rate_hz)
    states = np.empty((n, STATE_SIZE))
    rotors = np.empty((n, 4))
    commands = np.empty((n, 4))
    reason: str | None = None
    at: float | None = None
    state = plant.state
    body = plant.body
    tick = fc.tick
    step = plant.step
    isfinite = math.isfinite
    start = time.perf_counter()
    k = 0
    for k in range(n):
        t = k * dt
        states[k] = body
        rotors[k] = state[STATE_SIZE:]
        command = tick(body, setpoints[k], t)
        commands[k] = command
        if not isfinite(command[0] + command[1] + command[2] + command[3]):
            reason, at = "controller produced a non-finite rotor command", t
            break
        event = step(command, steps)
        if event:
            if event & EVENT_NOT_FINITE:
                reason, at = "state became non-finite (NaN or inf)", t + dt
                break
            if event & EVENT_GROUND_CONTACT and states[k, 5] > CRASH_SPEED:
                reason, at = f"hit the ground at {states[k, 5]:.1f} m/s", t + dt
                break
            if event & EVENT_ROTOR_JUMP:
                chatter += 1.0
                if chatter >= chatter_limit:
                    reason = (
                        "rotor chatter: rotor commands jump across their range tick after tick"
                        " (a sampled-data limit cycle that only the rotor limits bound)"
                    )
                    at = t + dt
                    break
            elif chatter > 0.0:
                chatter = max(0.0, chatter - 0.25)
        elif chatter > 0.0:
            chatter = max(0.0, chatter - 0.25)
        if abs(body[10]) > TUMBLING_RATE or abs(body[11]) > TUMBLING_RATE or abs(body[12]) > TUMBLING_RATE:
            reason, at = f"tumbling: body rate above {TUMBLING_RATE:g} rad/s", t + dt
            break
        if abs(-body[2] - setpoints[k, 10]) > RUNAWAY_ALTITUDE:
            reason, at = f"altitude ran away: more than {RUNAWAY_ALTITUDE:g} m from the setpoint", t + dt
            break
    wall = time.perf_counter() - start
    m = n if reason is None else k + 1
    return FlightRecord(
        t=np.arange(m) * dt,
        state=states[:m],
        rotor_speeds=rotors[:m],
        command=commands[:m],
        setpoints=setpoints[:m],
        control_rate_hz=fc.rate_hz,
        plant_rate_hz=plant.rate_hz,
        wall_time_s=wall,
        diverged_reason=reason,
        diverged_at=at,
    )
