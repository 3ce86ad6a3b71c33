"""The fitted values of the reference controllers, in one place: ``fc/data/calibration.toml``.

That file is written by ``gcs calibrate`` (``groundstation/paper/calibrate.py``), which fits
Nonlinear1's two LQR weights and Nonlinear3's gamma to the paper's Table 2 settling times, and
records the targets it fitted and what it reached. Nothing else in the project writes it.
"""

from __future__ import annotations

import sys
from functools import cache
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

CALIBRATION_FILE = Path(__file__).resolve().parents[1] / "data" / "calibration.toml"


@cache
def _table() -> dict:
    return tomllib.loads(CALIBRATION_FILE.read_text(encoding="utf-8"))


def calibrated(controller: str, name: str) -> float:
    """A fitted value, e.g. ``calibrated("nonlinear3", "gamma")``."""
    try:
        return float(_table()[controller][name])
    except KeyError:
        raise ValueError(f"{CALIBRATION_FILE}: no calibrated {controller}.{name}; run `gcs calibrate`") from None
