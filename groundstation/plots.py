"""Plots of flights as PNG files (matplotlib, no display needed)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt

from groundstation.metrics import response_channels

_UNITS = {"roll": "deg", "pitch": "deg", "yaw": "deg", "altitude": "m"}


def plot_flight(result, path: str) -> None:
    """Roll, pitch, yaw and altitude against their references, and the four rotor speeds."""
    rec = result.record
    resp = response_channels(rec.state)
    fig, axes = plt.subplots(5, 1, figsize=(9, 12), sharex=True)
    for ax, name in zip(axes, ("roll", "pitch", "yaw", "altitude"), strict=False):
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
