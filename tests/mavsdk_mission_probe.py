"""MAVSDK-Python's mission plugin against fc, driven as its own examples drive it
(``examples/mission.py``: download, upload, clear), for tests/test_missions.py. One JSON line a
step with MAVSDK's result name; MAVSDK's own timeout shows as "TIMEOUT", ours as "timeout".

    python tests/mavsdk_mission_probe.py GCS_PORT GRPC_PORT
"""

from __future__ import annotations

import asyncio
import sys

from mavsdk_grpc import System
from mavsdk_grpc.mission import MissionError, MissionItem, MissionPlan
from mavsdk_probe import say

STEP_S = 30.0


async def step(name: str, call) -> None:
    try:
        result = await asyncio.wait_for(call, STEP_S)
        say(step=name, result="ok", items=len(result.mission_items) if hasattr(result, "mission_items") else None)
    except MissionError as exc:
        say(step=name, result=str(exc._result.result))
    except asyncio.TimeoutError:
        say(step=name, result="timeout")


async def main(gcs_port: int, grpc_port: int) -> None:
    drone = System(port=grpc_port)
    await drone.connect(system_address=f"udpin://127.0.0.1:{gcs_port}")
    async for state in drone.core.connection_state():
        if state.is_connected:
            break
    item = MissionItem(
        47.398039859999997,
        8.5455725400000002,
        25,
        10,
        True,
        float("nan"),
        float("nan"),
        MissionItem.CameraAction.NONE,
        float("nan"),
        float("nan"),
        float("nan"),
        float("nan"),
        float("nan"),
        MissionItem.VehicleAction.NONE,
    )
    await step("download", drone.mission.download_mission())
    await step("upload", drone.mission.upload_mission(MissionPlan([item])))
    await step("clear", drone.mission.clear_mission())
    say(step="done")


if __name__ == "__main__":
    asyncio.run(main(int(sys.argv[1]), int(sys.argv[2])))
