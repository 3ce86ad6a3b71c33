"""A campaign's results, summarised: DIR/summary.json (DESIGN.md, "Campaign output"),
DIR/robustness.md and its PNG figures. Generated from DIR/flights.parquet; never edited by hand."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from scipy.stats import beta

from groundstation.campaign.runner import commanded_channels
from groundstation.campaign.spec import Campaign

CONFIDENCE = 0.95
PERCENTILES = (50, 90, 99)
ROBUST_SUCCESS = 0.95
COUNT_BAND = 0.16
"""The share of a box plot's height kept under its boxes for the count of flights each holds."""
"""A controller is called robust at a level when the lower end of its success interval reaches this."""


def clopper_pearson(successes: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The exact (Clopper-Pearson) binomial interval of a success rate."""
    if n == 0:
        return (math.nan, math.nan)
    a = 1.0 - confidence
    lo = 0.0 if successes == 0 else float(beta.ppf(a / 2, successes, n - successes + 1))
    hi = 1.0 if successes == n else float(beta.ppf(1 - a / 2, successes + 1, n - successes))
    return (lo, hi)


def _percentiles(values: np.ndarray) -> dict[str, float | None]:
    values = values[~np.isnan(values)]
    if len(values) == 0:
        return {f"p{p}": None for p in PERCENTILES}
    return {f"p{p}": float(np.percentile(values, p)) for p in PERCENTILES}


def summary(campaign: Campaign, table, wall_time_s: float, workers: int) -> dict:
    """The summary of DESIGN.md: per scenario x controller x level, flights, successes, the
    success rate and its 95 % interval, and p50/p90/p99 of settling time, IAE and max error of
    each channel the scenario commands; and of a position scenario the max error of the place it
    holds (``held_channels``: east while north steps)."""
    cols = table.to_pydict()
    scen = np.array(cols["scenario"])
    ctrl = np.array(cols["controller"])
    level = np.array(cols["level"], dtype=float)
    success = np.array(cols["success"], dtype=bool)
    tripped = np.array(cols.get("guard_tripped", [False] * table.num_rows), dtype=bool)
    groups = []
    for scenario in campaign.scenarios:
        channels = commanded_channels(scenario)
        for controller in campaign.controllers:
            for lv in campaign.levels:
                mask = (scen == scenario.name) & (ctrl == controller) & (level == lv)
                n = int(mask.sum())
                k = int(success[mask].sum())
                group = {
                    "scenario": scenario.name,
                    "controller": controller,
                    "level": lv,
                    "flights": n,
                    "successes": k,
                    "success_rate": k / n if n else None,
                    "ci95": list(clopper_pearson(k, n)),
                    "guard_trips": int(tripped[mask].sum()),  # flights a user's law needed rescuing in
                }
                for metric in ("settling_time", "iae", "max_error"):
                    judged = [*channels, *held_channels(scenario)] if metric == "max_error" else channels
                    group[metric] = {
                        ch: _percentiles(np.array(cols[f"{ch}_{metric}"], dtype=float)[mask]) for ch in judged
                    }
                groups.append(group)
    return {
        "campaign": campaign.name,
        "flights": table.num_rows,
        "vehicle_steps": int(np.sum(cols["vehicle_steps"])),
        "wall_time_s": round(wall_time_s, 2),
        "workers": workers,
        "rate_hz": campaign.rate_hz,
        "groups": groups,
    }


def held_channels(scenario) -> list[str]:
    """The horizontal channels a position scenario holds still (the line a step flies along): how
    far a gust pushes the vehicle off it is its figure, as it has no settling to judge."""
    if not scenario.flies_position:
        return []
    return [name for name in ("north", "east") if name not in commanded_channels(scenario)]


def write_summary(path: Path, doc: dict) -> None:
    path.write_text(json.dumps(doc, indent=1, allow_nan=False) + "\n", encoding="utf-8")


def flights_to_show_robust(confidence: float = CONFIDENCE) -> int:
    """The fewest flights a level needs for its success interval, all of them successes, to reach
    ROBUST_SUCCESS (72 at 95 %): with fewer, no outcome can show a controller robust."""
    n = 1
    while clopper_pearson(n, n, confidence)[0] < ROBUST_SUCCESS - 1e-12:
        n += 1
    return n


def _robust_walk(groups: list[dict], scenario: str, controller: str) -> tuple[float | None, dict | None]:
    """Level by level from the lowest: the highest level up to which every level's success interval
    stays at or above ROBUST_SUCCESS (None: not even the lowest), and the first level that falls
    short of it (None: none does)."""
    best = None
    for g in sorted(
        (g for g in groups if g["scenario"] == scenario and g["controller"] == controller), key=lambda g: g["level"]
    ):
        if not (g["flights"] and g["ci95"][0] >= ROBUST_SUCCESS - 1e-12):
            return best, g
        best = g["level"]
    return best, None


def robust_level(groups: list[dict], scenario: str, controller: str) -> float | None:
    """The highest level up to which every level's success interval stays at or above ROBUST_SUCCESS."""
    return _robust_walk(groups, scenario, controller)[0]


def figures(campaign: Campaign, table, groups: list[dict], out: Path) -> list[str]:
    """Success rate against level, box plots of settling time and IAE, an ECDF; PNG files."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cols = table.to_pydict()
    names = []
    fig, axes = plt.subplots(1, len(campaign.scenarios), figsize=(5.5 * len(campaign.scenarios), 4), squeeze=False)
    # controllers with the same rates (100 % at every level is common) would hide each other: each
    # gets a line style and a marker of its own, and its points sit a little to the side
    styles = ("-", "--", "-.", ":", (0, (5, 1)), (0, (3, 1, 1, 1, 1, 1)))
    markers = ("o", "s", "^", "D", "v", "P")
    span = 100 * (max(campaign.levels) - min(campaign.levels)) or 1.0
    n = len(campaign.controllers)
    for ax, scenario in zip(axes[0], campaign.scenarios, strict=True):
        for i, controller in enumerate(campaign.controllers):
            gs = sorted(
                (g for g in groups if g["scenario"] == scenario.name and g["controller"] == controller),
                key=lambda g: g["level"],
            )
            dodge = (i - (n - 1) / 2) * 0.012 * span
            x = [100 * g["level"] + dodge for g in gs]
            y = [100 * (g["success_rate"] or 0.0) for g in gs]
            lo = [100 * (g["success_rate"] - g["ci95"][0]) for g in gs]
            hi = [100 * (g["ci95"][1] - g["success_rate"]) for g in gs]
            ax.errorbar(x, y, yerr=[lo, hi], marker=markers[i % 6], ls=styles[i % 6], capsize=3, label=controller, ms=5)
        ax.set_title(scenario.name)
        ax.set_xlabel("uncertainty level (%)")
        ax.set_ylabel("success rate (%)")
        ax.set_ylim(-3, 103)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    name = "success-rate.png"
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    names.append(name)
    scen = np.array(cols["scenario"])
    ctrl = np.array(cols["controller"])
    level = np.array(cols["level"], dtype=float)
    for metric, label in (("settling_time", "settling time (s)"), ("iae", "IAE")):
        fig, axes = plt.subplots(1, len(campaign.scenarios), figsize=(5.5 * len(campaign.scenarios), 4), squeeze=False)
        for ax, scenario in zip(axes[0], campaign.scenarios, strict=True):
            channel = (commanded_channels(scenario) or ["attitude"])[0]
            values = np.array(cols[f"{channel}_{metric}"], dtype=float)
            # one group of boxes per controller, a colour per level: one label per group, not per
            # box (35 labels of "controller level" piled up into an unreadable strip)
            n_levels = len(campaign.levels)
            colours = plt.get_cmap("viridis")(np.linspace(0.0, 0.85, n_levels))
            # a box holds only the flights that settled: under each, how many of its flights that is
            # (1 of 50 settling draws a tight line that reads as the best box of all)
            under = ax.get_xaxis_transform()
            for j, lv in enumerate(campaign.levels):
                data, positions = [], []
                for i, controller in enumerate(campaign.controllers):
                    mask = (scen == scenario.name) & (ctrl == controller) & (level == lv)
                    v = values[mask]
                    data.append(v[~np.isnan(v)])
                    positions.append(i * (n_levels + 1) + j)
                    shown, flown = len(data[-1]), int(mask.sum())
                    if shown < flown:
                        ax.text(positions[-1], 0.01, f"{shown}/{flown}", transform=under, rotation=90,
                                ha="center", va="bottom", fontsize=6, color="0.3")  # fmt: skip
                parts = ax.boxplot(
                    data, positions=positions, widths=0.8, showfliers=False, patch_artist=True, manage_ticks=False
                )
                for box in parts["boxes"]:
                    box.set_facecolor(colours[j])
                    box.set_alpha(0.8)
                ax.plot([], [], "s", color=colours[j], label=f"level {100 * lv:g}%")
            finite = values[np.isfinite(values) & (values > 0) & (scen == scenario.name)]
            if metric == "iae" and finite.size and finite.max() > 20.0 * np.median(finite):
                ax.set_yscale("log")  # one law's errors 100 times the others' would flatten them all
            centres = [i * (n_levels + 1) + (n_levels - 1) / 2 for i in range(len(campaign.controllers))]
            ax.set_xticks(centres, list(campaign.controllers), rotation=30, ha="right", fontsize=8)
            ax.set_ylabel(label)
            ax.set_title(f"{scenario.name}: {channel} {label}")
            if ax.texts:  # a band of its own under the boxes for the counts, so that none covers a box
                lo, hi = ax.get_ylim()
                ticks = [v for v in ax.get_yticks() if lo <= v <= hi]
                if ax.get_yscale() == "log":
                    ax.set_ylim(lo / (hi / lo) ** COUNT_BAND, hi)
                else:
                    ax.set_ylim(lo - COUNT_BAND * (hi - lo), hi)
                    ax.set_yticks(ticks)  # no tick in the band: no negative settling time
                ax.set_xlabel("k/N under a box: of its N flights, the k it holds (those that settled)", fontsize=7)
            ax.grid(alpha=0.3)
        axes[0][0].legend(fontsize=7)
        fig.tight_layout()
        name = f"{metric.replace('_', '-')}-box.png"
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        names.append(name)
    top = max(campaign.levels)
    fig, axes = plt.subplots(1, len(campaign.scenarios), figsize=(5.5 * len(campaign.scenarios), 4), squeeze=False)
    for ax, scenario in zip(axes[0], campaign.scenarios, strict=True):
        channel = (commanded_channels(scenario) or ["attitude"])[0]
        values = np.array(cols[f"{channel}_settling_time"], dtype=float)
        for controller in campaign.controllers:
            mask = (scen == scenario.name) & (ctrl == controller) & (level == top)
            v = np.sort(values[mask])
            v = np.where(np.isnan(v), np.inf, v)
            ax.step(v, np.arange(1, len(v) + 1) / max(len(v), 1), where="post", label=controller)
        ax.set_title(f"{scenario.name}: {channel} settling at level {100 * top:g}%")
        ax.set_xlabel("settling time (s); never settled: off the right edge")
        ax.set_ylabel("fraction of flights settled")
        ax.set_xlim(0, scenario.duration)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8)
    fig.tight_layout()
    name = "settling-ecdf.png"
    fig.savefig(out / name, dpi=110)
    plt.close(fig)
    names.append(name)
    return names


def _timing_and_air(campaign: Campaign) -> list[str]:
    """What a flight draws of the motors' timing and of the air, in words; what the campaign does
    not draw is left out (a campaign without a gust has no "gust of level x 0 m/s")."""
    u, wind = campaign.uncertainty, campaign.wind
    timing = []
    if "motor_time_constant_s" in u:
        timing.append(f"motor time constant up to level x {u['motor_time_constant_s']:g} s")
    if "delay_s" in u:
        timing.append(f"actuator delay up to level x {u['delay_s']:g} s")
    air = []
    if wind.mean_mps:  # the turbulence scales with the mean wind: none without it
        turbulence = f" with {wind.turbulence} turbulence" if wind.turbulence != "none" else ""
        air.append(f"a mean wind of level x {wind.mean_mps:g} m/s from a random heading{turbulence}")
    if wind.gust_mps:
        air.append(f"a 1 s 1-cos gust of level x {wind.gust_mps:g} m/s")
    return [*([" and ".join(timing)] if timing else []), " and ".join(air) or "still air"]


def markdown(campaign: Campaign, table, doc: dict, figure_names: list[str], command: str) -> str:
    groups = doc["groups"]
    u = campaign.uncertainty
    relative = ", ".join(f"{k} ±{v:g}" for k, v in u.items() if k not in ("motor_time_constant_s", "delay_s"))
    relative = f"relative errors {relative} times the level" if relative else "no relative errors (the nominal vehicle)"
    flown_on = (
        "flying on the truth (profile ideal)"
        if campaign.profile == "ideal"
        else f"flying on fc's estimator ({campaign.estimator}) fed with the {campaign.profile} profile's sensors"
    )
    if campaign.base_motor_tau_s or campaign.base_delay_s:
        flown_on += (
            f", on top of the profile's own {campaign.base_motor_tau_s * 1e3:g} ms of motor lag and"
            f" {campaign.base_delay_s * 1e3:g} ms of actuator latency (profile_timing)"
        )
    if campaign.gain_set != "paper":
        flown_on += f", the built-in laws with the {campaign.gain_set} gain set (fc/control/gain_sets.py)"
    lines = [
        f"# Robustness campaign: {campaign.name}",
        "",
        f"Generated by `{command}`: {doc['flights']:,} flights, {doc['vehicle_steps']:,} vehicle-steps,"
        f" {doc['wall_time_s']:.0f} s on {doc['workers']} workers"
        + (f" over {doc['runs']} runs (--resume)" if doc.get("runs", 1) > 1 else "")
        + ". Do not edit by hand: run the command again.",
        "",
        f"Each flight draws the plant's truth (controllers keep the nominal vehicle) at its uncertainty"
        f" level: {'; '.join([relative, *_timing_and_air(campaign)])}. Control at {campaign.rate_hz:g} Hz, {flown_on}."
        " A flight succeeds"
        " when it does not diverge and every channel its scenario commands settles (2 % band) before the end."
        " All controllers fly the same drawn vehicles and air (paired).",
        "",
    ]
    floor = campaign.band_floor
    if any(floor.values()):
        from groundstation.campaign.bands import FLOOR_FACTOR, SEEDS

        units = {"altitude": "m", "north": "m", "east": "m"}
        lines += [
            "**The band on fc's estimator.** The truth cannot be held closer to the target than the estimate"
            " is to the truth, so no band is tighter than what the sensors let any law resolve:"
            f" {FLOOR_FACTOR:g} x the {campaign.estimator} estimator's steady error RMS at hover on the nominal"
            f" vehicle (sitl's {campaign.profile} sensors along a known hover, no controller, the worst of"
            f" {len(SEEDS)} seeds; groundstation/campaign/bands.py), derived from the estimator alone and not from"
            " any law's flights: "
            + ", ".join(f"{name} {value:g} {units.get(name, 'deg')}" for name, value in floor.items())
            + ". A channel's band is the larger of its 2 % and that floor.",
            "",
        ]
    for scenario in campaign.scenarios:
        channels = commanded_channels(scenario)
        lines += [f"## {scenario.name}", "", "Success rate (95 % Clopper-Pearson interval):", ""]
        lines += _level_table(campaign, groups, scenario.name, _success_cell)
        guarded = [law.name for law in campaign.laws if not law.builtin]
        if guarded:
            lines += [
                "",
                f"Flights in which fc's guard took the vehicle from {', '.join(guarded)} and gave it to"
                " the proposed law (a non-finite wrench, or the envelope left for 0.05 s; such a flight"
                " is not a success):",
                "",
            ]
            lines += _level_table(
                campaign, groups, scenario.name, lambda g: f"{g['guard_trips']} of {g['flights']}", guarded
            )
        for channel in channels:
            lines += ["", f"{channel}: settling time p50 / p90 (s); IAE p50:", ""]
            lines += _level_table(campaign, groups, scenario.name, lambda g, ch=channel: _settling_cell(g, ch))
        for channel in held_channels(scenario):
            lines += [
                "",
                f"{channel}, held: largest error p50 / p90 / p99 (m), how far the air pushed the vehicle off:",
                "",
            ]
            lines += _level_table(campaign, groups, scenario.name, lambda g, ch=channel: _held_cell(g, ch))
        lines.append("")
    lines += _delay_table(campaign, table)
    lines += ["## Verdicts", ""]
    for controller in campaign.controllers:
        parts = []
        for scenario in campaign.scenarios:
            level, short = _robust_walk(groups, scenario.name, controller)
            # a level short of the mark with every flight a success says the sample was too small
            too_few = short is not None and short["flights"] > 0 and short["successes"] == short["flights"]
            enough = flights_to_show_robust()
            if too_few and level is None:
                where = "on the nominal model" if short["level"] == 0 else f"at level {100 * short['level']:g} %"
                verdict = f"all {short['flights']} flights {where} succeeded, too few to call it robust"
                verdict += f" ({enough} a level could)"
            elif level is None:
                verdict = "not robust even on the nominal model"
            elif level == 0:
                verdict = "robust only on the nominal model"
            else:
                verdict = f"robust up to level {100 * level:g} %"
            if too_few and level is not None:
                verdict += (
                    f"; all {short['flights']} flights at level {100 * short['level']:g} % succeeded, too few"
                    f" to show more ({enough} a level could)"
                )
            parts.append(f"{scenario.name}: {verdict}")
        lines.append(
            f"- **{controller}**: "
            + "; ".join(parts)
            + f" (robust: success interval's lower end ≥ {100 * ROBUST_SUCCESS:g} %)."
        )
    lines += ["", "## Figures", ""]
    lines += [f"![{n}]({n})" for n in figure_names]
    return "\n".join(lines) + "\n"


def _level_table(
    campaign: Campaign, groups: list[dict], scenario: str, cell, controllers: list[str] | None = None
) -> list[str]:
    """A table with a row per controller and a column per level, each cell ``cell(group)``."""
    header = ["controller", *[f"level {100 * lv:g}%" for lv in campaign.levels]]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for controller in controllers or campaign.controllers:
        cells = [cell(_cell(groups, scenario, controller, lv)) for lv in campaign.levels]
        lines.append("| " + " | ".join([controller, *cells]) + " |")
    return lines


def _success_cell(g: dict) -> str:
    rate, (lo, hi) = g["success_rate"], g["ci95"]
    return "-" if rate is None else f"{100 * rate:.1f} % [{100 * lo:.1f}, {100 * hi:.1f}]"


def _settling_cell(g: dict, channel: str) -> str:
    st, iae = g["settling_time"][channel], g["iae"][channel]
    return f"{_f(st['p50'])} / {_f(st['p90'])}; {_f(iae['p50'])}"


def _held_cell(g: dict, channel: str) -> str:
    e = g["max_error"][channel]
    return " / ".join("-" if e[p] is None else f"{e[p]:.2f}" for p in ("p50", "p90", "p99"))


def _delay_table(campaign: Campaign, table) -> list[str]:
    """Success rate by the drawn actuator delay in whole control ticks (levels above 0 pooled):
    the uncertainty that breaks the high-gain laws first."""
    cols = table.to_pydict()
    ticks = np.round(np.array(cols["truth_delay_s"]) * campaign.rate_hz).astype(int)
    level = np.array(cols["level"], dtype=float)
    scen, ctrl = np.array(cols["scenario"]), np.array(cols["controller"])
    success = np.array(cols["success"], dtype=bool)
    bins = [(0, 0, "0"), (1, 1, "1"), (2, 2, "2"), (3, 10**9, "3+")]
    if not campaign.uncertainty.get("delay_s"):
        return []
    base = campaign.base_delay_s
    header = ["scenario", "controller", *[f"delay {b[2]} ticks" for b in bins]]
    lines = [
        "## Success by actuator delay",
        "",
        f"Levels above 0 pooled; the delay is drawn in [{base:g}, {f'{base:g} + ' if base else ''}level x"
        f" {campaign.uncertainty['delay_s']:g} s] and flown"
        f" in whole control ticks of {1e3 / campaign.rate_hz:g} ms. Success rate (flights):",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
    ]
    for scenario in campaign.scenarios:
        for controller in campaign.controllers:
            row = [scenario.name, controller]
            for lo, hi, _ in bins:
                m = (scen == scenario.name) & (ctrl == controller) & (level > 0) & (ticks >= lo) & (ticks <= hi)
                n = int(m.sum())
                row.append("-" if n == 0 else f"{100 * success[m].mean():.0f} % ({n})")
            lines.append("| " + " | ".join(row) + " |")
    return [*lines, ""]


def _cells(groups: list[dict], scenario: str, controller: str) -> list[dict]:
    return sorted((g for g in groups if g["scenario"] == scenario and g["controller"] == controller), key=_level)


def _cell(groups: list[dict], scenario: str, controller: str, level: float) -> dict:
    return next(g for g in _cells(groups, scenario, controller) if g["level"] == level)


def _level(group: dict) -> float:
    return group["level"]


def _f(v: float | None) -> str:
    return "-" if v is None else f"{v:.3g}"
