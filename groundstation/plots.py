"""Plots of flights as PNG files (matplotlib, no display needed)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

from groundstation.metrics import response_channels

_UNITS = {"roll": "deg", "pitch": "deg", "yaw": "deg", "altitude": "m", "north": "m", "east": "m"}


def plot_flight(result, path: str) -> None:
    """Roll, pitch, yaw and altitude against their references, and the four rotor speeds; for a
    position scenario north and east in place of roll and pitch (the position loop's tilt is no
    reference the scenario gives)."""
    rec = result.record
    resp = {**response_channels(rec.state), "north": rec.state[:, 0], "east": rec.state[:, 1]}
    position = result.scenario.flies_position
    fig, axes = plt.subplots(5, 1, figsize=(9, 12), sharex=True)
    shown = ("north", "east", "yaw", "altitude") if position else ("roll", "pitch", "yaw", "altitude")
    for ax, name in zip(axes, shown, strict=False):
        ax.plot(rec.t, result.references[name][: len(rec.t)], "k--", lw=1, label="reference")
        ax.plot(rec.t, resp[name], lw=1.5, label=result.config.controller)
        ax.set_ylabel(f"{name} ({_UNITS[name]})")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="best")
    for i in range(4):
        axes[4].plot(rec.t, rec.rotor_speeds[:, i], lw=1, label=f"rotor {i + 1}")
    axes[4].axhline(result.config.vehicle.rotor_max, color="r", lw=0.8, ls=":", label="limit")
    axes[4].set_ylabel("rotor speed (rad/s)")
    axes[4].set_xlabel("time (s)")
    axes[4].legend(loc="best", ncol=5, fontsize=8)
    axes[4].grid(alpha=0.3)
    title = (
        f"{result.scenario.name}: {result.config.controller} at {result.config.rate_hz:g} Hz"
        f" (plant {result.config.effective_plant_rate_hz:g} Hz)"
    )
    if rec.diverged:
        title += f"\nDIVERGED at t = {rec.diverged_at:.2f} s: {rec.diverged_reason}"
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


LABEL_SPACING = 0.025
"""Events closer than this fraction of the time axis share one label (a dozen at boot piled up)."""


def event_labels(events: list[tuple[float, str]], span_s: float, longest: int = 60) -> list[tuple[float, str]]:
    """``events`` (time, text) as labels that do not overlap: those within ``LABEL_SPACING`` of the
    axis of the first of a group become one label, its first text and how many more."""
    gap = LABEL_SPACING * max(span_s, 1e-9)
    labels: list[tuple[float, str]] = []
    group: list[tuple[float, str]] = []
    for t, text in sorted(events, key=lambda e: e[0]):
        if group and t - group[0][0] > gap:
            labels.append(_label(group, longest))
            group = []
        group.append((t, text))
    if group:
        labels.append(_label(group, longest))
    return labels


def _label(group: list[tuple[float, str]], longest: int) -> tuple[float, str]:
    first = group[0][1][:longest]
    return group[0][0], first + (f" (+{len(group) - 1} more)" if len(group) > 1 else "")


def plot_telemetry(messages: list, path: str, title: str = "", position: bool | None = None) -> None:
    """A recorded flight (tlog records, or ``gcs fly``'s recording): attitude and altitude
    against the targets the vehicle reported (with ``position``, north and east too; None: when
    the vehicle flew to a place), the rotor outputs, and the modes (shaded) and events (marked)
    on the vehicle's time axis."""
    from groundstation.link.tlog import _held, telemetry_series

    s = telemetry_series(messages)
    position = bool(s["horizontal_targeted"].any()) if position is None else position
    if len(s["t"]) < 2:
        raise ValueError("no ATTITUDE telemetry to plot")
    fig, axes = plt.subplots(6 if position else 5, 1, figsize=(10, 14 if position else 12), sharex=True)
    for i, name in enumerate(("roll", "pitch", "yaw")):
        ax = axes[i]
        if len(s["t_target"]):
            ax.step(
                s["t"],
                _held(s["t_target"], s["attitude_target"][:, i], s["t"]),
                "k--",
                lw=1,
                where="post",
                label="target",
            )
        estimate = "vehicle (its estimate)" if len(s["t_truth"]) else "vehicle"
        ax.plot(s["t"], s["attitude"][:, i], lw=1.3, label=estimate)
        if len(s["t_truth"]):
            ax.plot(s["t_truth"], s["truth_attitude"][:, i], lw=1.0, color="C3", alpha=0.8, label="truth (simulator)")
        ax.set_ylabel(f"{name} (deg)")
    ax = axes[3]
    if len(s["t_position_target"]):
        target = _held(s["t_position_target"], s["altitude_target"], s["t_position"])
        ax.step(s["t_position"], target, "k--", lw=1, where="post", label="target")
    ax.plot(s["t_position"], s["altitude"], lw=1.3, label="vehicle")
    if len(s["t_truth"]):
        ax.plot(s["t_truth"], s["truth_altitude"], lw=1.0, color="C3", alpha=0.8, label="truth (simulator)")
    ax.set_ylabel("altitude (m)")
    if position:
        ax = axes[4]
        for i, name in enumerate(("north", "east")):
            if len(s["t_position_target"]):
                # where the vehicle reported no place, no target line
                placed = np.where(s["horizontal_targeted"], s["horizontal_target"][:, i], np.nan)
                target = _held(s["t_position_target"], placed, s["t_position"])
                ax.step(s["t_position"], target, "--", color=f"C{2 * i}", lw=1, where="post", label=f"{name} target")
            ax.plot(s["t_position"], s["horizontal"][:, i], lw=1.3, color=f"C{2 * i + 1}", label=name)
        ax.set_ylabel("north, east (m)")
        ax.legend(loc="best", ncol=2, fontsize=8)
    ax = axes[-1]
    for i in range(s["rotors"].shape[1]):
        ax.plot(s["t_servo"], s["rotors"][:, i], lw=1, label=f"rotor {i + 1}")
    ax.set_ylabel("rotor output (0-1)")
    ax.set_ylim(-0.05, 1.05)
    ax.set_xlabel("vehicle time (s)")
    ax.legend(loc="best", ncol=4, fontsize=8)
    axes[0].legend(loc="best", fontsize=8)
    t_end = float(s["t"][-1])
    for k, (t0, mode) in enumerate(s["modes"]):
        t1 = s["modes"][k + 1][0] if k + 1 < len(s["modes"]) else t_end
        for ax in axes:
            ax.axvspan(t0, t1, color=f"C{k % 10}", alpha=0.06, lw=0)
        axes[0].annotate(mode, (t0, 1.0), xycoords=("data", "axes fraction"), fontsize=7, rotation=90, va="top")
    for t_event, text in event_labels(s["events"], t_end - float(s["t"][0])):
        for ax in axes:
            ax.axvline(t_event, color="grey", lw=0.5, ls=":")
        label = axes[-1].annotate(text, (t_event, 0.02), xycoords=("data", "axes fraction"), fontsize=6, rotation=90)
        label.set_in_layout(False)  # a long label runs up over the panel; it must not spread the panels apart
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(title or "recorded flight")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
