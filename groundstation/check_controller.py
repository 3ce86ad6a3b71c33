"""``gcs check-controller LAW``: one scenario flown by every path a law flies, side by side.

1. in process (``gcs sim``: ``sitl.lockstep`` with ``fc.control.flight_controller``) and
2. in the batched engine of campaigns (``sitl.batch``), at the same rates: the same arithmetic,
   so their metrics must agree to 1e-9;
3. fc's autopilot in process (``gcs sim --profile ideal``: the guard, the modes, 250 Hz) and
4. ``fc --lockstep --gcs-sync 0.02 --profile ideal --controller LAW`` over MAVLink, flown by ``gcs fly``: the
   same flight through sockets, so the commanded channels must agree to 1 %, as
   ``tests/test_sim_profile.py`` holds the paper's laws to, or to what the MAVLink path can
   resolve where that is more: it judges the flight against the targets the vehicle reports,
   which stream at 50 Hz (ATTITUDE_TARGET) and 10 Hz (POSITION_TARGET_LOCAL_NED), so the step's
   time is known there to one period of its stream. A settling time is allowed that period, an
   IAE the step times that period (a law that settles the 20 deg roll in 0.35 s moved by 2-3 %
   between two runs of the same flight for that reason alone).

Exit 0 when both pairs agree, 1 when one does not, 2 for a law that cannot fly at all.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import signal
import socket
import subprocess
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from fc.control.law_loader import load_law
from fc.model.vehicle import VehicleParams
from fc.process.telemetry import STREAM_RATES_HZ
from groundstation.scenario import load_scenario, parse_scenario

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SCENARIO = """\
name = "check-roll-and-climb"
duration = 8.0
[roll]
shape = "step"
final = 20.0
start = 0.5
[altitude]
shape = "step"
final = 2.0
start = 1.0
"""
"""A roll step and a climb in one flight: an attitude channel and the altitude channel judged."""
CHANNELS = ("roll", "pitch", "yaw", "altitude")
METRICS = ("settling_time", "iae", "max_error")
ENGINE_TOLERANCE = 1e-9  # relative, with 1e-12 absolute
WIRE_TOLERANCE = 0.01  # relative, on the commanded channels
TARGET_PERIOD_S = {
    "roll": 1.0 / STREAM_RATES_HZ["ATTITUDE_TARGET"],
    "pitch": 1.0 / STREAM_RATES_HZ["ATTITUDE_TARGET"],
    "yaw": 1.0 / STREAM_RATES_HZ["ATTITUDE_TARGET"],
    "altitude": 1.0 / STREAM_RATES_HZ["POSITION_TARGET_LOCAL_NED"],
}
"""How precisely the MAVLink path knows when a channel's reference moved (the module docstring)."""
FC_TIMEOUT_S = 240.0
GCS_SYNC_S = 0.02
"""fc waits for gcs fly every this much vehicle time: a setpoint period (gcs fly sends 50 a second)."""
UNTIMED_BUDGET_MS = 1000.0
"""GRD_BUDGET_MS of both fc paths: the check compares the law's flights, not how long its ticks took."""


@dataclass
class CheckResult:
    law: str
    scenario: str
    paths: dict[str, dict]  # path -> channel -> metric -> value
    engine_ok: bool
    wire_ok: bool
    commanded: tuple[str, ...]
    notes: list[str]

    @property
    def ok(self) -> bool:
        return self.engine_ok and self.wire_ok

    def to_json(self) -> dict:
        return {
            "controller": self.law,
            "scenario": self.scenario,
            "paths": self.paths,
            "in_process_vs_batched_within_1e-9": self.engine_ok,
            "mavlink_vs_fc_in_process_within_1pct": self.wire_ok,
            "commanded": list(self.commanded),
            "agree": self.ok,
            "notes": self.notes,
        }


def check_controller(
    spec: str,
    scenario_path: str | None = None,
    rate_hz: float = 4000.0,
    say: Callable[[str], None] = lambda line: None,
) -> CheckResult:
    """Fly the scenario file (default: a roll step and a climb) with law ``spec`` through the four paths."""
    from groundstation.campaign.engine import channel_judging
    from groundstation.campaign.engine import fly as fly_batch
    from groundstation.campaign.runner import commanded_channels
    from groundstation.sim import FcSimConfig, SimConfig, simulate, simulate_fc

    law = load_law(spec)  # a bad law: LawError (exit 2) before anything flies
    if scenario_path is not None:
        scenario, text = load_scenario(scenario_path), Path(scenario_path).read_text(encoding="utf-8")
    else:
        scenario, text = parse_scenario(tomllib.loads(SCENARIO), "check-controller"), SCENARIO
    vehicle = VehicleParams()
    say(f"1/4 in process ({law.name}, {rate_hz:g} Hz)")
    sim = simulate(scenario, SimConfig(controller=law.spec, rate_hz=rate_hz, vehicle=vehicle))
    say("2/4 batched engine")
    batch = fly_batch(scenario, law, vehicle, [vehicle], rate_hz, sim.config.effective_plant_rate_hz)
    say("3/4 fc's autopilot in process (gcs sim --profile ideal)")
    with tempfile.TemporaryDirectory() as tmp:
        # the guard's time budget is wall time, which differs between two runs of one flight: off here
        params = Path(tmp) / "fc.params"
        params.write_text(f"GRD_BUDGET_MS {UNTIMED_BUDGET_MS:g}\n" if not law.builtin else "", encoding="utf-8")
        config = FcSimConfig(profile="ideal", controller=law.spec, vehicle=vehicle, params=str(params))
        local = simulate_fc(scenario, config).report
        say("4/4 fc --lockstep over MAVLink (gcs fly)")
        wire = fly_over_mavlink(law.spec, text, str(params))
    paths = {
        "in_process": _pick(sim.metrics),
        "batched": _pick({c: batch.channel(0, c) for c in CHANNELS}),
        "fc_in_process": _pick(local["channels"]),
        "fc_mavlink": _pick(wire["channels"]),
    }
    notes = []
    for name, flight in (("fc in process", local), ("fc over MAVLink", wire)):
        if flight.get("diverged"):
            notes.append(f"{name}: {flight.get('diverged_reason')}")
    commanded = tuple(commanded_channels(scenario))
    steps = {name: j.step for name, j in channel_judging(scenario, rate_hz)[1].items()}
    engine_ok = all(
        _close(paths["in_process"][c][m], paths["batched"][c][m], ENGINE_TOLERANCE, 1e-12)
        for c in CHANNELS
        for m in METRICS
    )
    wire_ok = not notes and all(
        _close(paths["fc_in_process"][c][m], paths["fc_mavlink"][c][m], WIRE_TOLERANCE, wire_allowance(c, m, steps[c]))
        for c in commanded
        for m in METRICS
    )
    return CheckResult(law.name, scenario.name, paths, engine_ok, wire_ok, commanded, notes)


def wire_allowance(channel: str, metric: str, step: float) -> float:
    """What the MAVLink path cannot resolve of ``metric``: a target stream's period of it."""
    period = TARGET_PERIOD_S[channel]
    return {"settling_time": period, "iae": abs(step) * period}.get(metric, 0.0)


def _pick(channels: dict) -> dict:
    return {c: {m: channels.get(c, {}).get(m) for m in METRICS} for c in CHANNELS}


def _close(a: float | None, b: float | None, rel: float, absolute: float) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return math.isclose(a, b, rel_tol=rel, abs_tol=absolute)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def fly_over_mavlink(spec: str, scenario_text: str, params: str | None = None) -> dict:
    """``fc --lockstep --profile ideal --controller SPEC`` and ``gcs fly`` against it, as a user
    runs them; both processes are stopped whatever happens."""
    port = _free_udp_port()
    fc_cmd = [sys.executable, "-m", "fc.cli", "--udp", str(port), "--lockstep", "--profile", "ideal"]
    # paced by gcs fly (it answers TIMESYNC): on a loaded host a free lockstep vehicle outran its
    # heartbeats into the ground-station failsafe
    fc_cmd += ["--gcs-sync", str(GCS_SYNC_S)]
    fc_cmd += ["--controller", str(spec), *(["--params", params] if params else [])]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scenario.toml"
        path.write_text(scenario_text, encoding="utf-8")
        fc = subprocess.Popen(
            fc_cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True
        )
        try:
            gcs_cmd = [sys.executable, "-m", "groundstation.cli", "fly", str(path), "--json"]
            gcs_cmd += ["--connect", f"udpin:127.0.0.1:{port}"]
            done = subprocess.run(gcs_cmd, capture_output=True, text=True, timeout=FC_TIMEOUT_S, check=False)
        finally:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(fc.pid, signal.SIGTERM)
            try:
                out, _ = fc.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(fc.pid, signal.SIGKILL)
                out, _ = fc.communicate()
    if done.returncode not in (0, 1) or not done.stdout.strip():
        tail = (done.stderr.strip().splitlines() or ["no output"])[-1]
        fc_tail = (out or "").strip().splitlines()[-1:] or [""]
        raise RuntimeError(f"gcs fly against fc --controller {spec} failed: {tail} (fc: {fc_tail[0]})")
    return json.loads(done.stdout)


def format_table(result: CheckResult) -> str:
    """The four paths side by side, with the two differences that must be small."""
    head = (
        f"{'channel':<10}{'metric':<15}{'in process':>12}{'batched':>12}{'|diff|':>10}"
        f"{'fc local':>12}{'fc MAVLink':>12}{'diff %':>9}"
    )
    lines = [f"{result.law} on {result.scenario}", "", head, "-" * len(head)]
    for c in CHANNELS:
        for m in METRICS:
            p = {k: v[c][m] for k, v in result.paths.items()}
            d1 = _diff(p["in_process"], p["batched"])
            d2 = _pct(p["fc_in_process"], p["fc_mavlink"]) if c in result.commanded else "-"
            lines.append(
                f"{c:<10}{m:<15}{_num(p['in_process']):>12}{_num(p['batched']):>12}{d1:>10}"
                f"{_num(p['fc_in_process']):>12}{_num(p['fc_mavlink']):>12}{d2:>9}"
            )
    lines.append("")
    lines.append(
        f"in process vs batched (every metric, 1e-9): {'agree' if result.engine_ok else 'DISAGREE'};"
        f" fc in process vs over MAVLink ({', '.join(result.commanded)}; 1 %, or a target stream's period):"
        f" {'agree' if result.wire_ok else 'DISAGREE'}"
    )
    lines += [f"note: {n}" for n in result.notes]
    return "\n".join(lines)


def _num(v: float | None) -> str:
    return "never" if v is None else f"{v:.6g}"


def _diff(a: float | None, b: float | None) -> str:
    if a is None or b is None:
        return "-" if a is None and b is None else "n/a"
    return f"{abs(a - b):.1e}"


def _pct(a: float | None, b: float | None) -> str:
    if a is None or b is None:
        return "-" if a is None and b is None else "n/a"
    return f"{100.0 * abs(a - b) / max(abs(a), 1e-12):.2f}"
