"""Euler-angle views of the state and the setpoint, for the two Euler-angle reference laws.

Every controller receives the same quaternion setpoint (``fc.model.signals``); the Euler laws convert
it back: ``eta_d`` from ``q_d``, ``deta_d = W^-1(eta_d) Omega_d`` and
``ddeta_d = d(W^-1)/dt Omega_d + W^-1 dOmega_d``. This is the exact inverse of how scenario
references are built, away from pitch = +-90 deg, where ``W^-1`` is singular and these laws
fail, as Euler-angle laws do (the paper's "corner poses").
"""

import math

import numpy as np

from fc.kernels.jit import njit
from fc.model.frames import quat_to_euler_of


@njit(inline=True)
def wrap(a: float) -> float:
    """Angle wrapped into [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit(inline=True)
def euler_state(x: np.ndarray) -> tuple:
    """``(eta, deta)``: ZYX Euler angles and their rates ``W^-1(eta) Omega`` of a state, each a
    3-tuple (the laws run every tick and allocate nothing).

    ``W^-1`` (``fc.model.frames.euler_rate_matrix_inverse``) written out, its trigonometry done once."""
    r, p, y = quat_to_euler_of(x[6], x[7], x[8], x[9])
    return (r, p, y), _w_inv_times(math.sin(r), math.cos(r), math.tan(p), math.cos(p), x[10], x[11], x[12])


@njit(inline=True)
def _w_inv_times(sr: float, cr: float, tp: float, cp: float, a: float, b: float, c: float) -> tuple:
    """``W^-1 [a, b, c]``, rows ``[1, sr tp, cr tp], [0, cr, -sr], [0, sr/cp, cr/cp]``."""
    return (
        1.0 * a + sr * tp * b + cr * tp * c,
        0.0 * a + cr * b + -sr * c,
        0.0 * a + sr / cp * b + cr / cp * c,
    )


@njit(inline=True)
def euler_reference(sp: np.ndarray) -> tuple:
    """``(eta_d, deta_d, ddeta_d)`` of a setpoint, each a 3-tuple: ``deta_d = W^-1 Omega_d``,
    ``ddeta_d = d(W^-1)/dt Omega_d + W^-1 dOmega_d`` (``fc.model.frames`` has the matrices; written out
    here, with the trigonometry done once, because this runs every tick)."""
    r, p, y = quat_to_euler_of(sp[0], sp[1], sp[2], sp[3])
    sr, cr = math.sin(r), math.cos(r)
    sp_, cp = math.sin(p), math.cos(p)
    tp = math.tan(p)
    deta_d = _w_inv_times(sr, cr, tp, cp, sp[4], sp[5], sp[6])
    dr, dp = deta_d[0], deta_d[1]
    # d(W^-1)/dt (fc.model.frames.euler_rate_matrix_inverse_derivative), then times Omega_d
    t = sp_ / cp
    sec2 = 1.0 / (cp * cp)
    m01 = cr * t * dr + sr * sec2 * dp
    m02 = -sr * t * dr + cr * sec2 * dp
    m11, m12 = -sr * dr, -cr * dr
    m21 = (cr * cp * dr + sr * sp_ * dp) * sec2
    m22 = (-sr * cp * dr + cr * sp_ * dp) * sec2
    w0, w1, w2 = sp[4], sp[5], sp[6]
    rest = _w_inv_times(sr, cr, tp, cp, sp[7], sp[8], sp[9])
    ddeta_d = (
        (0.0 * w0 + m01 * w1 + m02 * w2) + rest[0],
        (0.0 * w0 + m11 * w1 + m12 * w2) + rest[1],
        (0.0 * w0 + m21 * w1 + m22 * w2) + rest[2],
    )
    return (r, p, y), deta_d, ddeta_d


@njit(inline=True)
def euler_error(eta: tuple, eta_d: tuple) -> tuple:
    """``eta - eta_d`` with each angle wrapped (a yaw of 179 vs -179 deg is 2 deg apart)."""
    return wrap(eta[0] - eta_d[0]), wrap(eta[1] - eta_d[1]), wrap(eta[2] - eta_d[2])
