"""MAVSDK-Python's takeoff-and-land pattern against fc, as its own example
(``examples/takeoff_and_land.py``) drives it: wait until ``telemetry.health()`` says the global
position and home are good, read the position, GPS info, home and battery, arm, take off, land. One JSON
line a step, for tests/test_position.py.

    python tests/mavsdk_position_probe.py GCS_PORT GRPC_PORT
"""

from __future__ import annotations

import asyncio
import sys

from mavsdk_grpc import System
from mavsdk_probe import first, say

STEP_S = 60.0


async def main(gcs_port: int, grpc_port: int) -> None:
    drone = System(port=grpc_port)
    await drone.connect(system_address=f"udpin://127.0.0.1:{gcs_port}")
    await asyncio.wait_for(first(drone.core.connection_state(), lambda s: s.is_connected), STEP_S)
    try:
        health = await asyncio.wait_for(
            first(drone.telemetry.health(), lambda h: h.is_global_position_ok and h.is_home_position_ok), STEP_S
        )
        say(step="health", global_position_ok=health.is_global_position_ok, home_ok=health.is_home_position_ok)
    except asyncio.TimeoutError:
        say(step="health", result="timeout")
        return
    p = await asyncio.wait_for(first(drone.telemetry.position()), STEP_S)
    say(step="position", lat=p.latitude_deg, lon=p.longitude_deg)
    say(step="altitude", rel_alt=p.relative_altitude_m, amsl=p.absolute_altitude_m)
    g = await asyncio.wait_for(first(drone.telemetry.gps_info()), STEP_S)
    say(step="gps_info", satellites=g.num_satellites, fix=str(g.fix_type))
    h = await asyncio.wait_for(first(drone.telemetry.home()), STEP_S)
    say(step="home", lat=h.latitude_deg, lon=h.longitude_deg)
    b = await asyncio.wait_for(first(drone.telemetry.battery()), STEP_S)
    say(step="battery", voltage=b.voltage_v, remaining=b.remaining_percent)
    await drone.action.set_takeoff_altitude(2.5)
    await drone.action.arm()
    await drone.action.takeoff()
    up = await asyncio.wait_for(first(drone.telemetry.position(), lambda q: q.relative_altitude_m > 2.3), STEP_S)
    say(step="climbed", rel_alt=up.relative_altitude_m)
    await drone.action.land()
    await asyncio.wait_for(first(drone.telemetry.armed(), lambda a: not a), STEP_S)
    say(step="landed")
    say(step="done")


if __name__ == "__main__":
    asyncio.run(main(int(sys.argv[1]), int(sys.argv[2])))
