"""What the paper reproduction is made of: its scenarios, controllers, tables and numbers.

The paper's own numbers live in ``groundstation/data/paper_numbers.toml`` and nowhere else.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SCENARIO_DIR = Path(__file__).resolve().parents[2] / "scenarios"
PAPER_CONTROLLERS = ("proposed", "nonlinear1", "nonlinear2", "nonlinear3")
"""The paper's four, in its order; ``nonlinear2-derived`` is flown beside them as a fifth."""
CONTROLLERS = (*PAPER_CONTROLLERS, "nonlinear2-derived")
CHANNELS = ("roll", "pitch", "yaw", "altitude")
CASES = (1, 2, 3, 4)
TABLES = {
    # table -> (scenario prefix, metric, how the cells are computed)
    "table2": (
        "step",
        "settling_time",
        "settling time (s): 2 % band of the commanded change; a channel"
        " whose reference does not move uses a fixed 1 deg / 0.02 m band, and 0 means it never left it",
    ),
    "table3": (
        "ramp",
        "iae",
        "IAE = integral of |e| dt over the run, in rad s for angles and m s for"
        " altitude (the paper's '(1/N) integral e dt' is ambiguous; this reading matches its magnitudes)",
    ),
    "table4": (
        "parabola",
        "iae",
        "IAE = integral of |e| dt over the run, in rad s for angles and m s for altitude (as Table 3)",
    ),
}
FLIGHTS = ("linear-segment", "sine")
CORNERS = ("pitch-flip", "pitch-hold-85-89")
PAPER_SCENARIOS = tuple(f"{TABLES[t][0]}-{c}" for t in TABLES for c in CASES) + FLIGHTS
BORROWED_ALTITUDE = ("nonlinear3",)
"""Controllers that fly with the proposed altitude law: their altitude cells are marked."""


@dataclass(frozen=True)
class PaperNumbers:
    data: dict

    @classmethod
    def load(cls, path: Path | None = None) -> PaperNumbers:
        path = path or Path(__file__).resolve().parents[1] / "data" / "paper_numbers.toml"
        return cls(tomllib.loads(path.read_text(encoding="utf-8")))

    def title(self, table: str) -> str:
        return self.data[table]["title"]

    def printed(self, table: str, case: int, controller: str, channel: str) -> str | None:
        """The cell as the paper prints it ("1.77", "~0"), or None for "Na"."""
        value = self.data[table][f"case{case}"].get(controller, {}).get(channel)
        return None if value is None else str(value)

    def cell(self, table: str, case: int, controller: str, channel: str) -> float | None:
        """The cell as a number ("~0" is 0), or None for "Na"."""
        text = self.printed(table, case, controller, channel)
        if text is None:
            return None
        return 0.0 if text == "~0" else float(text)


PAPER_NUMBERS = PaperNumbers.load()
