"""Human-readable text for results (the JSON is in ``groundstation.sim``)."""

from __future__ import annotations

from groundstation.scenario import CHANNELS, POSITION_CHANNELS

_UNITS = {**CHANNELS, **POSITION_CHANNELS, "attitude": "deg"}


def _fmt(value: float | None, spec: str, suffix: str = "") -> str:
    if value is None:
        return "never" if suffix == " s" else "-"
    return f"{value:{spec}}{suffix}"


def sim_summary(result) -> str:
    """A header line, a divergence line if any, and one row per channel."""
    data = result.to_json()
    lines = [
        f"{data['scenario']}: {data['controller']}, control {data['rate_hz']:g} Hz, plant"
        f" {data['plant_rate_hz']:g} Hz, {data['saturation']} mixer, Jz = {data['vehicle']['Jz']:g}",
        f"{result.record.duration_s:.2f} s flown in {data['wall_time_s']:.3f} s wall"
        f" ({data['real_time_factor']:g}x real time)",
    ]
    if data["diverged"]:
        lines.append(f"DIVERGED: {data['diverged_reason']}")
    return "\n".join(lines + channel_table(data["channels"]))


def channel_table(channels: dict[str, dict]) -> list[str]:
    """One row per channel of metrics, and the line that says what they mean."""
    header = f"{'channel':<15}{'settling':>10}{'overshoot':>11}{'ss error':>11}{'max error':>11}{'IAE':>11}{'MAE':>10}"
    lines = ["", header, "-" * len(header)]
    for name, m in channels.items():
        if not m:
            continue
        lines.append(
            f"{name + ' (' + _UNITS[name] + ')':<15}{_fmt(m['settling_time'], '.3f', ' s'):>10}"
            f"{_fmt(m['overshoot_pct'], '.2f', ' %'):>11}{m['steady_state_error']:>11.4g}"
            f"{m['max_error']:>11.4g}{m['iae']:>11.4g}{m['mae']:>10.4g}"
        )
    lines.append("")
    fixed = "1 deg / 0.02 m"
    if any(name in channels for name in POSITION_CHANNELS):
        fixed += ", north and east 0.2 m"
    lines.append(
        f"settling: 2 % band of the commanded change (fixed {fixed} band where the reference"
        " does not move); IAE = integral |e| dt; MAE = IAE / duration"
    )
    return lines


def flight_summary(data: dict) -> str:
    """``gcs fly`` and ``gcs report``: what flew, its modes and events, and the metrics table."""
    what = data.get("scenario") or data.get("file", "flight")
    controller = data.get("controller") or "controller unknown"
    rate = f", control {data['rate_hz']:g} Hz" if data.get("rate_hz") else ""
    lines = [f"{what}: {controller}{rate}, {data['messages']} messages over {data['duration_s']:g} s"]
    if data.get("wall_time_s") is not None:
        lines.append(f"flown in {data['wall_time_s']:.1f} s wall ({data['real_time_factor']:g}x real time)")
    if data.get("diverged"):
        lines.append(f"INTERRUPTED: {data['diverged_reason']}")
    if data.get("modes"):
        lines.append("modes: " + ", ".join(f"{mode} ({t:g} s)" for t, mode in data["modes"]))
    for t, text in data.get("events", []):
        lines.append(f"  {t:8.2f} s  {text}")
    if not data["channels"]:
        return "\n".join([*lines, "no ATTITUDE and ATTITUDE_TARGET telemetry to judge"])
    window = data.get("window_s")
    if window:
        lines.append(f"metrics over vehicle time {window[0]:g}-{window[1]:g} s, against the vehicle's reported targets")
    return "\n".join(lines + channel_table(data["channels"]))


def side_by_side(before: dict, after: dict) -> str:
    """``gcs replay --refly``: the recorded flight and the new one, metric by metric."""
    names = [n for n in ("roll", "pitch", "yaw", "altitude") if before["channels"].get(n) or after["channels"].get(n)]
    who = (
        f"recorded: {before.get('controller') or 'controller unknown'}",
        f"again: {after.get('controller') or 'controller unknown'}",
    )
    header = f"{'channel':<15}{'metric':<12}{who[0]:>26}{who[1]:>26}"
    lines = [header, "-" * len(header)]
    for name in names:
        for metric, spec, unit in (("settling_time", ".3f", " s"), ("max_error", ".4g", ""), ("iae", ".4g", "")):
            a = before["channels"].get(name, {}).get(metric)
            b = after["channels"].get(name, {}).get(metric)
            lines.append(
                f"{name + ' (' + _UNITS[name] + ')':<15}{metric:<12}{_fmt(a, spec, unit):>26}{_fmt(b, spec, unit):>26}"
            )
    if after.get("diverged"):
        lines.append(f"the new flight was INTERRUPTED: {after['diverged_reason']}")
    return "\n".join(lines)
