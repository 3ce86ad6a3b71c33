"""The batched engine's arrays, row by row and column by column: a flight's status (how it
diverged, how its guard tripped), its channels and metrics, the judging constants, the air, the
sensing profile, and the flight loop's scratch. No kernels: the numbers every part agrees on."""

from __future__ import annotations

from fc.control.guard import ENVELOPE_ALTITUDE, ENVELOPE_OK, ENVELOPE_RATE, ENVELOPE_TILT
from fc.estimation import mahony
from fc.navigation import position_control
from sitl.lockstep import RUNAWAY_ALTITUDE, TUMBLING_RATE
from sitl.plant import (
    PLANT_STATE_SIZE,
)
from sitl.sensors import IMU_SIZE

# Divergence reasons, as sitl.lockstep.fly words them.
DIVERGED_NONE, DIVERGED_COMMAND, DIVERGED_STATE, DIVERGED_CHATTER, DIVERGED_TUMBLING, DIVERGED_RUNAWAY = range(6)
DIVERGED_REASONS = {
    DIVERGED_COMMAND: "controller produced a non-finite rotor command",
    DIVERGED_STATE: "state became non-finite (NaN or inf)",
    DIVERGED_CHATTER: (
        "rotor chatter: rotor commands jump across their range tick after tick"
        " (a sampled-data limit cycle that only the rotor limits bound)"
    ),
    DIVERGED_TUMBLING: f"tumbling: body rate above {TUMBLING_RATE:g} rad/s",
    DIVERGED_RUNAWAY: f"altitude ran away: more than {RUNAWAY_ALTITUDE:g} m from the setpoint",
}

# fc's guard (fc.control.guard) as the engine flies it: the envelope, and what tripped it
G_ON, G_TILT_MAX_DEG, G_RATE_MAX_DPS, G_ALT_ERR_M, G_HOLD_S = range(5)
GUARD_SIZE = 5
GUARD_NONE, GUARD_TILT, GUARD_RATE, GUARD_ALTITUDE = ENVELOPE_OK, ENVELOPE_TILT, ENVELOPE_RATE, ENVELOPE_ALTITUDE
GUARD_NOT_FINITE = 4
GUARD_RAISED = 5
GUARD_REASONS = {
    GUARD_NOT_FINITE: "tick returned a non-finite wrench",
    GUARD_RAISED: "raised (the engine's compiled code keeps no message: fly the law in gcs sim to read it)",
    GUARD_TILT: "left the envelope (tilt)",
    GUARD_RATE: "left the envelope (body rate)",
    GUARD_ALTITUDE: "left the envelope (altitude error)",
}
STATUS_SIZE = 5  # DIVERGED_* code, when, plant steps flown, GUARD_* code, when

CHANNELS = ("roll", "pitch", "yaw", "altitude", "attitude", "north", "east")
ATTITUDE_CHANNELS = 5
"""The channels every flight judges; a position scenario's also north and east (m, from the start)."""
METRICS = ("settling_time", "overshoot_pct", "iae", "max_error")
# per-channel judging constants, from groundstation.metrics (the same rules)
J_BAND, J_T_MOVE, J_OVERSHOOT, J_DIRECTION, J_FINAL, J_STEP = range(6)
JUDGE_SIZE = 6

# the air of one flight: mean wind (NED), the gust's direction (unit, NED) and shape, Dryden
A_MEAN_N, A_MEAN_E, A_MEAN_D, A_GUST_N, A_GUST_E, A_GUST_AMP, A_GUST_T0, A_GUST_LEN = range(8)
A_SIGMA_U, A_SIGMA_V, A_SIGMA_W, A_TAU_U, A_TAU_V, A_TAU_W, A_HEADING = range(8, 15)
AIR_SIZE = 15

# the sensors of a realistic profile (sitl.sensors), sampled every tick: which estimator (SENSE_ON:
# 0 none, the truth; SENSE_MAHONY; SENSE_EKF), the IMU figures (sitl.sensors.imu_figures, its noise
# scaled to the tick), the baro, the GPS (velocity noise, the fix's wander and its correlation, its
# delay in ticks), then the estimator's memory as it starts every flight (SENSE_MEMORY on)
SENSE_ON, SENSE_IMU = 0, 1
SENSE_MAHONY, SENSE_EKF = 1, 2
(
    SENSE_BARO_NOISE,
    SENSE_BARO_EVERY,
    SENSE_GPS_EVERY,
    SENSE_GPS_NOISE,
    SENSE_BARO_DT,
    SENSE_SETTLE_TICKS,
    SENSE_GPS_WANDER,
    SENSE_GPS_WANDER_A,
    SENSE_GPS_DELAY,
    SENSE_MEMORY_SIZE,
    SENSE_IMU_EVERY,
) = range(1 + IMU_SIZE, 12 + IMU_SIZE)
SENSE_MEMORY = 12 + IMU_SIZE
SENSE_SIZE = SENSE_MEMORY  # and the memory after it


# the rows of the flight loop's scratch, which fly_batch allocates (the loop cannot: no reference counting)
(
    W_STATE,
    W_LAST,
    W_MEMORY,
    W_TURB,
    W_NOISE,
    W_WIND,
    W_SETPOINT,
    W_COMMAND,
    W_WRENCH,
    W_APPLIED,
    W_ABS_E,
    W_PREV_ABS,
    W_OVER,
    W_IAE,
    W_MAX_E,
    W_X_EST,
    W_D,
    W_SENSOR_NOISE,
    W_POSITION,
) = range(19)
WORK_ROWS = W_POSITION + 1
WORK_COLS = max(PLANT_STATE_SIZE, mahony.ESTIMATOR_SIZE, 13, position_control.STATE_SIZE)
