"""The reproduction's text: tables beside the paper's numbers, verdicts, and the studies.

Nothing here is typed by hand except the paper's numbers, which come from ``PAPER_NUMBERS``.
"""

from __future__ import annotations

import math

from groundstation.paper.numbers import (
    BORROWED_ALTITUDE,
    CASES,
    CHANNELS,
    CONTROLLERS,
    CORNERS,
    PAPER_CONTROLLERS,
    PAPER_NUMBERS,
    TABLES,
)
from groundstation.paper.reproduction import RATE_STUDY_LAGS, RATE_STUDY_RATES, RunOutcome

COMMANDED = {1: ("roll",), 2: ("yaw",), 3: ("altitude",), 4: ("roll", "yaw", "altitude")}
"""The channels each case moves (PAPER_NOTES section 5)."""


class Results:
    """Outcomes indexed by (study, scenario, controller, rate, saturation, lag, gains)."""

    def __init__(self, outcomes: list[RunOutcome]) -> None:
        self.outcomes = outcomes
        self._by = {}
        self._labels: dict[str, str] = {}
        for o in outcomes:
            s = o.spec
            self._by[(s.study, s.scenario, s.controller, s.rate_hz, s.motor_tau, s.gains)] = o
            self._labels.setdefault(s.controller, o.result.get("controller") or s.controller)
        flown = list(dict.fromkeys(o.spec.controller for o in outcomes))
        self.controllers = (*[c for c in CONTROLLERS if c in flown], *[c for c in flown if c not in CONTROLLERS])
        """Every controller flown: the paper's (and nonlinear2-derived) in their order, then the
        user's laws (``gcs paper --controller FILE``), by the spec they were flown with."""

    def label(self, controller: str) -> str:
        """How a table names it: a user's law by its NAME, not its path."""
        return self._labels.get(controller, controller)

    def get(
        self,
        study: str,
        scenario: str,
        controller: str,
        rate_hz: float | None = None,
        motor_tau: float = 0.0,
        gains: str = "paper",
    ) -> RunOutcome | None:
        if rate_hz is None:
            matches = [o for k, o in self._by.items() if k[:3] == (study, scenario, controller)]
            return matches[0] if matches else None
        return self._by.get((study, scenario, controller, rate_hz, motor_tau, gains))

    def metric(self, study: str, scenario: str, controller: str, channel: str, metric: str) -> float | None:
        o = self.get(study, scenario, controller)
        if o is None:
            return None
        value = o.result["channels"].get(channel, {}).get(metric)
        return value

    def table_value(self, table: str, case: int, controller: str, channel: str, study: str = "main") -> float | None:
        """The cell in the table's unit (SI: IAE of angles in rad s)."""
        prefix, metric, _ = TABLES[table]
        value = self.metric(study, f"{prefix}-{case}", controller, channel, metric)
        if value is not None and metric == "iae" and channel != "altitude":
            value = math.radians(value)
        return value


def _fmt(value: float | None, diverged: bool = False) -> str:
    if diverged:
        return "diverged"
    if value is None:
        return "never"
    if value == 0:
        return "0"
    return f"{value:.3g}" if abs(value) >= 1e-3 else f"{value:.2e}"


def table_markdown(results: Results, table: str) -> str:
    prefix, _, definition = TABLES[table]
    lines = [
        f"### {PAPER_NUMBERS.title(table)}",
        "",
        f"Metric: {definition}. Each cell is ours (paper);"
        " Na = not reported by the paper; † = altitude flown with the proposed altitude law (borrowed).",
        "",
        "| case | controller | " + " | ".join(CHANNELS) + " |",
        "|---|---|" + "---|" * len(CHANNELS),
    ]
    for case in CASES:
        for controller in results.controllers:
            o = results.get("main", f"{prefix}-{case}", controller)
            cells = []
            for channel in CHANNELS:
                ours = _fmt(
                    results.table_value(table, case, controller, channel), o is not None and o.result["diverged"]
                )
                if o is None:
                    ours = "not run"
                if controller in PAPER_CONTROLLERS:
                    paper = PAPER_NUMBERS.printed(table, case, controller, channel)
                    ours += f" ({paper if paper is not None else 'Na'})"
                if channel == "altitude" and controller in BORROWED_ALTITUDE:
                    ours += " †"
                cells.append(ours)
            lines.append(f"| {case} | {results.label(controller)} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _ranked(results: Results, table: str, case: int, channel: str, controllers) -> list[tuple[float, str]]:
    out = []
    for c in controllers:
        v = results.table_value(table, case, c, channel)
        o = results.get("main", f"{TABLES[table][0]}-{case}", c)
        if o is not None and o.result["diverged"]:
            v = math.inf
        out.append((math.inf if v is None else v, c))
    return sorted(out)


TIE_RELATIVE = 0.01
TIE_ABSOLUTE = {"settling_time": 0.005, "iae": 1e-6}
"""Two cells closer than 1 % (or than 5 ms / an IAE of 1e-6) are a tie: a claim is decided only by
a difference that could matter, never by rounding (the borrowed altitude law ties exactly)."""


def _beats(a: float, b: float, table: str) -> bool:
    """``a`` is better (smaller) than ``b`` by more than a tie."""
    if math.isinf(b) and not math.isinf(a):
        return True
    return a < b - max(TIE_RELATIVE * abs(b), TIE_ABSOLUTE[TABLES[table][1]])


def _best_rival(results: Results, table: str, case: int, channel: str, rivals) -> tuple[str, float, float]:
    """The rival that beats the proposed controller by the most, with both values (or '' if none)."""
    ranked = dict((c, v) for v, c in _ranked(results, table, case, channel, ["proposed", *rivals]))
    mine = ranked["proposed"]
    beaters = [(v, c) for c, v in ranked.items() if c != "proposed" and _beats(v, mine, table)]
    if not beaters:
        return "", mine, mine
    v, c = min(beaters)
    return c, v, mine


def verdicts(results: Results) -> list[tuple[str, bool, str]]:
    """Each qualitative claim of the paper (PAPER_NOTES end of section 7): (claim, holds, evidence)."""
    out = []
    own_altitude = [c for c in PAPER_CONTROLLERS if c not in BORROWED_ALTITUDE and c != "proposed"]
    others = [c for c in PAPER_CONTROLLERS if c != "proposed"]

    misses, checked = [], 0
    for table in TABLES:
        for case in CASES:
            checked += 1
            rival, v, mine = _best_rival(results, table, case, "altitude", own_altitude)
            if rival:
                misses.append(f"{table} case {case}: {rival} {_fmt(v)} < proposed {_fmt(mine)}")
    out.append(
        (
            "The proposed controller has the best altitude response in every case (against the"
            " controllers with their own altitude law).",
            not misses,
            "; ".join(misses) or f"proposed is best or tied in all {checked} altitude cells of Tables 2-4",
        )
    )

    fastest = []
    holds = True
    for case in CASES:
        for channel in COMMANDED[case]:
            if channel == "altitude":
                continue
            ranked = _ranked(results, "table2", case, channel, PAPER_CONTROLLERS)
            fastest.append(
                f"case {case} {channel}: {ranked[0][1]} {_fmt(ranked[0][0])} s, then"
                f" {ranked[1][1]} {_fmt(ranked[1][0])} s"
            )
            holds &= ranked[0][1] in ("nonlinear3", "nonlinear1")
    out.append(("Nonlinear3 (and Nonlinear1) are the fastest in the attitude steps.", holds, "; ".join(fastest)))

    misses, checked = [], 0
    for table in ("table3", "table4"):
        for case in CASES:
            for channel in COMMANDED[case]:
                checked += 1
                rival, v, mine = _best_rival(results, table, case, channel, others)
                if rival:
                    misses.append(f"{table} case {case} {channel}: {rival} {_fmt(v)} < proposed {_fmt(mine)}")
    out.append(
        (
            "The proposed controller has the smallest IAE on ramps and parabolas.",
            not misses,
            "; ".join(misses) or f"proposed is smallest or tied in all {checked} commanded cells of Tables 3-4",
        )
    )

    largest, cells = 0, 0
    worst: dict[str, int] = {}
    for table in ("table3", "table4"):
        for case in CASES:
            for channel in COMMANDED[case]:
                ranked = _ranked(results, table, case, channel, PAPER_CONTROLLERS)
                cells += 1
                worst[ranked[-1][1]] = worst.get(ranked[-1][1], 0) + 1
                largest += ranked[-1][1] == "nonlinear2"
    tally = ", ".join(f"{c} {n}" for c, n in sorted(worst.items(), key=lambda kv: -kv[1]))
    out.append(
        (
            "Nonlinear2 has the largest errors.",
            largest > cells / 2,
            f"largest IAE in {largest} of {cells} commanded cells of Tables 3-4 (largest by controller: {tally})",
        )
    )
    return out


def verdicts_markdown(results: Results) -> str:
    lines = ["| claim of the paper | verdict | the numbers that decide it |", "|---|---|---|"]
    for claim, holds, evidence in verdicts(results):
        lines.append(f"| {claim} | {'confirmed' if holds else 'refuted'} | {evidence} |")
    return "\n".join(lines)


CONVERGENCE_IAE_FLOOR = 1e-3
"""Below this IAE (rad s or m s) a relative change says nothing; the absolute change is reported."""


def convergence_markdown(results: Results) -> tuple[str, dict]:
    """Every table cell at twice the rate: the largest change, per kind of cell."""
    worst = {"settling_time": (0.0, "-"), "iae_relative": (0.0, "-"), "iae_absolute": (0.0, "-")}
    for table, (prefix, metric, _) in TABLES.items():
        for case in CASES:
            for c in results.controllers:
                for ch in CHANNELS:
                    a = results.table_value(table, case, c, ch, "main")
                    b = results.table_value(table, case, c, ch, "convergence")
                    if a is None or b is None:
                        continue
                    if metric == "settling_time":
                        kind, change = "settling_time", abs(a - b)
                    elif max(abs(a), abs(b)) >= CONVERGENCE_IAE_FLOOR:
                        kind, change = "iae_relative", abs(a - b) / max(abs(a), abs(b))
                    else:
                        kind, change = "iae_absolute", abs(a - b)
                    if change > worst[kind][0]:
                        where = f"{prefix}-{case} {results.label(c)} {ch}"
                        worst[kind] = (change, f"{where}: {_fmt(a)} at 4 kHz, {_fmt(b)} at 8 kHz")
    text = (
        "Every run flown again at twice the control rate (8 kHz). Largest change of a settling time:"
        f" {worst['settling_time'][0]:.4f} s ({worst['settling_time'][1]}). Largest relative change of an IAE"
        f" of at least {CONVERGENCE_IAE_FLOOR:g}: {worst['iae_relative'][0]:.2%} ({worst['iae_relative'][1]})."
        f" Largest absolute change of a smaller IAE: {worst['iae_absolute'][0]:.2g} ({worst['iae_absolute'][1]})."
    )
    return text, {k: {"change": v[0], "where": v[1]} for k, v in worst.items()}


def saturation_markdown(results: Results) -> str:
    lines = [
        "| case | controller | commanded settling, prioritised | per-rotor"
        " | altitude deviation (m) where not commanded, prioritised | per-rotor |",
        "|---|---|---|---|---|---|",
    ]
    for case in CASES:
        for c in results.controllers:
            a = results.get("main", f"step-{case}", c)
            b = results.get("per-rotor", f"step-{case}", c)
            if a is None or b is None:
                continue

            def settle(o, chans=COMMANDED[case]):
                if o.result["diverged"]:
                    return "diverged"
                return ", ".join(f"{ch} {_fmt(o.result['channels'][ch]['settling_time'])}" for ch in chans)

            def alt(o, commanded="altitude" in COMMANDED[case]):
                if commanded:
                    return "(commanded)"
                return _fmt(o.result["channels"]["altitude"]["max_error"], o.result["diverged"])

            lines.append(f"| {case} | {results.label(c)} | {settle(a)} | {settle(b)} | {alt(a)} | {alt(b)} |")
    return "\n".join(lines)


def rate_markdown(results: Results) -> str:
    head = " | ".join(f"{r:g} Hz" for r in RATE_STUDY_RATES)
    lines = []
    for lag in RATE_STUDY_LAGS:
        lines += [
            "",
            f"Motor lag {lag * 1000:g} ms, the paper's gains (roll settling time in s, or how it failed):",
            "",
            f"| controller | {head} |",
            "|---|" + "---|" * len(RATE_STUDY_RATES),
        ]
        for c in results.controllers:
            cells = []
            for r in RATE_STUDY_RATES:
                o = results.get("rate", "step-1", c, r, lag)
                cells.append("-" if o is None else _rate_cell(o))
            lines.append(f"| {results.label(c)} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "With the `realtime` gain set (`fc/control/gain_sets.py`) and a 20 ms motor lag:",
        "",
        "| controller | gains | 250 Hz | 500 Hz |",
        "|---|---|---|---|",
    ]
    from fc.control.gain_sets import gain_set

    for c in results.controllers:
        cells = []
        for r in (250.0, 500.0):
            o = results.get("rate-realtime", "step-1", c, r, 0.02, "realtime")
            cells.append("-" if o is None else _rate_cell(o))
        if c in CONTROLLERS:
            gains = ", ".join(f"{k} = {v:g}" for k, v in gain_set("realtime", c).items()) or "the paper's"
        else:
            gains = "its own defaults"
        lines.append(f"| {results.label(c)} | {gains} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _rate_cell(o: RunOutcome) -> str:
    r = o.result
    if r["diverged"]:
        reason = r["diverged_reason"].split(":")[0]
        return f"fails ({reason}, t = {r['diverged_at_s']:.2f} s)"
    return _fmt(r["channels"]["roll"]["settling_time"]) + (
        f", {r['channels']['attitude']['steady_state_error']:.2g} deg left"
        if r["channels"]["attitude"]["steady_state_error"] > 0.5
        else ""
    )


def corner_markdown(results: Results) -> str:
    lines = [
        "| scenario | controller | outcome | max attitude error (deg) | final attitude error (deg) |",
        "|---|---|---|---|---|",
    ]
    for s in CORNERS:
        for c in results.controllers:
            o = results.get("corner", s, c)
            if o is None:
                continue
            r = o.result
            att = r["channels"].get("attitude", {})
            lines.append(
                f"| {s} | {results.label(c)} | {_corner_outcome(r)} | {_fmt(att.get('max_error'))}"
                f" | {_fmt(att.get('steady_state_error'))} |"
            )
    return "\n".join(lines)


CORNER_TRACK_DEG = 10.0
CORNER_FINAL_DEG = 1.0


def _corner_outcome(r: dict) -> str:
    """Tracks (never more than 10 deg off), recovers (lost it, back within 1 deg), or misses;
    with a divergence (here: the fall that no thrust can stop at these tilts) said separately."""
    att = r["channels"].get("attitude", {})
    worst, final = att.get("max_error", math.inf), att.get("steady_state_error", math.inf)
    if final >= CORNER_FINAL_DEG:
        attitude = f"misses the attitude ({_fmt(final)} deg off at the end)"
    elif worst >= CORNER_TRACK_DEG:
        attitude = f"loses the attitude ({_fmt(worst)} deg off), then recovers"
    else:
        attitude = "tracks the attitude"
    if r["diverged"]:
        return f"{attitude}; diverged: {r['diverged_reason']}"
    return attitude
