"""The tick: (sensor sample, setpoint, time) -> rotor speed commands.

This object is the one piece of the flight controller that flies both in process (the lockstep
runner of ``sitl.lockstep``) and over MAVLink (the ``fc`` process): only the transport around it
differs. It owns the controller and the mixer and remembers the last command (the firmware knows
what it asked the rotors for; the gyroscopic term of Eq. (3) needs it).
"""

from __future__ import annotations

import numpy as np

from fc.control.controllers import Controller
from fc.control.envelope import CLIMB_RATE_MAX_MPS, carrot_reach, limit_climb
from fc.control.mixer import SATURATION_POLICIES, mix
from fc.model.signals import hover_state, level_setpoint
from fc.model.vehicle import VehicleParams


class FlightController:
    """A controller and a mixer at a fixed control rate.

    ``check=False`` flies a gain/rate pair that breaks the sampled-data bound: the experiments
    that show where the paper's gains fail need it; nothing else should.

    ``climb_rate_max`` (m/s) bounds how fast a far altitude target is flown (``fc.control.envelope``);
    steps within a few metres fly unchanged.
    """

    def __init__(
        self,
        controller: Controller,
        vehicle: VehicleParams,
        rate_hz: float,
        saturation: str = "prioritised",
        check: bool = True,
        climb_rate_max: float = CLIMB_RATE_MAX_MPS,
    ) -> None:
        if saturation not in SATURATION_POLICIES:
            raise ValueError(
                f"unknown saturation policy '{saturation}'; choose one of {', '.join(SATURATION_POLICIES)}"
            )
        if check:
            controller.check_rate(rate_hz)
        self.controller = controller
        self.vehicle = vehicle
        self.rate_hz = float(rate_hz)
        self.saturation = saturation
        self._policy = SATURATION_POLICIES[saturation]
        self.climb_reach = carrot_reach(climb_rate_max, controller.climb_time_constant)
        self._vp = vehicle.as_array()
        self.last_command = np.full(4, vehicle.hover_rotor_speed)
        self.last_wrench = np.array([vehicle.m * vehicle.g, 0.0, 0.0, 0.0])
        self._warm_up()

    def _warm_up(self) -> None:
        """Compile (or load from the cache) the kernels now, not inside the first timed tick."""
        self.tick(hover_state(1.0), level_setpoint(1.0), 0.0)
        self.reset()

    def tick(self, sample: np.ndarray, setpoint: np.ndarray, t: float, thrust: float | None = None) -> np.ndarray:
        """One control period: rotor speed commands (rad/s) for ``sample`` tracking ``setpoint``.

        ``thrust`` (N), when given, is the collective thrust a script commands directly (PX4's
        offboard attitude, ArduCopter's GUID_OPTIONS bit 3): it replaces the law's altitude
        thrust, and the law's torques fly with it."""
        setpoint = limit_climb(setpoint, -sample[2], self.climb_reach)
        wrench = self.controller.update(sample, setpoint, self.last_command)
        if thrust is not None:
            wrench = wrench.copy()
            wrench[0] = thrust
        command = mix(wrench, self._vp, self._policy)
        self.last_wrench = wrench
        self.last_command = command
        return command

    def reset(self) -> None:
        self.controller.reset()
        self.last_command = np.full(4, self.vehicle.hover_rotor_speed)
