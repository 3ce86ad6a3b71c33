"""MAVSDK-Python's offboard attitude example (``examples/offboard_attitude.py``) against fc's
offboard API link, as the example drives PX4's SITL: connect where PX4's SITL sends
(udpin on the API port), wait for a good global position and home, arm, set an initial setpoint,
start offboard, go up, roll +30 and -30 deg, hover, stop offboard, land. The thrusts are the
script's arguments: the example's (70 % up, 60 % rolling) are an x500's, whose hover is near
60 %; this vehicle hovers at 25 %. One JSON line a step, for tests/test_dialects.py.

    python tests/mavsdk_offboard_probe.py API_PORT GRPC_PORT UP_THRUST ROLL_THRUST
"""

from __future__ import annotations

import asyncio
import sys

from mavsdk_grpc import System
from mavsdk_grpc.offboard import Attitude, OffboardError
from mavsdk_probe import first, say

STEP_S = 60.0


async def watch(drone, samples: list) -> None:
    """Roll, altitude and flight mode, sampled as telemetry comes (the test reads their extremes)."""
    mode = ["?"]

    async def modes():
        async for m in drone.telemetry.flight_mode():
            mode[0] = str(m)

    async def attitude():
        async for a in drone.telemetry.attitude_euler():
            samples.append(("roll", a.roll_deg, mode[0]))

    async def position():
        async for p in drone.telemetry.position():
            samples.append(("alt", p.relative_altitude_m, mode[0]))

    await asyncio.gather(modes(), attitude(), position())


def extremes(samples: list, start: int) -> dict:
    rolls = [v for k, v, _ in samples[start:] if k == "roll"]
    alts = [v for k, v, _ in samples[start:] if k == "alt"]
    modes = sorted({m for _, _, m in samples[start:]})
    return {
        "roll_max": max(rolls, default=None),
        "roll_min": min(rolls, default=None),
        "alt_max": max(alts, default=None),
        "alt_last": alts[-1] if alts else None,
        "modes": modes,
    }


async def main(api_port: int, grpc_port: int, up: float, roll_thrust: float) -> None:
    drone = System(port=grpc_port)
    await drone.connect(system_address=f"udpin://127.0.0.1:{api_port}")
    await asyncio.wait_for(first(drone.core.connection_state(), lambda s: s.is_connected), STEP_S)
    await asyncio.wait_for(
        first(drone.telemetry.health(), lambda h: h.is_global_position_ok and h.is_home_position_ok), STEP_S
    )
    mode = await asyncio.wait_for(first(drone.telemetry.flight_mode()), STEP_S)
    say(step="connected", mode=str(mode))
    samples: list = []
    watcher = asyncio.ensure_future(watch(drone, samples))
    await drone.action.arm()
    say(step="armed")
    await drone.offboard.set_attitude(Attitude(0.0, 0.0, 0.0, 0.0))
    try:
        await drone.offboard.start()
    except OffboardError as error:
        say(step="offboard", result=str(error._result.result))
        return
    say(step="offboard", result="ok")
    phases = [
        ("up", Attitude(0.0, 0.0, 0.0, up)),
        ("roll+30", Attitude(30.0, 0.0, 0.0, roll_thrust)),
        ("roll-30", Attitude(-30.0, 0.0, 0.0, roll_thrust)),
        ("hover", Attitude(0.0, 0.0, 0.0, roll_thrust)),
    ]
    for name, attitude in phases:
        start = len(samples)
        await drone.offboard.set_attitude(attitude)
        await asyncio.sleep(2)
        say(step=name, **extremes(samples, start))
    try:
        await drone.offboard.stop()
        say(step="stop", result="ok")
    except OffboardError as error:
        say(step="stop", result=str(error._result.result))
    mode = await asyncio.wait_for(first(drone.telemetry.flight_mode(), lambda m: str(m) != "OFFBOARD"), STEP_S)
    say(step="after_stop", mode=str(mode))
    await drone.action.land()
    await asyncio.wait_for(first(drone.telemetry.armed(), lambda a: not a), STEP_S)
    watcher.cancel()
    say(step="landed")
    say(step="done")


if __name__ == "__main__":
    asyncio.run(main(int(sys.argv[1]), int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])))
