"""The air of a batched flight: mean wind, Dryden turbulence (MIL-F-8785C, low altitude) from
seeded white noise, and the 1-cos gust (the layout: ``sitl.batch.layout``, A_*)."""

from __future__ import annotations

import math

import numpy as np

from fc.kernels.jit import njit
from sitl.batch.layout import (
    A_GUST_AMP,
    A_GUST_E,
    A_GUST_LEN,
    A_GUST_N,
    A_GUST_T0,
    A_MEAN_D,
    A_MEAN_E,
    A_MEAN_N,
    A_SIGMA_U,
    A_SIGMA_V,
    A_SIGMA_W,
    A_TAU_U,
    A_TAU_V,
    A_TAU_W,
)

TURBULENCE_RATE_HZ = 1000.0
"""The Dryden filters advance, on fresh white noise, at most this often (every
``round(rate / TURBULENCE_RATE_HZ)`` ticks, the air held between): their time constants are at
least 0.3 s (``groundstation.campaign.draws.dryden``), so 1 kHz resolves them a thousand times
over, and at 4 kHz the three normal draws a tick were a sixth of the engine's time."""


@njit
def dryden_gains(air: np.ndarray, dt: float) -> tuple:
    """The turbulence filters' constant factors of one flight (``dryden_step``), once a flight
    instead of every tick: sigma_u sqrt(2 tau_u), sigma_v sqrt(tau_v), sigma_w sqrt(tau_w),
    sqrt(3) tau_v, sqrt(3) tau_w and the white noise's 1/sqrt(dt)."""
    tu, tv, tw = air[A_TAU_U], air[A_TAU_V], air[A_TAU_W]
    return (
        air[A_SIGMA_U] * math.sqrt(2.0 * tu),
        air[A_SIGMA_V] * math.sqrt(tv),
        air[A_SIGMA_W] * math.sqrt(tw),
        math.sqrt(3.0) * tv,
        math.sqrt(3.0) * tw,
        1.0 / math.sqrt(dt),
    )


@njit
def dryden_step(s: np.ndarray, air: np.ndarray, gains: tuple, noise: np.ndarray, dt: float) -> None:
    """Advance the turbulence filters one tick (state ``s``: u, v1, v2, w1, w2), driven by white
    noise of unit spectral density (``noise`` ~ N(0, 1), scaled by 1/sqrt(dt)); ``gains`` from
    ``dryden_gains``.

    MIL-F-8785C forms: u is first order, sigma_u sqrt(2 tau_u) / (1 + tau_u s); v and w are
    sigma sqrt(tau) (1 + sqrt(3) tau s) / (1 + tau s)^2, with tau = L / V."""
    gain_u, gain_v, gain_w, lead_v, lead_w, scale = gains
    tu, tv, tw = air[A_TAU_U], air[A_TAU_V], air[A_TAU_W]
    s[0] += dt * (-s[0] + gain_u * noise[0] * scale) / tu
    for j, tau, gain, lead, n in ((1, tv, gain_v, lead_v, noise[1]), (3, tw, gain_w, lead_w, noise[2])):
        # (1 + tau s) a = sigma sqrt(tau) n, then (1 + tau s) y = a + sqrt(3) tau da
        da = (-s[j] + gain * n * scale) / tau
        dy = (-s[j + 1] + s[j] + lead * da) / tau
        s[j] += dt * da
        s[j + 1] += dt * dy


@njit
def wind_at(air: np.ndarray, turb: np.ndarray, t: float, c: float, s: float, out: np.ndarray) -> None:
    """The air's velocity (NED) at time ``t``: mean + turbulence (along/across the mean wind,
    whose heading has cosine ``c`` and sine ``s``, and vertical) + the 1-cos gust."""
    u, v, w = turb[0], turb[2], turb[4]
    out[0] = air[A_MEAN_N] + c * u - s * v
    out[1] = air[A_MEAN_E] + s * u + c * v
    out[2] = air[A_MEAN_D] + w
    t0, length = air[A_GUST_T0], air[A_GUST_LEN]
    if air[A_GUST_AMP] != 0.0 and t0 <= t <= t0 + length:
        g = 0.5 * air[A_GUST_AMP] * (1.0 - math.cos(2.0 * math.pi * (t - t0) / length))
        out[0] += g * air[A_GUST_N]
        out[1] += g * air[A_GUST_E]
