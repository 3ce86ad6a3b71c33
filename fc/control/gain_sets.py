"""Named gain sets, one place for each (overrides of each controller's defaults).

- ``paper``: the paper's printed gains (and the calibrated values of ``fc/data/calibration.toml``).
  Continuous-time: they need a fast loop (4 kHz in the reproduction; the proposed law refuses
  anything under 1538 Hz on the yaw axis with the printed Jz).
- ``realtime``: gains that fly the 45 deg roll step at 250-500 Hz with a 20 ms motor lag, for
  the real-time SITL. ``gcs paper``'s rate study flies them and reports the result; each also
  passes its controller's sampled-data check at 250 Hz.
"""

from __future__ import annotations

GAIN_SETS: dict[str, dict[str, dict[str, float]]] = {
    "paper": {
        **{"proposed": {}, "nonlinear1": {}, "nonlinear2": {}, "nonlinear2-derived": {}, "nonlinear3": {}},
        # not the paper's: their defaults (docs/findings.md, "Robust laws") fly at 4 kHz and 250 Hz alike
        **{"indi": {}, "proposed-robust": {}, "cascade": {}},
    },
    "realtime": {
        # k2 dt / Jz = 0.62 at 250 Hz: no ringing; k1 = 4 keeps the paper's 2 s roll response.
        "proposed": {"k2": 0.2},
        # kd = 7.9 1/s: the attitude loop stays well inside what a 20 ms motor follows.
        "nonlinear1": {"q_att": 1000.0},
        # the printed law's error torques are unscaled by J: (c1 + c2)/Jx = 133 1/s, (c5 + c6)/Jz = 154 1/s.
        "nonlinear2": {"c1": 0.5, "c2": 0.5, "c3": 0.5, "c4": 0.5, "c5": 0.1, "c6": 0.1},
        "nonlinear2-derived": {},
        # a1 = a2 = 30 is a stiff proportional torque that a 20 ms motor lag turns into ringing.
        "nonlinear3": {"a1": 3.0, "a2": 3.0},
        # derived for fc's 250 Hz, its 20 ms motor lag and a frame of latency (fc.control.margins)
        **{"indi": {}, "proposed-robust": {}, "cascade": {}},
    },
}


def gain_set(name: str, controller: str) -> dict[str, float]:
    """The overrides of gain set ``name`` for ``controller``."""
    try:
        return dict(GAIN_SETS[name][controller])
    except KeyError:
        raise ValueError(f"no gain set '{name}' for {controller}; sets: {', '.join(GAIN_SETS)}") from None
