"""The plain data that flows between plant, flight controller and scenario (RotorPy's lesson:
a few small interfaces). Both are flat float arrays so compiled kernels read them directly.

State (13), the truth the plant integrates and, with the ``ideal`` profile, the controller's input:
    [0:3]  position, world NED (m)          [3:6]   velocity, world NED (m/s)
    [6:10] attitude q = [w, x, y, z], body -> world
    [10:13] body angular velocity Omega = [p, q, r] (rad/s, FRD)

Setpoint (13), what a controller tracks at one tick:
    [0:4]  desired attitude q_d             [4:7]   desired body rates Omega_d (rad/s)
    [7:10] dOmega_d (rad/s^2)               [10:13] h_d, dh_d, ddh_d (m, m/s, m/s^2; altitude up)
"""

import numpy as np

from fc.kernels.jit import njit
from fc.model.frames import euler_rate_matrix, euler_rate_matrix_derivative, euler_to_quat, mat_vec

S_POS, S_VEL, S_Q, S_RATE = 0, 3, 6, 10
STATE_SIZE = 13

SP_Q, SP_OMEGA, SP_DOMEGA, SP_H, SP_DH, SP_DDH = 0, 4, 7, 10, 11, 12
SETPOINT_SIZE = 13


def hover_state(altitude: float = 0.0, yaw: float = 0.0) -> np.ndarray:
    """At rest, level, ``altitude`` metres up (z = -altitude), heading ``yaw`` (rad)."""
    x = np.zeros(STATE_SIZE)
    x[S_POS + 2] = -altitude
    x[S_Q : S_Q + 4] = euler_to_quat(0.0, 0.0, yaw)
    return x


def level_setpoint(altitude: float, yaw: float = 0.0) -> np.ndarray:
    """Hold level attitude at heading ``yaw`` and ``altitude``, nothing moving."""
    sp = np.zeros(SETPOINT_SIZE)
    sp[SP_Q : SP_Q + 4] = euler_to_quat(0.0, 0.0, yaw)
    sp[SP_H] = altitude
    return sp


@njit
def setpoints_from_euler(
    eta: np.ndarray, deta: np.ndarray, ddeta: np.ndarray, h: np.ndarray, dh: np.ndarray, ddh: np.ndarray
) -> np.ndarray:
    """Setpoints for n ticks from ZYX Euler references and their analytic derivatives.

    ``eta, deta, ddeta`` are (n, 3) roll/pitch/yaw (rad, rad/s, rad/s^2); ``h, dh, ddh`` are (n,).
    ``Omega_d = W(eta) deta`` and ``dOmega_d = W deta_dot_dot + dW deta`` (PAPER_NOTES section 6).
    """
    n = eta.shape[0]
    out = np.empty((n, SETPOINT_SIZE))
    for i in range(n):
        r, p, y = eta[i, 0], eta[i, 1], eta[i, 2]
        W = euler_rate_matrix(r, p)
        dW = euler_rate_matrix_derivative(r, p, deta[i, 0], deta[i, 1])
        q = euler_to_quat(r, p, y)
        # mat_vec and entry by entry, not ``@`` and slices: numba's matmul and its shape checks took
        # 4.5 s of a cold start to compile
        rates, w_dd, dw_d = mat_vec(W, deta[i]), mat_vec(W, ddeta[i]), mat_vec(dW, deta[i])
        for j in range(4):
            out[i, j] = q[j]
        for j in range(3):
            out[i, 4 + j] = rates[j]
            out[i, 7 + j] = w_dd[j] + dw_d[j]
        out[i, 10] = h[i]
        out[i, 11] = dh[i]
        out[i, 12] = ddh[i]
    return out
