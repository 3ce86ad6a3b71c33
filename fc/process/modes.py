"""Flight modes, with ArduCopter's custom-mode numbers (the GCS link's dialect; PX4's names for them
are in ``fc.process.dialects``)."""

ALT_HOLD = 2  # level attitude, hold altitude
AUTO = 3  # fly the mission (fc.navigation.mission)
GUIDED = 4  # follow the ground station's setpoints; hold the position without any
LOITER = 5  # hold the position and the altitude
RTL = 6  # climb to RTL_ALT, fly home, land, disarm
CIRCLE = 7  # fly around a centre (DO_ORBIT, PX4's Orbit; set as a mode: ArduCopter's CIRCLE, a centre ahead)
LAND = 9  # descend at LAND_SPEED over the position, disarm on touchdown
POSHOLD = 16  # as LOITER here (no sticks)
BRAKE = 17  # stop, then hold where stopped
GUIDED_NOGPS = 20  # as GUIDED, attitude setpoints only

MODE_NAMES = {
    ALT_HOLD: "ALT_HOLD",
    AUTO: "AUTO",
    GUIDED: "GUIDED",
    LOITER: "LOITER",
    RTL: "RTL",
    CIRCLE: "CIRCLE",
    LAND: "LAND",
    POSHOLD: "POSHOLD",
    BRAKE: "BRAKE",
    GUIDED_NOGPS: "GUIDED_NOGPS",
}
MODE_BY_NAME = {name: number for number, name in MODE_NAMES.items()}
SETPOINT_MODES = (GUIDED, GUIDED_NOGPS)
HOLD_MODES = (LOITER, POSHOLD, BRAKE)
POSITION_MODES = (AUTO, LOITER, RTL, CIRCLE, POSHOLD, BRAKE)
"""The modes that need a horizontal position estimate (refused, or flown as ALT_HOLD, without one)."""
