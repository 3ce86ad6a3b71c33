"""The battery as fc sees it: the plant's BATTERY_STATUS (sitl's ``fc.model.battery`` pack, as a
power module reports it) in, SYS_STATUS's battery fields and BATTERY_STATUS to ground stations
out. No sockets. The low-battery failsafe is in ``fc.process.autopilot.failsafes``."""

from __future__ import annotations

from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mavlink

BATTERY_TIMEOUT_S = 2.0
"""A reading older than this is no reading: SYS_STATUS says "no battery" again."""
UNUSED_CELL = 65535


@dataclass(frozen=True)
class BatteryReading:
    voltage_v: float
    current_a: float
    drawn_mah: float
    remaining_pct: int
    cells: int

    @classmethod
    def of(cls, msg) -> BatteryReading:
        """From a BATTERY_STATUS (per-cell millivolts, cA, mAh drawn, % remaining)."""
        cells = [v for v in msg.voltages if v != UNUSED_CELL]
        return cls(
            sum(cells) / 1000.0,
            msg.current_battery / 100.0,
            float(msg.current_consumed),
            int(msg.battery_remaining),
            len(cells),
        )


def sys_status_battery(b: BatteryReading | None) -> tuple[int, int, int]:
    """SYS_STATUS's voltage_battery (mV), current_battery (cA), battery_remaining (%); the "no
    battery" values (UINT16_MAX, -1, -1) without a reading."""
    if b is None:
        return 65535, -1, -1
    return min(round(b.voltage_v * 1000.0), 65534), min(round(b.current_a * 100.0), 32767), b.remaining_pct


def battery_status(b: BatteryReading):
    """BATTERY_STATUS for ground stations: what the plant's power module said."""
    cell_mv = min(round(b.voltage_v / max(b.cells, 1) * 1000.0), 65534)
    n = min(b.cells, 10)
    return mavlink.MAVLink_battery_status_message(
        0,
        mavlink.MAV_BATTERY_FUNCTION_ALL,
        mavlink.MAV_BATTERY_TYPE_LIPO,
        32767,
        [cell_mv] * n + [UNUSED_CELL] * (10 - n),
        min(round(b.current_a * 100.0), 32767),
        round(b.drawn_mah),
        -1,
        b.remaining_pct,
    )
