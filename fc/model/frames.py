"""Frames and quaternion math, in the one convention of the project (PAPER_NOTES section 1).

- World frame NED, body frame FRD, altitude ``h = -z``.
- Unit quaternions are Hamilton ``[w, x, y, z]`` and rotate body vectors into the world frame,
  exactly as MAVLink's ATTITUDE_QUATERNION: ``v_world = R(q) v_body``.
- Euler angles are ZYX (yaw applied first): ``q = qz(yaw) * qy(pitch) * qx(roll)``; the paper's
  theta_x, theta_y, theta_z are roll, pitch, yaw.
- Radians inside; degrees only at the user's edge.

Every function is a compiled kernel (see ``fc.kernels.jit``) that also runs as plain Python, but
the conversions between NED and latitude/longitude (plain Python, for the links) and the last two,
which are numpy over one value or many.
"""

import math

import numpy as np

from fc.kernels.jit import njit

GPS_ORIGIN = (47.397742, 8.545594, 488.0)
"""Latitude, longitude (deg) and altitude AMSL (m) of the local NED origin, which is also home:
PX4 SITL's default home. The plant's HIL_GPS and fc's HOME_POSITION both use it."""
EARTH_RADIUS_M = 6_371_000.0
"""The sphere of the flat-earth conversion between NED about GPS_ORIGIN and latitude/longitude."""


def ned_to_geodetic(north: float, east: float, down: float) -> tuple[float, float, float]:
    """Latitude, longitude (deg) and altitude AMSL (m) of a NED position about GPS_ORIGIN (flat
    earth: good to millimetres over the kilometres a multicopter flies)."""
    lat0, lon0, alt0 = GPS_ORIGIN
    lat = lat0 + math.degrees(north / EARTH_RADIUS_M)
    lon = lon0 + math.degrees(east / (EARTH_RADIUS_M * math.cos(math.radians(lat0))))
    return lat, lon, alt0 - down


def geodetic_to_ned(lat: float, lon: float, alt: float) -> tuple[float, float, float]:
    """``ned_to_geodetic``'s inverse."""
    lat0, lon0, alt0 = GPS_ORIGIN
    north = math.radians(lat - lat0) * EARTH_RADIUS_M
    east = math.radians(lon - lon0) * EARTH_RADIUS_M * math.cos(math.radians(lat0))
    return north, east, alt0 - alt


@njit
def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product ``p * q`` (the paper's otimes)."""
    w, x, y, z = quat_product(p[0], p[1], p[2], p[3], q[0], q[1], q[2], q[3])
    return np.array([w, x, y, z])


@njit(inline=True)
def quat_product(
    pw: float, px: float, py: float, pz: float, qw: float, qx: float, qy: float, qz: float
) -> tuple[float, float, float, float]:
    """``quat_multiply`` of two quaternions given as scalars: the kernels that allocate nothing
    (the control laws) build their quaternion errors from it."""
    return (
        pw * qw - px * qx - py * qy - pz * qz,
        pw * qx + px * qw + py * qz - pz * qy,
        pw * qy - px * qz + py * qw + pz * qx,
        pw * qz + px * qy - py * qx + pz * qw,
    )


@njit
def quat_conjugate(q: np.ndarray) -> np.ndarray:
    """``q^*``: the inverse rotation of a unit quaternion."""
    return np.array([q[0], -q[1], -q[2], -q[3]])


@njit
def quat_normalize(q: np.ndarray) -> np.ndarray:
    """``q / |q|``; the caller guarantees ``q != 0``."""
    n = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return np.array([q[0] / n, q[1] / n, q[2] / n, q[3] / n])


@njit(export="f8[:, ::1](f8[:])")
def quat_to_rotation(q: np.ndarray) -> np.ndarray:
    """``R(q)``, the body -> world rotation matrix of a unit quaternion."""
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = rotation_entries(q[0], q[1], q[2], q[3])
    return np.array([[r00, r01, r02], [r10, r11, r12], [r20, r21, r22]])


@njit(inline=True)
def rotation_entries(w: float, x: float, y: float, z: float) -> tuple:
    """The nine entries of ``R(q)``, row by row, as scalars: the kernels that allocate nothing
    (the proposed law, the IMU model) build their rotations from these."""
    return (
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    )


@njit
def rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``R(q) v``: a body vector expressed in the world frame."""
    return mat_vec(quat_to_rotation(q), v)


@njit(export="f8[::1](f8, f8, f8)")
def euler_to_quat(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """ZYX Euler angles (rad) -> unit quaternion ``qz(yaw) * qy(pitch) * qx(roll)``."""
    w, x, y, z = euler_to_quat_of(roll, pitch, yaw)
    return np.array([w, x, y, z])


@njit(inline=True)
def euler_to_quat_of(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """``euler_to_quat`` as four scalars (for the kernels that allocate nothing)."""
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    return (
        cy * cp * cr + sy * sp * sr,
        cy * cp * sr - sy * sp * cr,
        cy * sp * cr + sy * cp * sr,
        sy * cp * cr - cy * sp * sr,
    )


GIMBAL_LOCK_TOLERANCE = 1e-14
"""|sin(pitch)| within this of 1 is treated as exactly +-90 deg of pitch."""


@njit(export="UniTuple(f8, 3)(f8[:])")
def quat_to_euler(q: np.ndarray) -> tuple:
    """Unit quaternion -> ZYX Euler angles ``(roll, pitch, yaw)`` in rad.

    Pitch is in [-pi/2, pi/2]. At pitch = +-90 deg (gimbal lock) only roll -+ yaw is defined;
    there yaw is reported as 0 and roll carries the whole angle, so the three angles still
    describe the same rotation. That singularity is why the attitude laws use quaternions.
    """
    return quat_to_euler_of(q[0], q[1], q[2], q[3])


@njit(inline=True)
def quat_to_euler_of(w: float, x: float, y: float, z: float) -> tuple:
    """``quat_to_euler`` of the quaternion's four scalars."""
    s = 2.0 * (w * y - z * x)
    if abs(s) >= 1.0 - GIMBAL_LOCK_TOLERANCE:
        # R = Ry(+-90) Rx(roll) when yaw = 0: roll from the second row of R.
        pitch = math.copysign(0.5 * math.pi, s)
        roll = math.atan2(2.0 * (w * x - y * z), 1.0 - 2.0 * (x * x + z * z))
        return roll, pitch, 0.0
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(s)
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


@njit
def euler_rate_matrix(roll: float, pitch: float) -> np.ndarray:
    """``W(eta)``: ZYX Euler-angle rates -> body angular velocity, ``Omega = W deta``."""
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    return np.array(
        [
            [1.0, 0.0, -sp],
            [0.0, cr, sr * cp],
            [0.0, -sr, cr * cp],
        ]
    )


@njit
def euler_rate_matrix_derivative(roll: float, pitch: float, droll: float, dpitch: float) -> np.ndarray:
    """``dW/dt`` along a trajectory with Euler rates ``droll, dpitch`` (W does not depend on yaw)."""
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    return np.array(
        [
            [0.0, 0.0, -cp * dpitch],
            [0.0, -sr * droll, cr * cp * droll - sr * sp * dpitch],
            [0.0, -cr * droll, -sr * cp * droll - cr * sp * dpitch],
        ]
    )


@njit
def euler_rate_matrix_inverse(roll: float, pitch: float) -> np.ndarray:
    """``W^-1``: body angular velocity -> ZYX Euler rates; singular at pitch = +-90 deg."""
    sr, cr = math.sin(roll), math.cos(roll)
    tp, cp = math.tan(pitch), math.cos(pitch)
    return np.array(
        [
            [1.0, sr * tp, cr * tp],
            [0.0, cr, -sr],
            [0.0, sr / cp, cr / cp],
        ]
    )


@njit
def euler_rate_matrix_inverse_derivative(roll: float, pitch: float, droll: float, dpitch: float) -> np.ndarray:
    """``d(W^-1)/dt`` along a trajectory with Euler rates ``droll, dpitch``."""
    sr, cr = math.sin(roll), math.cos(roll)
    sp, cp = math.sin(pitch), math.cos(pitch)
    tp = sp / cp
    sec2 = 1.0 / (cp * cp)
    return np.array(
        [
            [0.0, cr * tp * droll + sr * sec2 * dpitch, -sr * tp * droll + cr * sec2 * dpitch],
            [0.0, -sr * droll, -cr * droll],
            [0.0, (cr * cp * droll + sr * sp * dpitch) * sec2, (-sr * cp * droll + cr * sp * dpitch) * sec2],
        ]
    )


@njit
def mat_vec(a: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``a @ v`` for a 3x3 matrix and a 3-vector, written out: numba sends ``@`` to BLAS, which
    costs ~200 ns on arrays this small (most of a controller tick)."""
    out = np.empty(3)
    for i in range(3):
        out[i] = a[i, 0] * v[0] + a[i, 1] * v[1] + a[i, 2] * v[2]
    return out


@njit
def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` for 3-vectors (``np.cross`` is slow on tiny arrays)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@njit
def quats_to_euler(quats: np.ndarray) -> np.ndarray:
    """Row-wise ``quat_to_euler`` of an (n, 4) array -> (n, 3) array of roll, pitch, yaw (rad)."""
    n = quats.shape[0]
    out = np.empty((n, 3))
    for i in range(n):
        r, p, y = quat_to_euler(quats[i])
        out[i, 0] = r
        out[i, 1] = p
        out[i, 2] = y
    return out


def wrap_angle(a: np.ndarray | float) -> np.ndarray | float:
    """Angle(s) wrapped into [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def attitude_angle(p: np.ndarray, q: np.ndarray) -> np.ndarray | float:
    """The rotation (rad) between attitudes ``p`` and ``q`` (one quaternion each, or rows of
    them): ``2 acos |<p, q>|``, the same for ``q`` and ``-q``, meaningful in every pose."""
    w = np.abs(np.sum(np.asarray(p) * np.asarray(q), axis=-1))
    return 2.0 * np.arccos(np.clip(w, 0.0, 1.0))
