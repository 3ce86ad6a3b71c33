"""What each flight's truth is: drawn from one numpy SeedSequence per campaign.

Flight ``(scenario s, level l, sample i)`` draws from ``SeedSequence(seed, spawn_key=(s, l, i))``
whatever the controller: the controllers are compared on the very same vehicles and air (common
random numbers, a paired comparison), and a flight's draw does not depend on which worker flies
it, in what order, or how many there are. The order of the draws below is part of the format.

Relative uncertainties scale the nominal value by ``1 + level * width * u``, u uniform in
[-1, 1], each parameter on its own. The motor time constant and the actuator delay are drawn in
[0, level * value]. The mean wind is ``level * mean_mps`` from a uniform heading, with Dryden
turbulence of MIL-F-8785C's low-altitude intensities for that wind, and a 1-cos gust of
``level * gust_mps`` along it, lasting 1 s, starting at a uniform time of the flight.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from fc.model.vehicle import VehicleParams
from groundstation.campaign.spec import RELATIVE, Campaign, Flight
from sitl.batch.layout import (
    A_GUST_AMP,
    A_GUST_E,
    A_GUST_LEN,
    A_GUST_N,
    A_GUST_T0,
    A_HEADING,
    A_MEAN_E,
    A_MEAN_N,
    A_SIGMA_U,
    A_SIGMA_V,
    A_SIGMA_W,
    A_TAU_U,
    A_TAU_V,
    A_TAU_W,
    AIR_SIZE,
)

GUST_S = 1.0
FT = 0.3048
DRYDEN_MIN_ALTITUDE_FT = 10.0
"""MIL-F-8785C's low-altitude forms degenerate at the ground; below 10 ft they are held at 10 ft."""
MIN_AIRSPEED_MPS = 1.0
"""The turbulence's time scales are L / V; a hovering vehicle's airspeed is the wind's, floored."""


@dataclass(frozen=True)
class Truth:
    vehicle: VehicleParams
    delay_s: float
    air: np.ndarray  # AIR_SIZE, sitl.batch layout
    noise_seed: int
    columns: dict[str, float]  # truth_<name> for the results table


def dryden(mean_mps: float, altitude_m: float) -> tuple[float, float, float, float, float, float]:
    """(sigma_u, sigma_v, sigma_w, tau_u, tau_v, tau_w) of MIL-F-8785C low-altitude turbulence for a
    wind of ``mean_mps`` at 20 ft, at ``altitude_m``: sigma_w = 0.1 W20, sigma_u = sigma_v =
    sigma_w / (0.177 + 0.000823 h)^0.4, L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2 (h in ft)."""
    h = max(altitude_m / FT, DRYDEN_MIN_ALTITUDE_FT)
    sigma_w = 0.1 * mean_mps
    sigma_uv = sigma_w / (0.177 + 0.000823 * h) ** 0.4
    l_w = h * FT
    l_uv = h / (0.177 + 0.000823 * h) ** 1.2 * FT
    v = max(mean_mps, MIN_AIRSPEED_MPS)
    return sigma_uv, sigma_uv, sigma_w, l_uv / v, l_uv / v, l_w / v


def draw(campaign: Campaign, flight: Flight) -> Truth:
    level = flight.level
    rng = np.random.default_rng(
        np.random.SeedSequence(campaign.seed, spawn_key=(flight.scenario, flight.level_index, flight.sample))
    )
    nominal = campaign.vehicle
    values: dict[str, float] = {}
    for key, names in RELATIVE.items():
        width = campaign.uncertainty.get(key, 0.0)
        for name in names:
            u = rng.uniform(-1.0, 1.0)
            values[name] = getattr(nominal, name) * (1.0 + level * width * u)
    # on top of the profile's own lag and latency when the campaign flies its timing (0 otherwise)
    tau = rng.uniform(0.0, 1.0) * level * campaign.uncertainty.get("motor_time_constant_s", 0.0)
    tau += campaign.base_motor_tau_s
    delay = rng.uniform(0.0, 1.0) * level * campaign.uncertainty.get("delay_s", 0.0)
    delay += campaign.base_delay_s
    heading = rng.uniform(0.0, 2.0 * math.pi)
    scenario = campaign.scenarios[flight.scenario]
    gust_t0 = rng.uniform(0.0, max(scenario.duration - GUST_S, 0.0))
    noise_seed = int(rng.integers(0, 2**32))
    vehicle = replace(nominal, motor_tau=tau, **values)
    w = campaign.wind
    mean = level * w.mean_mps
    air = np.zeros(AIR_SIZE)
    air[A_MEAN_N], air[A_MEAN_E] = mean * math.cos(heading), mean * math.sin(heading)
    air[A_HEADING] = heading
    air[A_GUST_N], air[A_GUST_E] = math.cos(heading), math.sin(heading)
    air[A_GUST_AMP], air[A_GUST_T0], air[A_GUST_LEN] = level * w.gust_mps, gust_t0, GUST_S
    if w.turbulence == "dryden" and mean > 0.0:
        su, sv, sw, tu, tv, tw = dryden(mean, scenario.initial_altitude)
        air[A_SIGMA_U], air[A_SIGMA_V], air[A_SIGMA_W] = su, sv, sw
        air[A_TAU_U], air[A_TAU_V], air[A_TAU_W] = tu, tv, tw
    columns = {
        "truth_mass": vehicle.m,
        "truth_jx": vehicle.Jx,
        "truth_jy": vehicle.Jy,
        "truth_jz": vehicle.Jz,
        "truth_kf": vehicle.kf,
        "truth_km": vehicle.kM,
        "truth_arm_length": vehicle.l,
        **{f"truth_{n}": getattr(vehicle, n) for n in RELATIVE["drag"]},
        "truth_motor_tau_s": tau,
        "truth_delay_s": delay,
        "truth_wind_mean_mps": mean,
        "truth_wind_heading_deg": math.degrees(heading),
        "truth_turbulence_sigma_u_mps": float(air[A_SIGMA_U]),
        "truth_gust_mps": float(air[A_GUST_AMP]),
        "truth_gust_t_s": gust_t0,
    }
    return Truth(vehicle, delay, air, noise_seed, columns)
