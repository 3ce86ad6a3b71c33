"""MAVSDK-Python's own examples against fc, each driven as the example drives it (examples/goto.py,
do_orbit.py, mission.py, offboard_position_ned.py, offboard_velocity_body.py, offboard_velocity_ned.py,
return_to_launch.py, geofence.py), on fc's offboard API port where the examples listen for PX4's SITL. Smaller
distances and heights than the examples' so that a test takes seconds; the calls are theirs.
One JSON line a step, for tests/test_mavsdk_examples.py.

    python tests/mavsdk_examples_probe.py API_PORT GRPC_PORT EXAMPLE
"""

from __future__ import annotations

import asyncio
import sys

from mavsdk_grpc import System
from mavsdk_grpc.action import ActionError, OrbitYawBehavior
from mavsdk_grpc.geofence import FenceType, GeofenceData, Point, Polygon
from mavsdk_grpc.mission import MissionItem, MissionPlan
from mavsdk_grpc.offboard import PositionNedYaw, VelocityBodyYawspeed, VelocityNedYaw
from mavsdk_grpc.telemetry import FlightMode
from mavsdk_probe import first, say

STEP_S = 90.0


def _item(lat: float, lon: float, alt: float) -> MissionItem:
    nan = float("nan")
    return MissionItem(lat, lon, alt, 5, True, nan, nan, MissionItem.CameraAction.NONE, nan, nan, nan, nan, nan,
                       MissionItem.VehicleAction.NONE)  # fmt: skip


async def _ned(drone):
    p = await first(drone.telemetry.position_velocity_ned())
    return p.position


async def _report(drone, step: str) -> None:
    p = await _ned(drone)
    say(step=step, north=p.north_m, east=p.east_m, down=p.down_m)


async def _up(drone, altitude: float = 2.5) -> None:
    await asyncio.wait_for(first(drone.telemetry.health(), lambda h: h.is_global_position_ok and h.is_home_position_ok),
                           STEP_S)  # fmt: skip
    await drone.action.set_takeoff_altitude(altitude)
    await drone.action.arm()
    await drone.action.takeoff()
    await asyncio.wait_for(first(drone.telemetry.position(), lambda q: q.relative_altitude_m > altitude - 0.2), STEP_S)
    await asyncio.sleep(1.0)  # the examples wait after the takeoff too


async def _down(drone) -> None:
    await drone.action.land()
    await asyncio.wait_for(first(drone.telemetry.armed(), lambda a: not a), STEP_S)
    say(step="landed")


async def goto(drone) -> None:
    await _up(drone)
    home = await first(drone.telemetry.home())
    lat, lon = home.latitude_deg + 10.0 / 111_195.0, home.longitude_deg  # 10 m north
    await drone.action.goto_location(lat, lon, home.absolute_altitude_m + 4.0, 0)
    await asyncio.sleep(12.0)
    await _report(drone, "there")
    await _down(drone)


async def mission(drone) -> None:
    home = await first(drone.telemetry.home())
    d = 8.0 / 111_195.0
    lat, lon = home.latitude_deg, home.longitude_deg
    items = [_item(lat + d, lon, 4), _item(lat + d, lon + d, 4)]
    await drone.mission.set_return_to_launch_after_mission(True)
    await drone.mission.upload_mission(MissionPlan(items))
    say(step="uploaded")
    await asyncio.wait_for(first(drone.telemetry.health(), lambda h: h.is_global_position_ok and h.is_home_position_ok),
                           STEP_S)  # fmt: skip
    await drone.action.arm()
    await drone.mission.start_mission()
    progress = await asyncio.wait_for(first(drone.mission.mission_progress(), lambda p: p.current == p.total), STEP_S)
    say(step="progress", current=progress.current, total=progress.total)
    await asyncio.wait_for(first(drone.telemetry.armed(), lambda a: not a), 2 * STEP_S)  # the RTL after it lands
    await _report(drone, "home")
    say(step="landed")


async def offboard_position_ned(drone) -> None:
    await _offboard_from_the_ground(drone, drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0)))
    start = await _ned(drone)
    say(step="start", north=start.north_m, east=start.east_m)
    await drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, -3.0, 0.0))
    await asyncio.sleep(5.0)
    await drone.offboard.set_position_ned(PositionNedYaw(5.0, 0.0, -3.0, 0.0))
    await asyncio.sleep(8.0)
    await drone.offboard.set_position_ned(PositionNedYaw(5.0, 5.0, -3.0, 90.0))
    await asyncio.sleep(8.0)
    await _report(drone, "there")
    await drone.offboard.stop()
    await _down(drone)


async def _offboard_from_the_ground(drone, setpoint) -> None:
    """The offboard examples' start: arm on the ground, an initial setpoint, offboard.start()."""
    await asyncio.wait_for(first(drone.telemetry.health(), lambda h: h.is_global_position_ok and h.is_home_position_ok),
                           STEP_S)  # fmt: skip
    await drone.action.arm()
    await setpoint
    await drone.offboard.start()


async def _offboard_velocity(drone, send, make) -> None:
    """The velocity examples' shape: from the ground, up at 2 m/s for 2 s, 2 m/s horizontally for
    3 s, stop; ``send`` is the offboard setter, ``make(forward_or_east, up)`` its setpoint."""
    await _offboard_from_the_ground(drone, send(make(0.0, 0.0)))
    start = await _ned(drone)
    say(step="start", north=start.north_m, east=start.east_m)
    for horizontal, up, seconds in ((0.0, 2.0, 2.0), (2.0, 0.0, 3.0), (0.0, 0.0, 3.0)):
        await send(make(horizontal, up))
        await asyncio.sleep(seconds)
    await _report(drone, "there")
    await drone.offboard.stop()
    await _down(drone)


async def do_orbit(drone) -> None:
    """examples/do_orbit.py: a 10 m circle at 2 m/s facing its centre; here 6 m about a point 8 m
    north of home, 4 m up, watched going round, then down where it is (the example returns to
    launch, which return_to_launch flies; a landing keeps this one short)."""
    await _up(drone)
    home = await first(drone.telemetry.home())
    lat, lon = home.latitude_deg + 8.0 / 111_195.0, home.longitude_deg
    await drone.action.do_orbit(
        radius_m=6, velocity_ms=2, yaw_behavior=OrbitYawBehavior.HOLD_FRONT_TO_CIRCLE_CENTER, latitude_deg=lat,
        longitude_deg=lon, absolute_altitude_m=home.absolute_altitude_m + 4.0,
    )  # fmt: skip
    await asyncio.sleep(8.0)  # to the circle, and onto it
    mode = await first(drone.telemetry.flight_mode())
    for _ in range(12):
        p = await _ned(drone)
        heading = await first(drone.telemetry.heading())
        say(step="orbiting", north=p.north_m, east=p.east_m, down=p.down_m, heading=heading.heading_deg,
            mode=str(mode))  # fmt: skip
        await asyncio.sleep(0.5)
    await _down(drone)


async def offboard_velocity_body(drone) -> None:
    await _offboard_velocity(drone, drone.offboard.set_velocity_body,
                             lambda forward, up: VelocityBodyYawspeed(forward, 0.0, -up, 0.0))  # fmt: skip


async def offboard_velocity_ned(drone) -> None:  # east, facing east throughout
    await _offboard_velocity(drone, drone.offboard.set_velocity_ned,
                             lambda east, up: VelocityNedYaw(0.0, east, -up, 90.0))  # fmt: skip


async def return_to_launch(drone) -> None:
    await _up(drone)
    await drone.offboard.set_position_ned(PositionNedYaw(0.0, 0.0, 0.0, 0.0))
    await drone.offboard.start()
    await drone.offboard.set_position_ned(PositionNedYaw(6.0, -4.0, -3.0, 0.0))
    await asyncio.sleep(8.0)
    await _report(drone, "away")
    await drone.action.return_to_launch()
    await asyncio.wait_for(first(drone.telemetry.armed(), lambda a: not a), 2 * STEP_S)
    await _report(drone, "home")
    say(step="landed")


async def geofence(drone) -> None:
    """examples/geofence.py: an inclusion polygon 0.0001 deg either way of home (11 m north, 7.5 m
    east), uploaded; then a go-to beyond it, and a velocity north out through its edge."""
    await asyncio.wait_for(first(drone.telemetry.health(), lambda h: h.is_global_position_ok and h.is_home_position_ok),
                           STEP_S)  # fmt: skip
    home = await first(drone.telemetry.home())
    lat, lon = home.latitude_deg, home.longitude_deg
    corners = [(lat - 0.0001, lon - 0.0001), (lat + 0.0001, lon - 0.0001), (lat + 0.0001, lon + 0.0001),
               (lat - 0.0001, lon + 0.0001)]  # fmt: skip
    polygon = Polygon([Point(*c) for c in corners], FenceType.INCLUSION)
    await drone.geofence.upload_geofence(GeofenceData(polygons=[polygon], circles=[]))
    say(step="uploaded")
    await _up(drone)
    try:
        await drone.action.goto_location(lat + 0.0002, lon, home.absolute_altitude_m + 2.5, 0)
        say(step="goto beyond", result="accepted")
    except ActionError as exc:
        say(step="goto beyond", result=str(exc._result.result))
    await drone.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
    await drone.offboard.start()
    await drone.offboard.set_velocity_ned(VelocityNedYaw(2.0, 0.0, 0.0, 0.0))
    await asyncio.wait_for(first(drone.telemetry.flight_mode(), lambda m: m == FlightMode.RETURN_TO_LAUNCH), STEP_S)
    await _report(drone, "breached")
    await asyncio.wait_for(first(drone.telemetry.armed(), lambda a: not a), 2 * STEP_S)
    await _report(drone, "home")
    say(step="landed")


EXAMPLES = {f.__name__: f for f in (goto, do_orbit, mission, offboard_position_ned, offboard_velocity_body,
                                    offboard_velocity_ned, return_to_launch, geofence)}  # fmt: skip


async def main(api_port: int, grpc_port: int, example: str) -> None:
    drone = System(port=grpc_port)
    await drone.connect(system_address=f"udpin://127.0.0.1:{api_port}")
    await asyncio.wait_for(first(drone.core.connection_state(), lambda s: s.is_connected), STEP_S)
    try:
        await EXAMPLES[example](drone)
    except Exception as exc:  # the line says which step failed and why
        say(step="error", error=f"{exc.__class__.__name__}: {exc}")
        return
    say(step="done")


if __name__ == "__main__":
    asyncio.run(main(int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]))
