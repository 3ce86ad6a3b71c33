"""MAVSDK-Python's several-vehicles pattern (``examples/multiple_drones.py``): one System, with
its own mavsdk_server, per vehicle, each on its vehicle's offboard API port (PX4's SITL
instance N sends to 14540 + N); all connect, arm and take off at once, then land. One JSON line
a step, for tests/test_instances.py.

    python tests/mavsdk_swarm_probe.py GRPC_PORT API_PORT [API_PORT ...]
"""

from __future__ import annotations

import asyncio
import sys

from mavsdk_grpc import System
from mavsdk_probe import first, say

STEP_S = 60.0


async def fly(index: int, api_port: int, grpc_port: int, altitude: float) -> None:
    drone = System(port=grpc_port)
    await drone.connect(system_address=f"udpin://127.0.0.1:{api_port}")
    await asyncio.wait_for(first(drone.core.connection_state(), lambda s: s.is_connected), STEP_S)
    info = await asyncio.wait_for(first(drone.telemetry.health(), lambda h: h.is_home_position_ok), STEP_S)
    say(step="connected", vehicle=index, home_ok=info.is_home_position_ok)
    await drone.action.set_takeoff_altitude(altitude)  # PX4's MIS_TAKEOFF_ALT, a parameter
    await drone.action.arm()
    await drone.action.takeoff()
    up = await asyncio.wait_for(
        first(drone.telemetry.position(), lambda p: p.relative_altitude_m > altitude - 0.15), STEP_S
    )
    mode = await asyncio.wait_for(first(drone.telemetry.flight_mode()), STEP_S)
    say(step="up", vehicle=index, rel_alt=up.relative_altitude_m, mode=str(mode))
    await drone.action.land()
    await asyncio.wait_for(first(drone.telemetry.armed(), lambda a: not a), STEP_S)
    say(step="landed", vehicle=index)


async def main(grpc_port: int, api_ports: list[int]) -> None:
    await asyncio.gather(*(fly(i, p, grpc_port + i, 2.0 + i) for i, p in enumerate(api_ports)))
    say(step="done")


if __name__ == "__main__":
    asyncio.run(main(int(sys.argv[1]), [int(p) for p in sys.argv[2:]]))
