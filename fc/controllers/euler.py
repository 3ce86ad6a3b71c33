"""Euler-angle views of the state and the setpoint, for the two Euler-angle reference laws.

Every controller receives the same quaternion setpoint (``fc.signals``); the Euler laws convert
it back: ``eta_d`` from ``q_d``, ``deta_d = W^-1(eta_d) Omega_d`` and
``ddeta_d = d(W^-1)/dt Omega_d + W^-1 dOmega_d``. This is the exact inverse of how scenario
references are built, away from pitch = +-90 deg, where ``W^-1`` is singular and these laws
fail, as Euler-angle laws do (the paper's "corner poses").
"""

import math

import numpy as np

from fc.frames import euler_rate_matrix_inverse, euler_rate_matrix_inverse_derivative, mat_vec, quat_to_euler
from fc.jit import njit


@njit
def wrap(a: float) -> float:
    """Angle wrapped into [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@njit
def euler_state(x: np.ndarray) -> tuple:
    """``(eta, deta)``: ZYX Euler angles and their rates ``W^-1(eta) Omega`` of a state."""
    r, p, y = quat_to_euler(x[6:10])
    eta = np.array([r, p, y])
    return eta, mat_vec(euler_rate_matrix_inverse(r, p), x[10:13])


@njit
def euler_reference(sp: np.ndarray) -> tuple:
    """``(eta_d, deta_d, ddeta_d)`` of a setpoint."""
    r, p, y = quat_to_euler(sp[0:4])
    eta_d = np.array([r, p, y])
    w_inv = euler_rate_matrix_inverse(r, p)
    deta_d = mat_vec(w_inv, sp[4:7])
    ddeta_d = mat_vec(euler_rate_matrix_inverse_derivative(r, p, deta_d[0], deta_d[1]), sp[4:7]) + mat_vec(
        w_inv, sp[7:10]
    )
    return eta_d, deta_d, ddeta_d


@njit
def euler_error(eta: np.ndarray, eta_d: np.ndarray) -> np.ndarray:
    """``eta - eta_d`` with each angle wrapped (a yaw of 179 vs -179 deg is 2 deg apart)."""
    return np.array([wrap(eta[0] - eta_d[0]), wrap(eta[1] - eta_d[1]), wrap(eta[2] - eta_d[2])])
