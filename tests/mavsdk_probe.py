"""MAVSDK-Python (the gRPC one, ``mavsdk_grpc``, with its bundled mavsdk_server) against fc.

    python tests/mavsdk_probe.py GCS_PORT GRPC_PORT

Connects on udpin 127.0.0.1:GCS_PORT (fc sends there), reads attitude telemetry and a float
parameter, arms and disarms, then sends every action MAVSDK offers that a multicopter could
get and notes what fc answered. Prints one JSON object per line, for tests/test_clients.py.
"""

from __future__ import annotations

import asyncio
import json
import sys

from mavsdk_grpc import System
from mavsdk_grpc.action import ActionError
from mavsdk_grpc.param import ParamError

STEP_S = 15.0


def say(**fields) -> None:
    print(json.dumps(fields), flush=True)


async def first(stream, condition=lambda _x: True):
    async for item in stream:
        if condition(item):
            return item
    return None


async def attempt(name: str, call) -> None:
    try:
        await asyncio.wait_for(call, STEP_S)
        say(action=name, result="ok")
    except ActionError as exc:
        say(action=name, result=str(exc._result.result))
    except asyncio.TimeoutError:
        say(action=name, result="timeout")


async def main(gcs_port: int, grpc_port: int) -> None:
    drone = System(port=grpc_port)
    await drone.connect(system_address=f"udpin://127.0.0.1:{gcs_port}")
    await asyncio.wait_for(first(drone.core.connection_state(), lambda s: s.is_connected), STEP_S)
    say(step="connected")
    att = await asyncio.wait_for(first(drone.telemetry.attitude_euler()), STEP_S)
    say(step="attitude", roll_deg=att.roll_deg, pitch_deg=att.pitch_deg, yaw_deg=att.yaw_deg)
    try:
        k1 = await asyncio.wait_for(drone.param.get_param_float("ATT_K1"), STEP_S)
        say(step="param", name="ATT_K1", value=k1)
    except (ParamError, asyncio.TimeoutError) as exc:
        say(step="param", error=repr(exc))
    await attempt("arm", drone.action.arm())
    armed = await asyncio.wait_for(first(drone.telemetry.armed(), lambda a: a), STEP_S)
    say(step="armed", armed=armed)
    await attempt("disarm", drone.action.disarm())
    disarmed = await asyncio.wait_for(first(drone.telemetry.armed(), lambda a: not a), STEP_S)
    say(step="disarmed", disarmed=not disarmed)
    # everything else a multicopter's ground station may send: fc must answer and stay up
    await attempt("set_takeoff_altitude", drone.action.set_takeoff_altitude(2.0))
    await attempt("arm again", drone.action.arm())
    await attempt("takeoff", drone.action.takeoff())
    await attempt("hold", drone.action.hold())
    await attempt("set_current_speed", drone.action.set_current_speed(3.0))
    await attempt("goto_location", drone.action.goto_location(47.3977, 8.5456, 500.0, 0.0))
    await attempt("return_to_launch", drone.action.return_to_launch())
    await attempt("land", drone.action.land())
    await attempt("reboot", drone.action.reboot())
    await attempt("kill", drone.action.kill())
    health = await asyncio.wait_for(first(drone.telemetry.attitude_euler()), STEP_S)
    say(step="alive", roll_deg=health.roll_deg)
    say(step="done")


if __name__ == "__main__":
    asyncio.run(main(int(sys.argv[1]), int(sys.argv[2])))
