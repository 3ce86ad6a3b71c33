"""Flight modes, with ArduCopter's custom-mode numbers (the GCS link's dialect; PX4's names for them
are in ``fc.process.dialects``)."""

ALT_HOLD = 2  # level attitude, hold altitude
GUIDED = 4  # follow the ground station's attitude and altitude setpoints
LAND = 9  # level, descend at LAND_SPEED, disarm on touchdown
GUIDED_NOGPS = 20  # as GUIDED (this vehicle has no horizontal position loop anyway)

MODE_NAMES = {ALT_HOLD: "ALT_HOLD", GUIDED: "GUIDED", LAND: "LAND", GUIDED_NOGPS: "GUIDED_NOGPS"}
MODE_BY_NAME = {name: number for number, name in MODE_NAMES.items()}
SETPOINT_MODES = (GUIDED, GUIDED_NOGPS)
