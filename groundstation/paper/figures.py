"""The reproduction's figures (PNG): Figures 3-8 of the paper, the rate study, the corner poses."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt

from groundstation.paper.numbers import CASES, CHANNELS, CORNERS
from groundstation.paper.report import Results
from groundstation.paper.reproduction import RATE_STUDY_LAGS, RATE_STUDY_RATES

STYLE = {
    "proposed": {"color": "C0", "lw": 1.8},
    "nonlinear1": {"color": "C1", "lw": 1.2},
    "nonlinear2": {"color": "C2", "lw": 1.2},
    "nonlinear2-derived": {"color": "C2", "lw": 1.0, "ls": "--"},
    "nonlinear3": {"color": "C3", "lw": 1.2},
}
USER_COLORS = ("C4", "C5", "C6", "C8", "C9")


def style_of(results: Results, controller: str) -> dict:
    """A built-in's line style; a user's law (``gcs paper --controller``) in a colour of its own."""
    if controller in STYLE:
        return STYLE[controller]
    extra = [c for c in results.controllers if c not in STYLE]
    return {"color": USER_COLORS[extra.index(controller) % len(USER_COLORS)], "lw": 1.8, "ls": "-."}


UNITS = {"roll": "deg", "pitch": "deg", "yaw": "deg", "altitude": "m", "attitude": "deg"}


def _responses(
    results: Results, study: str, scenario: str, path: Path, title: str, channels: tuple[str, ...] = CHANNELS
) -> None:
    fig, axes = plt.subplots(len(channels), 1, figsize=(9, 2.4 * len(channels)), sharex=True)
    ref_drawn = set()
    for c in results.controllers:
        o = results.get(study, scenario, c)
        if o is None or not o.trace:
            continue
        tr = o.trace
        for ax, ch in zip(axes, channels, strict=True):
            if ch not in ref_drawn and f"{ch}_ref" in tr:
                ax.plot(tr["t"], tr[f"{ch}_ref"], "k:", lw=1, label="reference")
                ref_drawn.add(ch)
            label = results.label(c) + (" (diverged)" if o.result["diverged"] else "")
            ax.plot(tr["t"], tr[ch], label=label, **style_of(results, c))
            ax.set_ylabel(f"{ch} ({UNITS[ch]})")
            ax.grid(alpha=0.3)
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(fontsize=7, ncol=3, loc="best")
    axes[-1].set_xlabel("time (s)")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def rotor_speeds_figure(results: Results, path: Path) -> None:
    """Figure 3: rotor speeds for the 45 deg roll step, one panel per controller."""
    n = len(results.controllers)
    fig, axes = plt.subplots(n, 1, figsize=(9, 2.2 * n), sharex=True)
    for ax, c in zip(axes, results.controllers, strict=True):
        o = results.get("main", "step-1", c)
        if o is None:
            continue
        tr = o.trace
        for i in range(4):
            ax.plot(tr["t"], tr["rotors"][:, i], lw=1, label=f"rotor {i + 1}")
        ax.axhline(450.0, color="r", ls=":", lw=0.8)
        ax.set_ylabel(f"{results.label(c)}\n(rad/s)", fontsize=8)
        ax.set_xlim(0, 5)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=4)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle("Figure 3: rotor speeds, 45 deg roll step (limit 450 rad/s dotted)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def rate_study_figure(results: Results, path: Path) -> None:
    """Roll-step settling time against control rate; a failed run is drawn at the top."""
    fig, axes = plt.subplots(1, len(RATE_STUDY_LAGS), figsize=(11, 4.2), sharey=True)
    top = 14.0
    for ax, lag in zip(axes, RATE_STUDY_LAGS, strict=True):
        for k, c in enumerate(results.controllers):
            xs, ys, fx = [], [], []
            for r in RATE_STUDY_RATES:
                o = results.get("rate", "step-1", c, r, lag)
                if o is None:
                    continue
                t = o.result["channels"]["roll"]["settling_time"]
                if o.result["diverged"] or t is None:
                    fx.append(r)
                else:
                    xs.append(r)
                    ys.append(t)
            style = style_of(results, c)
            ax.plot(xs, ys, marker="o", label=results.label(c), color=style["color"], ls=style.get("ls", "-"))
            ax.scatter(fx, [top - 0.7 * k] * len(fx), marker="x", color=style["color"], s=60)
        ax.set_xscale("log")
        ax.set_xlim(0.7 * RATE_STUDY_RATES[0], 1.4 * RATE_STUDY_RATES[-1])
        ax.set_ylim(0.0, top + 0.5)
        ax.set_xlabel("control rate (Hz)")
        ax.set_title(f"motor lag {lag * 1000:g} ms (x near the top: that controller fails)")
        ax.grid(alpha=0.3, which="both")
    axes[0].set_ylabel("45 deg roll step settling time (s)")
    axes[0].legend(fontsize=8)
    fig.suptitle("Sampled-data study: the paper's gains against the control rate")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def write_figures(results: Results, directory: Path) -> list[Path]:
    directory.mkdir(parents=True, exist_ok=True)
    written = []
    p = directory / "fig3-rotor-speeds.png"
    rotor_speeds_figure(results, p)
    written.append(p)
    for fig_no, prefix, name in (
        (4, "step", "step"),
        (5, "ramp", "saturated ramp"),
        (6, "parabola", "saturated parabola"),
    ):
        for case in CASES:
            p = directory / f"fig{fig_no}-{prefix}-case{case}.png"
            _responses(results, "main", f"{prefix}-{case}", p, f"Figure {fig_no}: {name}, case {case}")
            written.append(p)
    for fig_no, scenario in ((7, "linear-segment"), (8, "sine")):
        p = directory / f"fig{fig_no}-{scenario}.png"
        _responses(results, "main", scenario, p, f"Figure {fig_no}: flight scenario, {scenario}")
        written.append(p)
    p = directory / "rate-study.png"
    rate_study_figure(results, p)
    written.append(p)
    for scenario in CORNERS:
        p = directory / f"corner-{scenario}.png"
        _responses(
            results, "corner", scenario, p, f"Beyond the paper: {scenario}", channels=("pitch", "attitude", "altitude")
        )
        written.append(p)
    return written
