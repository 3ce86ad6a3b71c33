"""The success band of a campaign that flies on fc's estimator: no tighter than what its sensors let
any law resolve.

A flight succeeds when every commanded channel settles into its band (2 % of the change,
``groundstation.metrics``). On a sensing profile the law flies on the estimate, and the truth
cannot be held closer to the target than the estimate is to the truth: a band inside the
estimator's own error judges the estimator, not the law. So the band has a floor, derived from the
estimator alone and never from the laws' results: ``FLOOR_FACTOR`` times the estimator's steady
error RMS at hover on the nominal vehicle, from sitl's own sensor models along a known hover
(``sitl.estimator_flight``, no controller), the worst of ``SEEDS``.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from fc.estimation.estimator import ESTIMATOR_NAMES
from fc.process.profiles import load_profile
from sitl.estimator_flight import fly_estimator

FLOOR_FACTOR = 3.0
SEEDS = (1, 2, 3)
HOVER_S = 30.0
SETTLED_S = 5.0  # the start's alignment left out
CHANNELS = ("roll", "pitch", "yaw", "altitude", "attitude", "north", "east")


@lru_cache(maxsize=8)
def estimator_band_floor(profile: str, estimator: str = "ekf") -> dict[str, float]:
    """Each channel's band floor (deg; altitude, north and east m) for fc's ``estimator`` on
    ``profile``; all 0 for a profile that flies on the truth."""
    p = load_profile(profile)
    if p.truth_to_controller:
        return dict.fromkeys(CHANNELS, 0.0)
    worst = dict.fromkeys(CHANNELS, 0.0)
    for seed in SEEDS:
        f = fly_estimator(p, 0.0, HOVER_S, seed=seed, kind=ESTIMATOR_NAMES[estimator])
        late = f.t >= SETTLED_S
        errors = f.estimated[late] - f.truth[late]
        rms = {name: float(np.sqrt(np.mean(errors[:, i] ** 2))) for i, name in enumerate(("roll", "pitch", "yaw"))}
        rms["altitude"] = float(np.sqrt(np.mean(f.altitude_error[late] ** 2)))
        rms["attitude"] = float(np.sqrt(np.mean(f.attitude_error[late] ** 2)))
        for i, name in enumerate(("north", "east")):  # an estimator with no position has no floor: it cannot fly one
            horizontal = f.position_error[late, i]
            rms[name] = float(np.sqrt(np.mean(horizontal**2))) if np.isfinite(horizontal).all() else 0.0
        worst = {name: max(worst[name], rms[name]) for name in CHANNELS}
    return {name: round(FLOOR_FACTOR * value, 4) for name, value in worst.items()}
