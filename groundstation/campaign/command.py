"""``gcs campaign FILE --out DIR``: run a campaign and write its results; or fly one of its
flights again alone (``--flight ID``), with a plot and a trace."""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from fc.control.law_loader import tick_seconds
from groundstation.campaign import report
from groundstation.campaign.draws import draw
from groundstation.campaign.runner import (
    MANIFEST,
    CompileAside,
    batch_path,
    batches,
    fly_truths,
    prepare_directory,
    read_rows,
    run,
    stderr_progress,
)
from groundstation.campaign.spec import CampaignError, load_campaign, ticks_of


def campaign_command(args) -> int:
    campaign = load_campaign(args.file)
    if args.flight is not None:
        return refly(campaign, args.flight, args.plot, args.trace, args.json)
    if args.out is None:
        raise CampaignError("--out DIR is needed (where the results go)")
    if args.workers is not None and args.workers < 1:
        raise CampaignError(f"--workers {args.workers} must be at least 1")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    aside = CompileAside(campaign)  # a cold cache's kernels compile while the directory is checked
    if aside.process is not None:
        print("gcs campaign: compiling the engine's kernels (numba; once, then cached)", file=sys.stderr, flush=True)
    try:
        migrated = prepare_directory(campaign, out, args.resume)  # refused before anything is said or flown
    except BaseException:
        aside.cancel()
        raise
    if migrated:
        print(f"gcs campaign: {migrated}", file=sys.stderr, flush=True)
    workers = args.workers or os.cpu_count() or 1
    for law in campaign.laws:  # a user's tick, as its smoke test timed it when the campaign loaded
        seconds = None if law.builtin else tick_seconds(law)
        if seconds is not None:
            ticks = ticks_of(campaign, law)
            print(
                f"gcs campaign: {law.name}: tick {seconds * 1e6:.1f} us at hover; its {ticks:,} ticks take about"
                f" {ticks * seconds / workers:.2g} s of this campaign on {workers} worker(s)",
                file=sys.stderr,
                flush=True,
            )
    start = time.perf_counter()
    where = f"on {args.scheduler}" if args.scheduler else f"{args.workers or os.cpu_count()} local worker(s)"
    print(
        f"gcs campaign: {campaign.name}: {campaign.flight_count:,} flights in {len(batches(campaign))} batches,"
        f" {where}",
        file=sys.stderr,
        flush=True,
    )
    aside.done()
    stats = run(
        campaign,
        out,
        args.workers,
        args.scheduler,
        True,  # the directory is ours now
        stderr_progress(),
        args.batch_timeout,
        lambda line: print(f"gcs campaign: {line}", file=sys.stderr, flush=True),
    )
    table = read_rows([batch_path(out, b) for b in batches(campaign)])
    import pyarrow.parquet as pq

    pq.write_table(table, out / "flights.parquet")
    wall = time.perf_counter() - start
    runs = record_run(out, wall, stats.workers, stats.batches_flown)
    doc = report.summary(campaign, table, sum(r["wall_time_s"] for r in runs), max(r["workers"] for r in runs))
    doc["runs"] = len(runs)
    report.write_summary(out / "summary.json", doc)
    names = report.figures(campaign, table, doc["groups"], out)
    command = f"gcs campaign {args.file} --out {args.out}"
    (out / "robustness.md").write_text(report.markdown(campaign, table, doc, names, command), encoding="utf-8")
    steps, total = doc["vehicle_steps"], doc["wall_time_s"]  # over every run of a resumed campaign
    print(
        f"gcs campaign: {table.num_rows:,} flights, {steps:,} vehicle-steps in {total:.1f} s"
        f" ({steps / max(total, 1e-9) / max(doc['workers'], 1) / 1e6:.2f} M vehicle-steps/s per worker);"
        f" written {out / 'flights.parquet'}, {out / 'summary.json'}, {out / 'robustness.md'}",
        file=sys.stderr,
    )
    if args.json:
        print(json.dumps(doc))
    return 0


def record_run(out: Path, wall_time_s: float, workers: int, batches_flown: int) -> list[dict]:
    """Add this run to DIR/campaign.json; every run so far (a resumed campaign has several)."""
    manifest = out / MANIFEST
    doc = json.loads(manifest.read_text(encoding="utf-8"))
    if batches_flown or not doc.get("runs"):
        doc.setdefault("runs", []).append(
            {"wall_time_s": round(wall_time_s, 2), "workers": workers, "batches": batches_flown}
        )
    manifest.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    return doc["runs"]


def refly(campaign, index: int, plot: str | None, trace: str | None, as_json: bool) -> int:
    """Fly flight ``index`` again, alone, with its drawn truth and air: the same metrics as its row."""
    from groundstation.plots import plot_flight
    from groundstation.sim import SimConfig, SimResult, write_trace
    from sitl.batch.layout import ATTITUDE_CHANNELS, CHANNELS
    from sitl.lockstep import FlightRecord
    from sitl.plant import PLANT_STATE_SIZE

    f = campaign.flight(index)
    scenario = campaign.scenarios[f.scenario]
    truth = draw(campaign, f)
    result = fly_truths(campaign, scenario, f.controller, [truth], trace=True)
    judged = CHANNELS if scenario.flies_position else CHANNELS[:ATTITUDE_CHANNELS]
    channels = {name: result.channel(0, name) for name in judged}
    doc = {
        "flight": index,
        "scenario": scenario.name,
        "controller": f.controller,
        "level": f.level,
        "sample": f.sample,
        **truth.columns,
        "diverged_reason": result.diverged_reason(0),
        "guard": None if (trip := result.guard_trip(0)) is None else {"reason": trip[0], "at_s": trip[1]},
        "channels": channels,
    }
    if plot or trace:
        ticks = result.vehicle_steps_of(0) // round(campaign.plant_rate_hz / campaign.rate_hz)
        path = result.trace[:ticks]
        refs = scenario.references(campaign.rate_hz)
        if scenario.flies_position:
            places = scenario.position_references(campaign.rate_hz)
            refs["north"], refs["east"] = (places[:, 0],), (places[:, 1],)
        record = FlightRecord(
            t=np.arange(ticks) / campaign.rate_hz,
            state=path[:, :13],
            rotor_speeds=path[:, 13:PLANT_STATE_SIZE],
            command=path[:, PLANT_STATE_SIZE:],
            setpoints=scenario.setpoints(campaign.rate_hz)[:ticks],
            control_rate_hz=campaign.rate_hz,
            plant_rate_hz=campaign.plant_rate_hz,
            wall_time_s=0.0,
            diverged_reason=result.diverged_reason(0),
            diverged_at=float(result.status[0, 1]) if result.diverged_reason(0) else None,
        )
        config = SimConfig(
            controller=campaign.law(f.controller).spec, rate_hz=campaign.rate_hz, plant_rate_hz=campaign.plant_rate_hz
        )
        sim = SimResult(scenario, config, record, {n: refs[n][0] for n in refs}, channels, f.controller)
        if plot:
            plot_flight(sim, plot)
        if trace:
            write_trace(sim, trace)
    if as_json:
        print(json.dumps(doc))
    else:
        print(f"flight {index}: {scenario.name}, {f.controller}, level {f.level:g}, sample {f.sample}")
        for key, value in truth.columns.items():
            print(f"  {key:30s} {value:.6g}")
        print(f"  diverged: {doc['diverged_reason'] or 'no'}")
        for name, m in channels.items():
            cells = ", ".join(f"{k} {'-' if v is None else f'{v:.4g}'}" for k, v in m.items())
            print(f"  {name:9s} {cells}")
    return 1 if doc["diverged_reason"] else 0
