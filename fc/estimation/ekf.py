"""An error-state extended Kalman filter in the manner of PX4's EKF2: attitude, velocity, position,
gyro bias and accelerometer bias from the IMU, GPS velocity and position, the baro and the
magnetometer's heading, each fused at its own time on a delayed horizon, and an output
predictor that brings the estimate to the present.

States (``fc.estimation.derivation`` derives their equations; ``generated.py`` is its code):

- nominal: the quaternion ``q`` (body -> NED, ``[w, x, y, z]``), velocity and position (NED, m/s
  and m about the origin the first baro sample and the first GPS fix set), gyro bias (rad/s),
  accelerometer bias (m/s^2), 16 numbers;
- error: ``[dtheta, dv, dp, dbg, dba]``, 15, with ``q_true = q (x) Exp(dtheta)`` (the attitude
  error in the body frame, Sola 2017) and the covariance ``P`` of it.

Of EKF2's 24 states, the earth and body magnetic fields (6) and the wind (2) are left out: the
magnetometer is fused as a heading (EKF2's ``EKF2_MAG_TYPE`` = heading), which needs neither
field (the plant's magnetometer has no hard-iron offset, and fc no declination to learn), and
the wind is observable only through drag or airspeed fusion, which fc does not have.

One step of the filter (EKF2's ``Ekf::update`` in one function, ``ekf_update``):

1. The IMU frame goes to the output predictor (EKF2's ``OutputPredictor``): the present attitude,
   velocity and position integrated from the bias-corrected IMU with a small correction, kept in
   a ring buffer, one entry a frame.
2. The frame's delta angle and delta velocity are accumulated into one filter step of about
   ``EKF_PERIOD_S`` (EKF2 runs at 100 Hz on downsampled IMU data); the step's last magnetometer
   and baro samples go with it. Steps wait in a ring buffer as long as the GPS is late
   (``gps_delay_s`` of the profile, rounded up to whole steps): the filter runs on the delayed
   horizon, where every measurement of a step is in.
3. At the horizon: predict (the nominal state and ``P = F P F^T + Q``), then fuse, as sequential
   scalar updates with 5-sigma innovation gates (EKF2's default gates): GPS velocity (N, E, D) and
   position (N, E) for each fix whose time (arrival - delay) the horizon has passed, each
   corrected to the horizon by the time between them; the baro's height; the magnetometer's
   heading. Without GPS the accelerometer is read as gravity while it reads close to 1 g (the
   complementary filter's gate), weakly: in a sustained bank nothing can tell thrust from gravity.
   While the caller says the vehicle is at rest (``K_AT_REST``: fc, disarmed), its velocity is
   fused as zero (EKF2's zero velocity update), which aligns the tilt and the gyro bias on the
   ground before the flight, and every baro sample goes into the height's origin (up to
   ``BARO_REST_SAMPLES``; in flight from the start, the first ``BARO_ORIGIN_SAMPLES`` set it).
4. The output predictor is corrected toward the horizon's state: the attitude by a delta-angle
   correction of gain ``dt / (2 x delay)``, velocity and position by EKF2's third-order
   complementary filter of time constant ``TAU_VEL_S`` / ``TAU_POS_S`` (0.25 s, EKF2_TAU_VEL/POS).

Bad data: a non-finite gyro or accelerometer sample is replaced by the last good one, a
non-finite magnetometer, baro or GPS sample is dropped; a baro that reads the same value 25 times
in a row is stuck, and the height then comes from GPS (if it aids); a GPS position rejected by its
gate is a glitch until it passes again, and after ``RESET_S`` of rejections the filter resets to
the GPS, as EKF2 does. What happened is a bit in ``m[K_EVENTS]`` for the caller to say.

The memory is one float array (``ekf_size``), so that one compiled call serves fc, ``gcs sim`` and
the batched engine alike, allocating nothing.
"""

from __future__ import annotations

import math

import numpy as np

from fc.estimation.alignment import initial_attitude
from fc.estimation.generated import gravity_jacobian, heading_jacobian, predict_covariance
from fc.kernels.jit import njit
from fc.model.frames import quat_product, rotation_entries

N = 15  # error states
EKF_PERIOD_S = 0.01  # one filter step: EKF2's 100 Hz
GATE_SIGMA = 5.0  # EKF2_GPS_V_GATE, EKF2_GPS_P_GATE, EKF2_BARO_GATE: 5 standard deviations
TAU_VEL_S = 0.25  # EKF2_TAU_VEL
TAU_POS_S = 0.25  # EKF2_TAU_POS
GPS_TIMEOUT_S = 1.0  # no GPS for this long: no longer aided
RESET_S = 5.0  # a measurement rejected for this long resets the state to it (EKF2_NOAID_TOUT's 5 s)
HEIGHT_RESET_S = 1.0  # a moving baro rejected for this long resets the height to it
ACCEL_BIAS_AXIS = 0.8  # EKF2: a body axis learns its accelerometer bias when |R[2, i]| is above this
ZERO_VELOCITY_R = 0.02**2  # (m/s)^2: at rest, the velocity is known this well
GRAVITY_GATE = 0.05  # unaided, the accelerometer is gravity only within 5 % of 1 g
BARO_ORIGIN_SAMPLES = 50  # the height origin averages this many baro samples (one would carry its noise)
# ... and, at rest before the first flight, up to this many (10 s at 50 Hz): its velocity is
# known to be zero, so every sample tells the origin's height, and the 5 cm of an MS5611's noise
# averaged over 50 samples still left the origin 0.7 cm off (1 sigma), as much as the hover's own
# error; once the vehicle has moved the origin is kept, as a drift in flight must not move it
BARO_REST_SAMPLES = 500
BARO_STUCK_SAMPLES = 25  # the same baro value this many times in a row: stuck (a real baro is noisy)
SETTLE_S = 1.0  # the estimate is not valid before this much data
TILT_ALIGNED_RAD = math.radians(3.0)  # EKF2's tilt alignment: the tilt's standard deviation below 3 deg
# fc's pre-arm: tilt and heading known to 0.4 and 0.6 deg (one sigma): on the ground that is the
# gyro bias learned to about 0.2 deg/s, 2-3 s after the start (a looser test armed a vehicle whose
# estimate was still a degree off, and it took off with it)
CONVERGED_TILT_RAD = math.radians(0.4)
CONVERGED_HEADING_RAD = math.radians(0.6)
MAX_DELAY_S = 0.5

# initial standard deviations: the attitude a vehicle at rest aligns to (its accelerometer to a
# tenth of a degree or two, its compass to a degree); EKF2_GBIAS_INIT 0.1 rad/s is for uncalibrated gyros, these
# are for an IMU calibrated on the bench)
INIT_ANGLE = 0.01
INIT_HEADING = 0.05
INIT_VELOCITY = 0.5
INIT_POSITION = 0.5
INIT_GYRO_BIAS = 0.003
INIT_ACCEL_BIAS = 0.2

# events (m[K_EVENTS]: set by the filter, cleared by whoever reads them) and faults (m[K_FAULTS])
EV_BAD_IMU, EV_BAD_MAG, EV_BAD_BARO, EV_BAD_GPS = 1, 2, 4, 8
EV_GPS_START, EV_GPS_LOST, EV_GPS_GLITCH, EV_GPS_GLITCH_CLEARED = 16, 32, 64, 128
EV_VEL_RESET, EV_POS_RESET, EV_BARO_STUCK, EV_BARO_OK, EV_FILTER_RESET = 256, 512, 1024, 2048, 4096
EV_HGT_RESET = 8192
FAULT_GPS_GLITCH, FAULT_BARO, FAULT_VEL_REJECTED = 1, 2, 4

# the header
K_STARTED, K_ELAPSED, K_T_NOW, K_T_HORIZON, K_G, K_HAS_H0, K_H0 = range(7)
K_ACC_DT, K_ACC_N, K_AIDING, K_GPS_T, K_ALIGNED = range(7, 12)
K_VEL_PASS_T, K_POS_PASS_T, K_HGT_PASS_T = range(12, 15)  # when each last passed its gate (horizon time)
K_TR_VEL, K_TR_POS, K_TR_HGT, K_TR_MAG, K_TR_GRAV = range(15, 20)  # test ratios, latest
K_EVENTS, K_FAULTS, K_BARO_LAST, K_BARO_SAME, K_HGT_GPS, K_GPS_HGT_OFFSET = range(20, 26)
# tuning (ekf_configure)
K_DELAY, K_PERIOD, K_VAR_GYRO, K_VAR_ACCEL, K_VAR_BG, K_VAR_BA = range(26, 32)
K_R_GPS_VEL, K_R_GPS_POS, K_R_GPS_HGT, K_R_BARO, K_R_MAG, K_R_GRAVITY, K_GATE = range(32, 39)
K_L_IMU, K_L_OUT, K_IMU_COUNT, K_IMU_NEXT, K_OUT_NEXT, K_GPS_COUNT, K_GPS_NEXT = range(39, 46)
K_DANG_CORR, K_VEL_INTEG, K_POS_INTEG, K_RATE = 46, 49, 52, 55
K_ACC_DA, K_ACC_DV, K_ACC_MAG, K_ACC_HAS_MAG, K_ACC_BARO, K_ACC_BARO_AGE, K_ACC_HAS_BARO = 58, 61, 64, 67, 68, 69, 70
K_LAST_GYRO, K_LAST_ACCEL, K_EXPECT_GPS, K_DT_IMU = 71, 74, 77, 78
K_PHT = 79  # scratch of a fusion: P H^T (15)
K_INNOV_VEL, K_INNOV_POS, K_INNOV_MAG = 94, 97, 101  # latest innovations (z - h)
K_INNOV_HGT = 100
K_BARO_NOISY = 102  # the baro is declared noisy: a run of identical samples means it is stuck
K_BARO_N = 129  # baro samples averaged into the height origin so far
K_AT_REST = 99  # set by the caller: the vehicle is at rest (disarmed on the ground), its velocity zero
# the nominal state at the horizon, the output (present), the covariance
X_Q, X_V, X_P, X_BG, X_BA = 103, 107, 110, 113, 116
O_Q, O_V, O_P = 119, 123, 126
K_CLIPPED = 130  # a saturated gyro and accelerometer sample, clipped to the sensor's range (6)
# what the output ring's velocities and positions have been moved by since they were written (6):
# an entry holds its value less the shift of its time, so that a correction moves every entry
# by one addition (at 2 kHz the ring is 240 frames, and moving each entry of it cost a third of
# the filter's time)
K_OUT_SHIFT = 136
P0 = 142
GPS0 = P0 + N * N  # ring of GPS fixes: time, position (3), velocity (3)
GPS_RING, GPS_ENTRY = 8, 7
IMU0 = GPS0 + GPS_RING * GPS_ENTRY  # ring of filter steps: dA, dV, dt, mag, has_mag, baro, baro age, has_baro
IMU_ENTRY = 14
OUT_ENTRY = 11  # the output ring: time, q, v, p


def frames_per_step(imu_rate_hz: float) -> int:
    """IMU frames accumulated into one filter step: ``EKF_PERIOD_S`` in whole frames, the nearest
    (half to even): a 250 Hz IMU steps every 2 frames (8 ms). EKF2's down-sampler rounds the half
    up (3 frames, 12 ms). Tried on fc-realistic.toml: the engine 10 % faster, but with a third
    fewer compass fusions the heading drifted further in the held 45 deg bank (flight 4808: -1.96
    deg at 10 s, against -1.75), and cascade and nonlinear3 missed the roll band in 2.5 % of the
    nominal flights (none at 8 ms)."""
    return max(1, round(EKF_PERIOD_S * imu_rate_hz))


def ring_lengths(imu_rate_hz: float, delay_s: float) -> tuple[int, int]:
    """(filter steps, IMU frames) the ring buffers hold for a GPS ``delay_s`` late."""
    if not 0.0 <= delay_s <= MAX_DELAY_S:
        raise ValueError(f"the GPS delay must be in [0, {MAX_DELAY_S:g}] s, got {delay_s:g}")
    frame = 1.0 / imu_rate_hz
    per_step = frames_per_step(imu_rate_hz)
    steps = math.ceil(delay_s / (per_step * frame) - 1e-9)
    return steps + 1, (steps + 1) * per_step + 2


def ekf_size(imu_rate_hz: float, delay_s: float) -> int:
    """Floats of memory of a filter for an IMU at ``imu_rate_hz`` and a GPS ``delay_s`` late."""
    steps, frames = ring_lengths(imu_rate_hz, delay_s)
    return IMU0 + steps * IMU_ENTRY + frames * OUT_ENTRY


def ekf_configure(
    m: np.ndarray,
    imu_rate_hz: float,
    g: float,
    gyro_noise: float,
    accel_noise: float,
    mag_noise: float,
    baro_noise_m: float,
    gps_velocity_noise: float,
    gps_position_noise: float,
    gps_delay_s: float,
    expect_gps: bool,
) -> None:
    """Empty ``m`` (``ekf_size`` floats) and give it its tuning, from the sensors' figures: their
    noise per sample at the IMU's rate (rad/s, m/s^2, gauss, m, m/s, m) with floors for what the
    figures leave out (the integration's own error, a GPS fix's quantisation), and the GPS delay
    the receiver declares."""
    steps, frames = ring_lengths(imu_rate_hz, gps_delay_s)
    if m.shape[0] < ekf_size(imu_rate_hz, gps_delay_s):
        raise ValueError(f"the filter needs {ekf_size(imu_rate_hz, gps_delay_s)} floats, got {m.shape[0]}")
    m[:] = 0.0
    frame = 1.0 / imu_rate_hz
    m[K_G] = g
    m[K_DT_IMU] = frame
    m[K_DELAY] = gps_delay_s
    m[K_PERIOD] = frames_per_step(imu_rate_hz) * frame
    # white noise on a rate sampled every `frame`: its integral's variance grows by sigma^2 frame per second
    m[K_VAR_GYRO] = max(gyro_noise, 1e-4) ** 2 * frame
    # the accelerometer's white noise, or what the filter does not model if that is more: the bias of
    # an axis whose bias is not being learned, the integration's own error (1e-4 m^2/s^3 is 0.16
    # m/s^2 a frame at 250 Hz; EKF2's EKF2_ACC_NOISE 0.35 m/s^2 a 100 Hz step is for real vibration)
    m[K_VAR_ACCEL] = max(accel_noise**2 * frame, 1e-4)
    # the biases' random walk, (rad/s)^2 and (m/s^2)^2 per second: EKF2_GYR_B_NOISE's 1e-5, and a
    # third of EKF2_ACC_B_NOISE's 3e-3 (sitl's biases are constant; EKF2's figure allows for a
    # real board's warming up): at 3e-3 the vertical bias wandered with the baro's noise, and the
    # hover's height with it (1.2 cm RMS, not 1.1, for the worst of ten seeds)
    m[K_VAR_BG] = 1e-5**2
    m[K_VAR_BA] = 1e-3**2
    m[K_R_GPS_VEL] = max(gps_velocity_noise, 0.01) ** 2
    # the fix wanders slowly (a Gauss-Markov error of some seconds), not as white noise: fused with
    # twice its figure, the position follows it loosely and leaves the velocity to the velocity
    m[K_R_GPS_POS] = max(2.0 * gps_position_noise, 0.2) ** 2
    m[K_R_GPS_HGT] = max(3.0 * gps_position_noise, 0.3) ** 2
    m[K_R_BARO] = max(baro_noise_m, 0.005) ** 2
    m[K_BARO_NOISY] = 1.0 if baro_noise_m > 0.0 else 0.0
    m[K_R_MAG] = max(mag_noise, 3e-4) ** 2  # gauss^2; a heading's variance is this over the horizontal field^2
    m[K_R_GRAVITY] = 1.0  # (m/s^2)^2: unaided, gravity is read weakly (it is also thrust)
    m[K_GATE] = GATE_SIGMA
    m[K_L_IMU] = steps
    m[K_L_OUT] = frames
    m[K_EXPECT_GPS] = 1.0 if expect_gps else 0.0
    m[X_Q] = 1.0
    m[O_Q] = 1.0


@njit(inline=True)
def _p(m: np.ndarray, i: int, j: int) -> float:
    return m[P0 + i * N + j]


@njit
def _initialise(m: np.ndarray, accel: np.ndarray, mag: np.ndarray, baro_alt: float, has_baro: bool) -> None:
    """The attitude of a vehicle at rest from its accelerometer and magnetometer; the height from
    the baro (the first sample is the origin unless one was given); at rest, no bias known."""
    qw, qx, qy, qz = initial_attitude(accel[0], accel[1], accel[2], mag[0], mag[1], mag[2])
    for base in (X_Q, O_Q):
        m[base], m[base + 1], m[base + 2], m[base + 3] = qw, qx, qy, qz
    for i in range(3):
        m[X_V + i] = 0.0
        m[X_P + i] = 0.0
        m[X_BG + i] = 0.0
        m[X_BA + i] = 0.0
        m[O_V + i] = 0.0
        m[O_P + i] = 0.0
        m[K_DANG_CORR + i] = 0.0
        m[K_VEL_INTEG + i] = 0.0
        m[K_POS_INTEG + i] = 0.0
        m[K_ACC_DA + i] = 0.0
        m[K_ACC_DV + i] = 0.0
    if has_baro and m[K_HAS_H0] == 0.0:
        m[K_H0] = baro_alt
        m[K_HAS_H0] = 1.0
        m[K_BARO_N] = 0.0
    if has_baro:
        m[X_P + 2] = m[O_P + 2] = -(baro_alt - m[K_H0])
    for i in range(N * N):
        m[P0 + i] = 0.0
    sd = (INIT_ANGLE, INIT_ANGLE, INIT_HEADING, INIT_VELOCITY, INIT_VELOCITY, INIT_VELOCITY)
    for i in range(6):
        m[P0 + i * N + i] = sd[i] * sd[i]
    for i in range(6, 9):
        m[P0 + i * N + i] = INIT_POSITION * INIT_POSITION
    for i in range(9, 12):
        m[P0 + i * N + i] = INIT_GYRO_BIAS * INIT_GYRO_BIAS
    for i in range(12, 15):
        m[P0 + i * N + i] = INIT_ACCEL_BIAS * INIT_ACCEL_BIAS
    m[K_ACC_DT] = 0.0
    m[K_ACC_N] = 0.0
    m[K_ACC_HAS_MAG] = 0.0
    m[K_ACC_HAS_BARO] = 0.0
    m[K_IMU_COUNT] = 0.0
    m[K_OUT_NEXT] = 0.0
    m[K_GPS_COUNT] = 0.0
    m[K_AIDING] = 0.0
    m[K_ALIGNED] = 0.0
    m[K_T_HORIZON] = m[K_T_NOW]
    m[K_VEL_PASS_T] = m[K_POS_PASS_T] = m[K_HGT_PASS_T] = m[K_T_NOW]
    m[K_STARTED] = 1.0


@njit(inline=True)
def _inject(m: np.ndarray, gain: float) -> None:
    """The error state ``dx = P H^T (residual / S)`` into the nominal state, then ``dx = 0``."""
    pht = K_PHT
    tx, ty, tz = gain * m[pht], gain * m[pht + 1], gain * m[pht + 2]
    qw, qx, qy, qz = quat_product(m[X_Q], m[X_Q + 1], m[X_Q + 2], m[X_Q + 3], 1.0, 0.5 * tx, 0.5 * ty, 0.5 * tz)
    n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
    m[X_Q], m[X_Q + 1], m[X_Q + 2], m[X_Q + 3] = qw / n, qx / n, qy / n, qz / n
    for i in range(3):
        m[X_V + i] += gain * m[pht + 3 + i]
        m[X_P + i] += gain * m[pht + 6 + i]
        m[X_BG + i] += gain * m[pht + 9 + i]
        m[X_BA + i] += gain * m[pht + 12 + i]


@njit(signature=("f8(f8[::1], i8, f8, i8, f8, f8, f8, b1, i8, f8)",))
def _fuse(
    m: np.ndarray, ia: int, ha: float, ib: int, hb: float, residual: float, r: float, apply: bool, ic: int, hc: float
) -> float:  # fmt: skip
    """One scalar measurement ``z = H dx + noise`` (variance ``r``), ``H`` non-zero at ``ia`` (and
    ``ib``, ``ic`` unless -1), ``residual = z - h(x)``: its innovation test ratio
    ``residual^2 / (gate^2 S)``; when it is at most 1 and ``apply``, the error state it gives is
    put into the nominal state and ``P`` becomes ``(I - K H) P`` (symmetric as computed)."""
    pht = K_PHT
    for j in range(N):
        v = ha * m[P0 + j * N + ia]
        if ib >= 0:
            v += hb * m[P0 + j * N + ib]
        if ic >= 0:
            v += hc * m[P0 + j * N + ic]
        m[pht + j] = v
    s = ha * m[pht + ia] + r
    if ib >= 0:
        s += hb * m[pht + ib]
    if ic >= 0:
        s += hc * m[pht + ic]
    if not (s > 0.0):
        return math.inf
    gate = m[K_GATE]
    ratio = residual * residual / (gate * gate * s)
    if ratio > 1.0 or not apply:
        return ratio
    for j in range(N):
        kj = m[pht + j] / s
        row = P0 + j * N
        for k in range(N):
            m[row + k] -= kj * m[pht + k]
    for j in range(N):  # a variance stays positive whatever rounding did
        if m[P0 + j * N + j] < 1e-12:
            m[P0 + j * N + j] = 1e-12
    gain = residual / s
    _inject(m, gain)
    return ratio


@njit(signature=("void(f8[::1], i8, f8)",))
def _reset_state(m: np.ndarray, i: int, variance: float) -> None:
    """State ``i`` set anew: its covariance row and column cleared, its variance ``variance`` (a
    reset forgets what the filter knew of it)."""
    for j in range(N):
        m[P0 + i * N + j] = 0.0
        m[P0 + j * N + i] = 0.0
    m[P0 + i * N + i] = variance


@njit(signature=("void(f8[::1], i8, f8)",))
def _reset_block(m: np.ndarray, first: int, variance: float) -> None:
    """States ``first .. first + 2`` set anew (``_reset_state``)."""
    for i in range(first, first + 3):
        _reset_state(m, i, variance)


@njit(signature=("void(f8[::1], i8, f8, f8, f8)",))
def _shift_output(m: np.ndarray, base: int, dx: float, dy: float, dz: float) -> None:
    """Move the output predictor's velocity (``base`` = 5, its place in a ring entry) or position
    (8) by a correction or a reset's step, in every entry of its ring (``K_OUT_SHIFT``) and at the
    present."""
    o, shift = (O_V if base == 5 else O_P), K_OUT_SHIFT + base - 5
    m[shift] += dx
    m[shift + 1] += dy
    m[shift + 2] += dz
    m[o] += dx
    m[o + 1] += dy
    m[o + 2] += dz


@njit(inline=True)
def _turn(m: np.ndarray, q_at: int, ax: float, ay: float, az: float) -> None:
    """The quaternion at ``m[q_at]`` turned by the body-frame rotation vector ``a``: ``q (x) Exp(a)``,
    renormalised."""
    a2 = ax * ax + ay * ay + az * az
    if a2 > 0.0:
        if a2 < 1e-4:
            # a frame's turn (below 0.01 rad: 20 rad/s at 2 kHz): the series of cos(a/2) and
            # sin(a/2)/a in a^2, exact to double precision there (the next terms are below 1e-17),
            # without the sine, cosine and root a frame
            c = 1.0 - a2 * (0.125 - a2 / 384.0)
            s = 0.5 - a2 * (1.0 / 48.0 - a2 / 3840.0)
        else:
            angle = math.sqrt(a2)
            c = math.cos(0.5 * angle)
            s = math.sin(0.5 * angle) / angle
        qw, qx, qy, qz = quat_product(m[q_at], m[q_at + 1], m[q_at + 2], m[q_at + 3], c, s * ax, s * ay, s * az)
        n = math.sqrt(qw * qw + qx * qx + qy * qy + qz * qz)
        m[q_at], m[q_at + 1], m[q_at + 2], m[q_at + 3] = qw / n, qx / n, qy / n, qz / n


@njit(inline=True)
def _integrate(
    m: np.ndarray, v_at: int, p_at: int, r00: float, r01: float, r02: float, r10: float, r11: float, r12: float,
    r20: float, r21: float, r22: float, ux: float, uy: float, uz: float, g: float, dt: float,
) -> None:  # fmt: skip
    """Velocity and position (at ``m[v_at]``, ``m[p_at]``) over ``dt``: the body delta velocity ``u``
    rotated by ``R`` plus gravity, the position by the step's mean velocity (trapezoidal)."""
    dvn = r00 * ux + r01 * uy + r02 * uz
    dve = r10 * ux + r11 * uy + r12 * uz
    dvd = r20 * ux + r21 * uy + r22 * uz + g * dt
    for i, d in ((0, dvn), (1, dve), (2, dvd)):
        v = m[v_at + i]
        m[v_at + i] = v + d
        m[p_at + i] += (v + 0.5 * d) * dt


@njit
def _predict(m: np.ndarray, e: int) -> None:
    """One filter step at the horizon from the step's IMU entry at ``m[e]``: the nominal state and
    the covariance (``generated.predict_covariance``)."""
    dt = m[e + 6]
    g = m[K_G]
    ax = m[e] - m[X_BG] * dt
    ay = m[e + 1] - m[X_BG + 1] * dt
    az = m[e + 2] - m[X_BG + 2] * dt
    ux = m[e + 3] - m[X_BA] * dt
    uy = m[e + 4] - m[X_BA + 1] * dt
    uz = m[e + 5] - m[X_BA + 2] * dt
    qw, qx, qy, qz = m[X_Q], m[X_Q + 1], m[X_Q + 2], m[X_Q + 3]
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries(qw, qx, qy, qz)
    predict_covariance(
        m, P0, r00, r01, r02, r10, r11, r12, r20, r21, r22, ax, ay, az, ux, uy, uz, dt,
        m[K_VAR_GYRO] * dt, m[K_VAR_ACCEL] * dt, m[K_VAR_BG] * dt, m[K_VAR_BA] * dt,
    )  # fmt: skip
    # the step's delta velocity is in the body frame of the step's start (ekf_update rotates it there)
    _integrate(m, X_V, X_P, r00, r01, r02, r10, r11, r12, r20, r21, r22, ux, uy, uz, g, dt)
    _turn(m, X_Q, ax, ay, az)
    # variances within bounds (EKF2 constrains them too): a long unaided flight must not overflow
    for i in range(N):
        k = P0 + i * N + i
        if m[k] > 1e6:
            m[k] = 1e6
    # an accelerometer bias is learned only on an axis near the vertical (EKF2's accel bias
    # inhibition): on a horizontal axis it is the tilt's twin, and GPS velocity noise would walk
    # the pair along the direction nothing observes; its covariance is kept apart, its value held
    rz = (r20, r21, r22)
    for i in range(3):
        if abs(rz[i]) < ACCEL_BIAS_AXIS:
            j = 12 + i
            for k in range(N):
                if k != j:
                    m[P0 + j * N + k] = 0.0
                    m[P0 + k * N + j] = 0.0
    m[K_T_HORIZON] += dt


@njit
def _fuse_gps(m: np.ndarray, age: float, pn: float, pe: float, pd: float, vn: float, ve: float, vd: float,
              an: float, ae: float, ad: float) -> None:  # fmt: skip
    """A GPS fix ``age`` s older than the horizon: velocity (N, E, D) and position (N, E), each
    against the state taken back by ``age`` (the world acceleration ``a.`` of the last step)."""
    t = m[K_T_HORIZON]
    if m[K_AIDING] == 0.0:
        if m[K_ALIGNED] == 0.0:
            return
        # aiding starts: velocity and position set to the fix's, the output predictor moved alike
        new_v = (vn + an * age, ve + ae * age, vd + ad * age)
        new_p = (pn + vn * age, pe + ve * age)
        _shift_output(m, 5, new_v[0] - m[X_V], new_v[1] - m[X_V + 1], new_v[2] - m[X_V + 2])
        _shift_output(m, 8, new_p[0] - m[X_P], new_p[1] - m[X_P + 1], 0.0)
        for i in range(3):
            m[X_V + i] = new_v[i]
        m[X_P], m[X_P + 1] = new_p[0], new_p[1]
        _reset_block(m, 3, m[K_R_GPS_VEL])
        _reset_block(m, 6, m[K_R_GPS_POS])
        m[P0 + 8 * N + 8] = INIT_POSITION * INIT_POSITION
        m[K_AIDING] = 1.0
        m[K_GPS_T] = t
        m[K_GPS_HGT_OFFSET] = -m[X_P + 2] + pd
        m[K_VEL_PASS_T] = m[K_POS_PASS_T] = t
        m[K_EVENTS] = int(m[K_EVENTS]) | EV_GPS_START
        return
    m[K_GPS_T] = t
    # velocity: all three axes pass their gates, or none is fused (EKF2)
    r_vel = m[K_R_GPS_VEL]
    residuals = (vn - (m[X_V] - an * age), ve - (m[X_V + 1] - ae * age), vd - (m[X_V + 2] - ad * age))
    worst = 0.0
    for i in range(3):
        worst = max(worst, _fuse(m, 3 + i, 1.0, -1, 0.0, residuals[i], r_vel, False, -1, 0.0))
        m[K_INNOV_VEL + i] = residuals[i]
    m[K_TR_VEL] = worst
    if worst <= 1.0:
        for i in range(3):
            residual = (vn, ve, vd)[i] - (m[X_V + i] - (an, ae, ad)[i] * age)
            _fuse(m, 3 + i, 1.0, -1, 0.0, residual, r_vel, True, -1, 0.0)
        m[K_VEL_PASS_T] = t
        m[K_FAULTS] = int(m[K_FAULTS]) & ~FAULT_VEL_REJECTED
    else:
        m[K_FAULTS] = int(m[K_FAULTS]) | FAULT_VEL_REJECTED
        if t - m[K_VEL_PASS_T] > RESET_S:
            _shift_output(m, 5, residuals[0], residuals[1], residuals[2])
            m[X_V], m[X_V + 1], m[X_V + 2] = m[X_V] + residuals[0], m[X_V + 1] + residuals[1], m[X_V + 2] + residuals[2]
            _reset_block(m, 3, r_vel)
            m[K_VEL_PASS_T] = t
            m[K_EVENTS] = int(m[K_EVENTS]) | EV_VEL_RESET
    # horizontal position: both axes, or neither; a rejection is a glitch
    r_pos = m[K_R_GPS_POS]
    rn = pn - (m[X_P] - m[X_V] * age)
    re = pe - (m[X_P + 1] - m[X_V + 1] * age)
    m[K_INNOV_POS], m[K_INNOV_POS + 1] = rn, re
    worst = max(
        _fuse(m, 6, 1.0, -1, 0.0, rn, r_pos, False, -1, 0.0), _fuse(m, 7, 1.0, -1, 0.0, re, r_pos, False, -1, 0.0)
    )
    m[K_TR_POS] = worst
    faults = int(m[K_FAULTS])
    if worst <= 1.0:
        _fuse(m, 6, 1.0, -1, 0.0, rn, r_pos, True, -1, 0.0)
        _fuse(m, 7, 1.0, -1, 0.0, pe - (m[X_P + 1] - m[X_V + 1] * age), r_pos, True, -1, 0.0)
        m[K_POS_PASS_T] = t
        if faults & FAULT_GPS_GLITCH:
            m[K_FAULTS] = faults & ~FAULT_GPS_GLITCH
            m[K_EVENTS] = int(m[K_EVENTS]) | EV_GPS_GLITCH_CLEARED
    else:
        if not faults & FAULT_GPS_GLITCH:
            m[K_FAULTS] = faults | FAULT_GPS_GLITCH
            m[K_EVENTS] = int(m[K_EVENTS]) | EV_GPS_GLITCH
        if t - m[K_POS_PASS_T] > RESET_S:  # the fix has moved for good: follow it (EKF2 does)
            _shift_output(m, 8, rn, re, 0.0)
            m[X_P] += rn
            m[X_P + 1] += re
            _reset_block(m, 6, r_pos)
            m[P0 + 8 * N + 8] = INIT_POSITION * INIT_POSITION
            m[K_POS_PASS_T] = t
            m[K_FAULTS] = int(m[K_FAULTS]) & ~FAULT_GPS_GLITCH
            m[K_EVENTS] = int(m[K_EVENTS]) | EV_POS_RESET
    # height from the GPS while the baro is out
    if faults & FAULT_BARO:
        residual = -(pd - m[K_GPS_HGT_OFFSET]) - (-(m[X_P + 2] - m[X_V + 2] * age))
        _fuse(m, 8, -1.0, -1, 0.0, residual, m[K_R_GPS_HGT], True, -1, 0.0)
    else:  # the offset between the GPS's height and the filter's, for when it is needed
        m[K_GPS_HGT_OFFSET] += 0.02 * ((pd - m[X_P + 2]) - m[K_GPS_HGT_OFFSET])


@njit
def _fuse_step(m: np.ndarray, e: int, an: float, ae: float, ad: float) -> None:
    """The measurements of the step at ``m[e]`` that has just been predicted to the horizon."""
    t = m[K_T_HORIZON]
    dt = m[e + 6]
    # GPS fixes whose time the horizon has passed, oldest first
    count = int(m[K_GPS_COUNT])
    while count > 0:
        first = (int(m[K_GPS_NEXT]) - count) % GPS_RING
        f = GPS0 + first * GPS_ENTRY
        age = t - m[f]
        if age < -1e-9:
            break
        _fuse_gps(m, max(age, 0.0), m[f + 1], m[f + 2], m[f + 3], m[f + 4], m[f + 5], m[f + 6], an, ae, ad)
        count -= 1
    m[K_GPS_COUNT] = count
    if m[K_AIDING] != 0.0 and t - m[K_GPS_T] > GPS_TIMEOUT_S:
        m[K_AIDING] = 0.0
        m[K_EVENTS] = int(m[K_EVENTS]) | EV_GPS_LOST
    if m[K_AT_REST] != 0.0:  # at rest its velocity is zero, whatever the GPS says (EKF2's zero velocity update)
        for i in range(3):
            _fuse(m, 3 + i, 1.0, -1, 0.0, -m[X_V + i], ZERO_VELOCITY_R, True, -1, 0.0)
    qw, qx, qy, qz = m[X_Q], m[X_Q + 1], m[X_Q + 2], m[X_Q + 3]
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries(qw, qx, qy, qz)
    g = m[K_G]
    if m[K_AIDING] == 0.0:
        # the accelerometer as gravity, while it reads close to 1 g
        fx = m[e + 3] / dt - m[X_BA]
        fy = m[e + 4] / dt - m[X_BA + 1]
        fz = m[e + 5] / dt - m[X_BA + 2]
        norm = math.sqrt(fx * fx + fy * fy + fz * fz)
        worst = 0.0
        if abs(norm - g) < GRAVITY_GATE * g:
            rows = gravity_jacobian(r20, r21, r22, g)
            expected = (-g * r20, -g * r21, -g * r22)
            measured = (fx, fy, fz)
            for i in range(3):
                h = rows[i]
                # each row has two non-zero entries: the one on the diagonal is 0
                ia, ib = (1, 2) if i == 0 else ((0, 2) if i == 1 else (0, 1))
                residual = measured[i] - expected[i]
                worst = max(worst, _fuse(m, ia, h[ia], ib, h[ib], residual, m[K_R_GRAVITY], True, -1, 0.0))
                r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries(
                    m[X_Q], m[X_Q + 1], m[X_Q + 2], m[X_Q + 3]
                )
                expected = (-g * r20, -g * r21, -g * r22)
        m[K_TR_GRAV] = worst
    # tilt aligned: its standard deviation below TILT_ALIGNED_RAD
    if m[K_ALIGNED] == 0.0 and _p(m, 0, 0) + _p(m, 1, 1) < TILT_ALIGNED_RAD * TILT_ALIGNED_RAD:
        m[K_ALIGNED] = 1.0
    # the baro's height, taken back to the sample's time
    if m[e + 13] != 0.0:
        baro = m[e + 11]
        faults = int(m[K_FAULTS])
        if m[K_HAS_H0] == 0.0:  # the first baro after the start: the origin's height, where the filter is
            m[K_H0] = baro + m[X_P + 2]
            m[K_HAS_H0] = 1.0
        if m[K_AT_REST] == 0.0 and m[K_BARO_N] >= BARO_ORIGIN_SAMPLES:
            m[K_BARO_N] = max(m[K_BARO_N], BARO_REST_SAMPLES)  # it has moved: the origin is set
        averaging = m[K_BARO_N] < (BARO_REST_SAMPLES if m[K_AT_REST] != 0.0 else BARO_ORIGIN_SAMPLES)
        if averaging:  # the origin is the mean of the first samples, not one: they are not fused meanwhile
            m[K_BARO_N] += 1.0
            m[K_H0] += (baro + m[X_P + 2] - m[K_H0]) / (m[K_BARO_N] + 1.0)
            if m[K_BARO_N] > BARO_ORIGIN_SAMPLES:
                # at rest, a sample also tells the height about the origin it has just moved: the
                # residual about the new mean is zero on average, so it is fused as zero (the
                # covariance learns the height, the state stays where the mean put it)
                _fuse(m, 8, -1.0, -1, 0.0, 0.0, m[K_R_BARO], True, -1, 0.0)
        if baro == m[K_BARO_LAST]:
            m[K_BARO_SAME] += 1.0
        else:
            m[K_BARO_SAME] = 0.0
            if faults & FAULT_BARO:  # it moves again: back to the baro, the height reset to it
                m[K_FAULTS] = faults = faults & ~FAULT_BARO
                height = baro - m[K_H0]
                _shift_output(m, 8, 0.0, 0.0, -height - m[X_P + 2])
                m[X_P + 2] = -height
                m[P0 + 8 * N + 8] = m[K_R_BARO]
                m[K_HGT_PASS_T] = t
                m[K_EVENTS] = int(m[K_EVENTS]) | EV_BARO_OK
        m[K_BARO_LAST] = baro
        if m[K_BARO_SAME] >= BARO_STUCK_SAMPLES and m[K_BARO_NOISY] != 0.0 and not faults & FAULT_BARO:
            m[K_FAULTS] = faults = faults | FAULT_BARO
            m[K_EVENTS] = int(m[K_EVENTS]) | EV_BARO_STUCK
        if not faults & FAULT_BARO and not averaging:
            age = m[e + 12]
            residual = (baro - m[K_H0]) - (-(m[X_P + 2] - m[X_V + 2] * age))
            m[K_INNOV_HGT] = residual
            ratio = _fuse(m, 8, -1.0, -1, 0.0, residual, m[K_R_BARO], True, -1, 0.0)
            m[K_TR_HGT] = ratio
            if ratio <= 1.0:
                m[K_HGT_PASS_T] = t
            elif t - m[K_HGT_PASS_T] > HEIGHT_RESET_S:
                # a baro that moves (not stuck) but disagrees for a second: the filter's height is
                # what went wrong (a shock it did not feel, say); take the baro's, as EKF2 resets
                height = baro - m[K_H0]
                _shift_output(m, 8, 0.0, 0.0, -height - m[X_P + 2])
                m[X_P + 2] = -height
                _reset_state(m, 8, m[K_R_BARO])
                m[P0 + 5 * N + 5] = max(m[P0 + 5 * N + 5], INIT_VELOCITY * INIT_VELOCITY)
                m[K_HGT_PASS_T] = t
                m[K_EVENTS] = int(m[K_EVENTS]) | EV_HGT_RESET
    # the magnetometer's heading: the field, levelled by the estimated tilt, points north
    if m[e + 10] != 0.0:
        bx, by, bz = m[e + 7], m[e + 8], m[e + 9]
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries(m[X_Q], m[X_Q + 1], m[X_Q + 2], m[X_Q + 3])
        hn = r00 * bx + r01 * by + r02 * bz
        he = r10 * bx + r11 * by + r12 * bz
        horizontal = hn * hn + he * he
        if horizontal > 1e-6:
            residual = math.atan2(he, hn)  # 0 - (-atan2): the levelled field should point north
            h0, h1, h2 = heading_jacobian(r00, r01, r02, r10, r11, r12, bx, by, bz)
            m[K_INNOV_MAG] = residual
            m[K_TR_MAG] = _fuse(m, 0, h0, 1, h1, residual, m[K_R_MAG] / horizontal, True, 2, h2)


@njit
def _correct_output(m: np.ndarray) -> None:
    """The output predictor pulled toward the horizon's state (EKF2's correctOutputStates)."""
    frames = int(m[K_L_OUT])
    start = IMU0 + int(m[K_L_IMU]) * IMU_ENTRY
    t = m[K_T_HORIZON]
    newest = int(m[K_OUT_NEXT]) - 1
    # the entry at the horizon: the newest not after it, looked for from where the frames' length
    # puts it (a search from the newest walked 240 entries a step at 2 kHz)
    frame = m[K_DT_IMU]
    back = min(max(int((m[K_T_NOW] - t) / frame) - 1, 0), frames - 1)
    while back > 0 and m[start + ((newest - back + 1) % frames) * OUT_ENTRY] <= t + 1e-9:
        back -= 1
    while back < frames and m[start + ((newest - back) % frames) * OUT_ENTRY] > t + 1e-9:
        back += 1
    if back == frames:
        return
    e = start + ((newest - back) % frames) * OUT_ENTRY
    # attitude: q_err = q^* (x) q_out at the horizon; the output turns back by it, a little a frame
    ew, ex, ey, ez = quat_product(m[X_Q], -m[X_Q + 1], -m[X_Q + 2], -m[X_Q + 3], m[e + 1], m[e + 2], m[e + 3], m[e + 4])
    sign = -2.0 if ew >= 0.0 else 2.0
    gain = 0.5 * frame / max(m[K_T_NOW] - t, frame)
    m[K_DANG_CORR] = sign * ex * gain
    m[K_DANG_CORR + 1] = sign * ey * gain
    m[K_DANG_CORR + 2] = sign * ez * gain
    step = m[K_PERIOD]
    vel_gain = step / TAU_VEL_S
    pos_gain = step / TAU_POS_S
    # EKF2's third-order complementary filter: a proportional and a tenth of an integral correction
    for base, state, integral, gain in ((5, X_V, K_VEL_INTEG, vel_gain), (8, X_P, K_POS_INTEG, pos_gain)):
        shift = K_OUT_SHIFT + base - 5  # the ring's velocity (base 5) or position (8) shift
        ex = m[state] - m[e + base] - m[shift]
        ey = m[state + 1] - m[e + base + 1] - m[shift + 1]
        ez = m[state + 2] - m[e + base + 2] - m[shift + 2]
        m[integral] += ex
        m[integral + 1] += ey
        m[integral + 2] += ez
        i2 = gain * gain * 0.1
        _shift_output(
            m, base, ex * gain + m[integral] * i2, ey * gain + m[integral + 1] * i2, ez * gain + m[integral + 2] * i2
        )


@njit
def _output_step(m: np.ndarray, gyro: np.ndarray, accel: np.ndarray, dt: float) -> None:
    """The present state integrated over one IMU frame, and kept in the output ring."""
    g = m[K_G]
    ax = (gyro[0] - m[X_BG]) * dt + m[K_DANG_CORR]
    ay = (gyro[1] - m[X_BG + 1]) * dt + m[K_DANG_CORR + 1]
    az = (gyro[2] - m[X_BG + 2]) * dt + m[K_DANG_CORR + 2]
    qw, qx, qy, qz = m[O_Q], m[O_Q + 1], m[O_Q + 2], m[O_Q + 3]
    # the frame's specific force in the attitude at the frame's start, as the filter's steps take it
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries(qw, qx, qy, qz)
    _turn(m, O_Q, ax, ay, az)
    ux = (accel[0] - m[X_BA]) * dt
    uy = (accel[1] - m[X_BA + 1]) * dt
    uz = (accel[2] - m[X_BA + 2]) * dt
    _integrate(m, O_V, O_P, r00, r01, r02, r10, r11, r12, r20, r21, r22, ux, uy, uz, g, dt)
    for i in range(3):
        m[K_RATE + i] = gyro[i] - m[X_BG + i]
    frames = int(m[K_L_OUT])
    k = int(m[K_OUT_NEXT]) % frames
    e = IMU0 + int(m[K_L_IMU]) * IMU_ENTRY + k * OUT_ENTRY
    m[e] = m[K_T_NOW]
    for i in range(4):
        m[e + 1 + i] = m[O_Q + i]
    for i in range(6):  # velocity and position (O_P follows O_V), less the shift so far
        m[e + 5 + i] = m[O_V + i] - m[K_OUT_SHIFT + i]
    m[K_OUT_NEXT] = (k + 1) % frames


# what a sensor can read at all: beyond it a sample is as bad as a NaN (the ranges of an
# MPU-6000-class IMU, 2000 deg/s and 16 g, a compass, a baro on this planet, a GPS fix near home)
GYRO_RANGE = 35.0  # rad/s
ACCEL_RANGE = 160.0  # m/s^2
MAG_RANGE = 10.0  # gauss
BARO_RANGE = (-1000.0, 20000.0)  # m above sea level
GPS_POSITION_RANGE = 1e6  # m from the origin
GPS_VELOCITY_RANGE = 500.0  # m/s
SATURATED = 10.0  # up to this many times an IMU's range a sample is a saturated reading; beyond, garbage


@njit(inline=True)
def _finite3(v: np.ndarray, limit: float = math.inf) -> bool:
    """Each of the three is finite and within +-limit."""
    return abs(v[0]) <= limit and abs(v[1]) <= limit and abs(v[2]) <= limit


@njit(export="void(f8[::1], f8[::1], f8[::1], f8[::1], f8, b1, f8[::1], f8[::1], b1, f8)")
def ekf_update(
    m: np.ndarray,
    gyro: np.ndarray,
    accel: np.ndarray,
    mag: np.ndarray,
    baro_alt: float,
    has_baro: bool,
    gps_position: np.ndarray,
    gps_velocity: np.ndarray,
    has_gps: bool,
    dt: float,
) -> None:
    """One IMU frame into the filter ``m`` (``ekf_configure``d), in place: gyro (rad/s),
    accelerometer (m/s^2), magnetometer (any unit; its direction is used) in the body frame; a new
    baro sample (m above sea level) when ``has_baro``; a new GPS fix (NED position about the
    origin, m, and velocity, m/s), as the receiver delivers it now, when ``has_gps``."""
    if not (dt > 0.0 and dt < 1.0):
        return
    events = int(m[K_EVENTS])
    # a sample past the sensor's range (a touchdown's shock) reads as the range, as the sensor
    # clips; one far past it, or not finite, is no sample: the last good one stands in
    if not _finite3(gyro, GYRO_RANGE):
        if _finite3(gyro, SATURATED * GYRO_RANGE):
            for i in range(3):
                m[K_CLIPPED + i] = min(max(gyro[i], -GYRO_RANGE), GYRO_RANGE)
            gyro = m[K_CLIPPED : K_CLIPPED + 3]
        else:
            events |= EV_BAD_IMU
            gyro = m[K_LAST_GYRO : K_LAST_GYRO + 3]
    if not _finite3(accel, ACCEL_RANGE):
        if _finite3(accel, SATURATED * ACCEL_RANGE):
            for i in range(3):
                m[K_CLIPPED + 3 + i] = min(max(accel[i], -ACCEL_RANGE), ACCEL_RANGE)
            accel = m[K_CLIPPED + 3 : K_CLIPPED + 6]
        else:
            events |= EV_BAD_IMU
            accel = m[K_LAST_ACCEL : K_LAST_ACCEL + 3]
    has_mag = _finite3(mag, MAG_RANGE) and mag[0] * mag[0] + mag[1] * mag[1] + mag[2] * mag[2] > 1e-12
    if not has_mag:
        events |= EV_BAD_MAG
    if has_baro and not BARO_RANGE[0] <= baro_alt <= BARO_RANGE[1]:
        has_baro = False
        events |= EV_BAD_BARO
    if has_gps and not (_finite3(gps_position, GPS_POSITION_RANGE) and _finite3(gps_velocity, GPS_VELOCITY_RANGE)):
        has_gps = False
        events |= EV_BAD_GPS
    m[K_EVENTS] = events
    if m[K_STARTED] == 0.0:
        if not (has_mag and _finite3(gyro, GYRO_RANGE) and _finite3(accel, ACCEL_RANGE)):
            return  # nothing good yet to start from
        an = accel[0] * accel[0] + accel[1] * accel[1] + accel[2] * accel[2]
        if not an > 1.0:
            return
        _initialise(m, accel, mag, baro_alt, has_baro)
    for i in range(3):
        m[K_LAST_GYRO + i] = gyro[i]
        m[K_LAST_ACCEL + i] = accel[i]
    m[K_T_NOW] += dt
    m[K_ELAPSED] += dt
    now = m[K_T_NOW]
    _output_step(m, gyro, accel, dt)
    if has_gps:
        k = int(m[K_GPS_NEXT])
        f = GPS0 + k * GPS_ENTRY
        m[f] = now - dt - m[K_DELAY]  # measured at this frame's start, delivered late
        for i in range(3):
            m[f + 1 + i] = gps_position[i]
            m[f + 4 + i] = gps_velocity[i]
        m[K_GPS_NEXT] = (k + 1) % GPS_RING
        m[K_GPS_COUNT] = min(m[K_GPS_COUNT] + 1.0, float(GPS_RING))
    # the step's delta angle and velocity (the velocity in the step's first frame, to first order)
    ax, ay, az = m[K_ACC_DA], m[K_ACC_DA + 1], m[K_ACC_DA + 2]
    fx, fy, fz = accel[0] * dt, accel[1] * dt, accel[2] * dt
    m[K_ACC_DV] += fx + (ay * fz - az * fy)
    m[K_ACC_DV + 1] += fy + (az * fx - ax * fz)
    m[K_ACC_DV + 2] += fz + (ax * fy - ay * fx)
    for i in range(3):
        m[K_ACC_DA + i] += gyro[i] * dt
    m[K_ACC_DT] += dt
    if has_mag:
        m[K_ACC_MAG], m[K_ACC_MAG + 1], m[K_ACC_MAG + 2] = mag[0], mag[1], mag[2]
        m[K_ACC_HAS_MAG] = 1.0
    if has_baro:
        m[K_ACC_BARO] = baro_alt
        m[K_ACC_BARO_AGE] = 0.0
        m[K_ACC_HAS_BARO] = 1.0
    m[K_ACC_BARO_AGE] += dt  # a sample is of its frame's start; the step ends at the frame's end
    if m[K_ACC_DT] < m[K_PERIOD] - 0.5 * dt:
        return
    # the step joins the ring; the oldest one, once the ring is full, is flown at the horizon
    steps = int(m[K_L_IMU])
    k = int(m[K_IMU_NEXT]) % steps
    e = IMU0 + k * IMU_ENTRY
    for i in range(3):
        m[e + i] = m[K_ACC_DA + i]
        m[e + 3 + i] = m[K_ACC_DV + i]
        m[e + 7 + i] = m[K_ACC_MAG + i]
        m[K_ACC_DA + i] = 0.0
        m[K_ACC_DV + i] = 0.0
    m[e + 6] = m[K_ACC_DT]
    m[e + 10] = m[K_ACC_HAS_MAG]
    m[e + 11] = m[K_ACC_BARO]
    m[e + 12] = m[K_ACC_BARO_AGE]
    m[e + 13] = m[K_ACC_HAS_BARO]
    m[K_ACC_DT] = 0.0
    m[K_ACC_HAS_MAG] = 0.0
    m[K_ACC_HAS_BARO] = 0.0
    m[K_IMU_NEXT] = (k + 1) % steps
    count = int(m[K_IMU_COUNT]) + 1
    if count < steps:
        m[K_IMU_COUNT] = count
        return
    m[K_IMU_COUNT] = steps - 1
    oldest = IMU0 + ((k + 1) % steps) * IMU_ENTRY  # the ring is full: the entry after the newest
    vn, ve, vd = m[X_V], m[X_V + 1], m[X_V + 2]
    _predict(m, oldest)
    step = m[oldest + 6]
    _fuse_step(m, oldest, (m[X_V] - vn) / step, (m[X_V + 1] - ve) / step, (m[X_V + 2] - vd) / step)
    _correct_output(m)
    if not _healthy(m):  # never hold a NaN: start again from the next frame's sensors
        m[K_STARTED] = 0.0
        m[K_EVENTS] = int(m[K_EVENTS]) | EV_FILTER_RESET


@njit
def _healthy(m: np.ndarray) -> bool:
    """Every state, covariance and output entry is finite (a loop: numba compiles it without allocating)."""
    for i in range(X_Q, P0 + N * N):  # noqa: SIM110
        if not math.isfinite(m[i]):
            return False
    return True


def tilt_sigma(m: np.ndarray) -> float:
    """The tilt's standard deviation (rad)."""
    return math.sqrt(max(m[P0] + m[P0 + N + 1], 0.0))


def heading_sigma(m: np.ndarray) -> float:
    """The heading's standard deviation (rad), the body-frame attitude error's about the vertical."""
    r = rotation_entries(m[X_Q], m[X_Q + 1], m[X_Q + 2], m[X_Q + 3])
    d = np.array([r[6], r[7], r[8]])  # the world's down in the body
    p = np.array([[m[P0 + i * N + j] for j in range(3)] for i in range(3)])
    return math.sqrt(max(float(d @ p @ d), 0.0))
