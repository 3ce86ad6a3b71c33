"""ArduCopter's parameters that QGroundControl's ArduPilot plugin reads, with the values that mean
this vehicle: fixed, for ground stations (a write is refused with the reason).

QGroundControl loads its ArduPilot plugin for fc's heartbeat (MAV_AUTOPILOT_ARDUPILOTMEGA), and
that plugin's setup pages, toolbar indicators and summaries read these by name. One missing opens
"Parameters are missing from firmware"; a setup page whose values look unconfigured (FRAME_CLASS
0, no RC mapping, an uncalibrated accelerometer) says "Configuration tasks remain". So: a quad X
frame, sticks mapped to channels 1-4 with a full range, the six flight-mode slots set to modes fc
flies, a battery monitor that reads voltage and current, no compass to calibrate (device ids 0),
the accelerometer's offsets set. Read from QGroundControl's source (src/AutoPilotPlugins/APM/,
src/FirmwarePlugin/APM/, its toolbar's battery, status and mode indicators); docs/sitl.md has the
client table.
"""

from __future__ import annotations

_RC = {
    f"RC{ch}_{what}": value
    for ch in range(1, 5)
    for what, value in (("MIN", 1000.0), ("MAX", 2000.0), ("TRIM", 1500.0))
}
_RC["RC3_TRIM"] = 1000.0  # the throttle's trim is its bottom, as ArduCopter's

COMPATIBILITY: dict[str, tuple[float, str]] = {
    "FRAME_CLASS": (1.0, "frame class: 1 quad (the paper's vehicle)"),
    "FRAME_TYPE": (1.0, "frame type: 1 X"),
    "RCMAP_ROLL": (1.0, "roll stick channel (fc has no RC input)"),
    "RCMAP_PITCH": (2.0, "pitch stick channel (fc has no RC input)"),
    "RCMAP_THROTTLE": (3.0, "throttle stick channel (fc has no RC input)"),
    "RCMAP_YAW": (4.0, "yaw stick channel (fc has no RC input)"),
    **{name: (value, "RC channel range, us (fc has no RC input)") for name, value in _RC.items()},
    **{f"RC{ch}_OPTION": (0.0, "RC channel option: none") for ch in range(7, 13)},
    "FLTMODE_CH": (5.0, "flight-mode channel (fc has no RC input)"),
    "FLTMODE1": (2.0, "flight-mode slot 1: ALT_HOLD"),
    "FLTMODE2": (5.0, "flight-mode slot 2: LOITER"),
    "FLTMODE3": (4.0, "flight-mode slot 3: GUIDED"),
    "FLTMODE4": (3.0, "flight-mode slot 4: AUTO"),
    "FLTMODE5": (6.0, "flight-mode slot 5: RTL"),
    "FLTMODE6": (9.0, "flight-mode slot 6: LAND"),
    "BATT_MONITOR": (4.0, "battery monitor: 4 voltage and current (the plant's power module)"),
    "BATT_FS_CRT_ACT": (0.0, "critical-battery failsafe action: none (BATT_FS_LOW_ACT acts)"),
    "BATT_CRT_VOLT": (0.0, "critical-battery voltage: off"),
    "BATT_CRT_MAH": (0.0, "critical-battery capacity: off"),
    "FS_OPTIONS": (0.0, "failsafe options: none"),
    "PILOT_TKOFF_ALT": (0.0, "pilot takeoff altitude (cm): none (fc has no sticks)"),
    "AHRS_ORIENTATION": (0.0, "board orientation: none"),
    **{f"COMPASS_DEV_ID{n}": (0.0, "compass device id: none to calibrate (the simulator's)") for n in ("", "2", "3")},
    **{f"COMPASS_USE{n}": (0.0, "compass use: the simulator's compass needs no calibration") for n in ("", "2", "3")},
    **{f"COMPASS_OFS{n}_{a}": (0.0, "compass offset: none") for n in ("", "2", "3") for a in "XYZ"},
    **{f"INS_ACC{n}_ID": (0.0, "accelerometer device id: the simulator's") for n in ("", "2", "3")},
    **{f"INS_ACCOFFS_{a}": (0.001, "accelerometer offset: calibrated (the simulator's)") for a in "XYZ"},
    **{f"BARO{n}_DEVID": (0.0, "baro device id: the simulator's") for n in (1, 2, 3)},
}
"""Name -> (value, what it means here)."""
