"""Run a campaign: batches of flights as Dask tasks, each batch written to DIR as it arrives.

Tasks are batches of flights of one cell (scenario x controller x level), sized to a few
million vehicle-steps (seconds of work: no task under about a second). A task is a pure function
of the campaign and the batch (the draws come from the campaign's SeedSequence by flight), so
Dask may run it anywhere, in any order, and again if a worker dies: the results are the same.
Each finished batch is written to ``DIR/batches/`` at once, so ``--resume`` skips what is done.
"""

from __future__ import annotations

import json
import logging
import math
import os
import sys
import time
import traceback
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fc.control.guard import Envelope
from fc.control.law_loader import tick_seconds
from fc.kernels.jit import cache_key
from fc.process.profiles import load_profile
from groundstation.campaign.draws import Truth, draw
from groundstation.campaign.engine import BatchResult, channel_judging, fly
from groundstation.campaign.spec import Campaign, CampaignError
from groundstation.campaign.watch import BatchWatch
from groundstation.scenario import Scenario
from sitl.batch.layout import AIR_SIZE, CHANNELS, METRICS, STATUS_SIZE
from sitl.batch.sensing import sensing_compiled, sensing_kernel, sensing_stand_in

TASK_VEHICLE_STEPS = 4_000_000
"""About 4-8 s of work per task on one core: Dask's overhead per task stays small."""
MANIFEST = "campaign.json"
ERRORS_LOG = "errors.log"
"""Where a failed batch's traceback goes (the terminal gets one line that names this file)."""
LOCAL_CLUSTER_CONFIG = {"distributed.worker.profile.enabled": False}
"""The local cluster's workers do not run Dask's statistical profiler: it samples every worker
thread's stack every 10 ms for a dashboard that gcs campaign does not start, on the cores the
engine flies on."""
BATCH_TIMEOUT_FLOOR_S = 60.0
BATCH_TIMEOUT_FACTOR = 5.0
SLOWEST_ENGINE_STEPS_PER_S = 1e5
"""A batch's deadline: five times what it should take on a slow worker (the engine on fc's EKF
flies about 0.1 M vehicle-steps a second; docs/benchmarks.md), plus its law's own ticks as its
smoke test timed them, and never under a minute. A batch still flying then is a tick that never
returns (``groundstation.campaign.watch``)."""


@dataclass(frozen=True)
class Batch:
    index: int
    flights: tuple[int, ...]


def batches(campaign: Campaign) -> list[Batch]:
    """The campaign's flights, cut into tasks: each a run of one cell's samples."""
    out: list[Batch] = []
    for cell_start in range(0, campaign.flight_count, campaign.samples):
        scenario = campaign.scenarios[campaign.flight(cell_start).scenario]
        steps = scenario.duration * campaign.plant_rate_hz
        size = max(1, min(campaign.samples, math.ceil(TASK_VEHICLE_STEPS / steps)))
        for start in range(0, campaign.samples, size):
            stop = min(start + size, campaign.samples)
            out.append(Batch(len(out), tuple(range(cell_start + start, cell_start + stop))))
    return out


def commanded_channels(scenario, rate_hz: float = 1000.0) -> list[str]:
    """The channels a scenario asks to move (more than their fixed band): they must settle."""
    _, judgings = channel_judging(scenario, rate_hz)
    return [name for name in ("roll", "pitch", "yaw", "altitude", "north", "east") if judgings[name].moving]


def campaign_guard(law) -> Envelope | None:
    """A user's law flies a campaign under fc's guard, with its default envelope (the columns
    guard_tripped, guard_reason, guard_at_s); the paper's laws fly alone."""
    return None if law.builtin else Envelope()


def batch_deadline(campaign: Campaign, batch: Batch) -> float:
    """How long ``batch`` may fly before it is taken for hung (BATCH_TIMEOUT_*), in seconds."""
    first = campaign.flight(batch.flights[0])
    seconds = len(batch.flights) * campaign.scenarios[first.scenario].duration
    tick = tick_seconds(campaign.law(first.controller)) or 0.0
    expected = seconds * (campaign.plant_rate_hz / SLOWEST_ENGINE_STEPS_PER_S + campaign.rate_hz * tick)
    return max(BATCH_TIMEOUT_FLOOR_S, BATCH_TIMEOUT_FACTOR * expected)


def fly_truths(
    campaign: Campaign,
    scenario: Scenario,
    controller: str,
    truths: list[Truth],
    trace: bool = False,
    status: np.ndarray | None = None,
    floor: bool = True,
) -> BatchResult:
    """The engine's flights of ``controller`` through ``scenario``, one per drawn truth, as the
    campaign flies them: its rates, profile and gain set, and fc's guard over a user's law;
    ``status``: where the flights' status rows go (``engine.fly``); ``floor``: judged with the
    campaign's band floor (``Campaign.band_floor``; False for a flight whose judging means nothing)."""
    law = campaign.law(controller)
    return fly(
        scenario,
        law,
        campaign.vehicle,
        [t.vehicle for t in truths],
        campaign.rate_hz,
        campaign.plant_rate_hz,
        delays_s=np.array([t.delay_s for t in truths]),
        air=np.stack([t.air for t in truths]),
        noise_seeds=np.array([t.noise_seed for t in truths]),
        trace=trace,
        profile=campaign.profile,
        guard=campaign_guard(law),
        gains=campaign.gains(controller),
        estimator=campaign.estimator,
        band_floor=campaign.band_floor if floor else None,
        status=status,
    )


@dataclass(frozen=True)
class BatchFailure:
    """What a batch that raised sends home from its worker: one line, and the traceback for the log
    (a worker that raised would print the traceback itself, and Dask would retry it for nothing)."""

    line: str
    traceback: str
    lost: bool = False  # the batch did not end (it outlived its deadline, or its workers died): the rest flies on


def run_batch_reported(
    campaign: Campaign, batch: Batch, run_id: str | None = None, deadline_s: float | None = None
) -> list[dict] | BatchFailure:
    """``run_batch``, with an exception brought home as a ``BatchFailure``; with ``run_id``, watched:
    killed at ``deadline_s``, and the attempt after it sends home the hang (``watch``)."""
    watch = None if run_id is None else BatchWatch(run_id, batch.index, len(batch.flights))
    try:
        if watch is None:
            return run_batch(campaign, batch)
        hang = watch.left_by_a_killed_attempt()
        if hang is not None:
            return BatchFailure(_hang_line(campaign, batch, hang), "", lost=True)
        with watch.watching(deadline_s or BATCH_TIMEOUT_FLOOR_S, STATUS_SIZE) as status:
            return run_batch(campaign, batch, status)
    except Exception as exc:  # a law's error, a missing file: the user's to fix, said in one line
        text = " ".join(str(exc).split()) or "(no message)"
        return BatchFailure(f"{type(exc).__name__}: {text}", traceback.format_exc())


def _where(campaign: Campaign, batch: Batch) -> str:
    first = campaign.flight(batch.flights[0])
    return f"batch {batch.index} ({campaign.scenarios[first.scenario].name}, {first.controller})"


def _hang_line(campaign: Campaign, batch: Batch, hang) -> str:
    if hang.flight is None:
        which = "its last flight"
    else:
        f = campaign.flight(batch.flights[hang.flight])
        which = f"flight {f.index} (sample {f.sample}, level {f.level:g})"
    return (
        f"{_where(campaign, batch)}: {which} was still in the air after {hang.deadline_s:.0f} s, the batch's"
        " deadline: its law's tick never returned? The worker was stopped; the other batches fly on, and"
        " --resume flies this one again"
    )


def _failed(campaign: Campaign, out: Path, batch: Batch, failure: BatchFailure) -> CampaignError:
    """The one line of a failed batch; its traceback appended to ``out/errors.log``."""
    log = out / ERRORS_LOG
    where = _where(campaign, batch)
    with log.open("a", encoding="utf-8") as f:
        f.write(f"--- {where}, flights {batch.flights[0]}-{batch.flights[-1]}\n{failure.traceback}\n")
    return CampaignError(
        f"{where}: {failure.line} (the traceback is in {log}); the other batches stopped, and --resume flies"
        " what is missing"
    )


def run_batch(campaign: Campaign, batch: Batch, status: np.ndarray | None = None) -> list[dict]:
    """Fly one batch; one row per flight (the columns of DIR/flights.parquet)."""
    first = campaign.flight(batch.flights[0])
    scenario = campaign.scenarios[first.scenario]
    flights = [campaign.flight(i) for i in batch.flights]
    truths = [draw(campaign, f) for f in flights]
    result = fly_truths(campaign, scenario, first.controller, truths, status=status)
    must_settle = commanded_channels(scenario)
    rows = []
    for b, (f, truth) in enumerate(zip(flights, truths, strict=True)):
        reason = result.diverged_reason(b)
        row = {
            "flight": f.index,
            "scenario": scenario.name,
            "controller": f.controller,
            "level": f.level,
            "sample": f.sample,
            **truth.columns,
        }
        settled = True
        for name in CHANNELS:
            metrics = result.channel(b, name)
            for m in METRICS:
                row[f"{name}_{m}"] = metrics[m]
            if name in must_settle and metrics["settling_time"] is None:
                settled = False
        trip = result.guard_trip(b)
        row["diverged"] = reason is not None
        row["diverged_reason"] = reason
        row["guard_tripped"] = trip is not None
        row["guard_reason"] = trip[0] if trip else None
        row["guard_at_s"] = trip[1] if trip else None
        row["success"] = reason is None and settled and trip is None  # a rescued flight is the fallback's
        row["vehicle_steps"] = result.vehicle_steps_of(b)
        rows.append(row)
    return rows


ROWS_VERSION = 3
"""The version of what a batch's rows hold, in the manifest (``rows``): 1 had no guard columns
(before the guard flew in campaigns); 2 has them; 3 has north and east (position scenarios in the
engine). Bumped whenever the engine's rows change."""
GUARD_COLUMNS = {"guard_tripped": False, "guard_reason": None, "guard_at_s": None}
"""The columns version 2 added, and what a flight of version 1 had in them: no trip."""
POSITION_COLUMNS = {f"{name}_{m}": None for name in ("north", "east") for m in METRICS}
"""The columns version 3 added, and what a flight of version 2 had in them: nothing judged (no
position scenario flew in the engine then)."""
MIGRATIONS = {1: (GUARD_COLUMNS, "success", "guard"), 2: (POSITION_COLUMNS, "diverged", "position")}
"""From each version to the next: the columns it added, the column they go before (where
``run_batch`` puts them), and what they are."""


def prepare_directory(campaign: Campaign, out: Path, resume: bool) -> str | None:
    """Refuse a directory that holds another campaign's results, or results without --resume,
    batches that other code flew (``fc.kernels.jit.cache_key``: a resumed campaign would mix two
    versions' flights), or rows of another version that cannot be brought to this one. Rows of an older version are
    migrated (``MIGRATIONS``); returns the line that says so, or None."""
    manifest = out / MANIFEST
    fingerprint = campaign.fingerprint()
    code = cache_key()  # the engine's code: batches flown by other code are not resumed into these
    migrated = None
    if manifest.exists():
        try:
            held = json.loads(manifest.read_text(encoding="utf-8"))
        except (OSError, ValueError):
            held = {}
        if held.get("fingerprint") != fingerprint:
            raise CampaignError(
                f"{out}: holds the results of another campaign ({held.get('name', '?')},"
                f" {held.get('fingerprint', '?')}); choose another --out"
            )
        if not resume:
            raise CampaignError(f"{out}: holds this campaign's results already; add --resume to finish it")
        flown_by = held.get("kernels")  # None: written before quadsitl said, or no batch flown yet
        batches = any(out.glob("batches/*.parquet"))
        if batches and flown_by is not None and flown_by != code:
            raise CampaignError(
                f"{out}: its batches were flown by other code (kernels {flown_by[:12]}, these are {code[:12]}:"
                " a kernel's source, numba or Python changed), and --resume would mix the two; remove"
                f" {out / 'batches'} to fly them all again with this code"
            )
        migrated = _bring_rows_up_to_date(out, held)
        if held.get("rows") != ROWS_VERSION or (not batches and flown_by != code):
            held["rows"], held["kernels"] = ROWS_VERSION, held.get("kernels") if batches else code
            manifest.write_text(json.dumps(held, indent=1) + "\n", encoding="utf-8")
    elif any(out.glob("batches/*.parquet")) or (out / "flights.parquet").exists():
        raise CampaignError(f"{out}: holds results that are not from a campaign file; choose another --out")
    (out / "batches").mkdir(parents=True, exist_ok=True)
    if not manifest.exists():
        doc = {"name": campaign.name, "fingerprint": fingerprint, "rows": ROWS_VERSION, "kernels": code,
               "file": str(campaign.path), "runs": []}  # fmt: skip
        manifest.write_text(json.dumps(doc, indent=1) + "\n", encoding="utf-8")
    return migrated


def _with_columns(row: dict, columns: dict, before: str) -> dict:
    """``row`` with ``columns`` where ``run_batch`` puts them (before the column ``before``)."""
    out: dict = {}
    for key, value in row.items():
        if key == before:
            out.update(columns)
        out[key] = value
    return out


def _bring_rows_up_to_date(out: Path, held: dict) -> str | None:
    """Batches of an older version rewritten with the columns each later one added (``MIGRATIONS``:
    the guard's as "no trip", north and east as not judged); a version this code does not know
    refused in one line. Never two schemas in one directory."""
    import pyarrow.parquet as pq

    version = held.get("rows")
    paths = sorted(out.glob("batches/*.parquet"))
    if version is None:  # written before the manifest said: its columns say
        names = set(pq.read_schema(paths[0]).names) if paths else set()
        version = next((v for v in sorted(MIGRATIONS) if not set(MIGRATIONS[v][0]) <= names), ROWS_VERSION)
    if version == ROWS_VERSION:
        return None
    if version not in MIGRATIONS:
        raise CampaignError(
            f"{out}: its rows are version {version} and this quadsitl writes version {ROWS_VERSION}, which"
            " cannot be mixed with them; run the campaign again into another --out"
        )
    steps = [MIGRATIONS[v] for v in range(version, ROWS_VERSION)]
    changed = 0
    for path in paths:
        table = pq.read_table(path)
        rows = table.to_pylist()
        for columns, before, _ in steps:
            if not set(columns) <= set(table.column_names):
                rows = [_with_columns(row, columns, before) for row in rows]
        write_rows(rows, path)
        changed += 1
    (out / "flights.parquet").unlink(missing_ok=True)  # written again, whole, at the end
    added = " and ".join(f"its {what} columns" for _, _, what in steps)
    return (
        f"{out}: {changed} batches of rows version {version} brought to version {ROWS_VERSION} ({added} filled"
        " as the engine flew then: no guard trip, no position judged)"
    )


def batch_path(out: Path, batch: Batch) -> Path:
    return out / "batches" / f"batch-{batch.index:05d}.parquet"


def write_rows(rows: list[dict], path: Path) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    tmp = path.with_suffix(".tmp")
    pq.write_table(pa.Table.from_pylist(rows), tmp)
    os.replace(tmp, path)  # appears whole or not at all


def read_rows(paths: list[Path]):
    import pyarrow as pa
    import pyarrow.parquet as pq

    tables = [pq.read_table(p) for p in paths]
    table = pa.concat_tables(tables, promote_options="default") if tables else pa.table({})
    return table.sort_by("flight") if table.num_rows else table


@dataclass
class RunStats:
    workers: int
    wall_time_s: float
    batches_flown: int


def run(
    campaign: Campaign,
    out: Path,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    progress: Callable[[int, int], None] | None = None,
    batch_timeout_s: float | None = None,
    say: Callable[[str], None] = lambda line: None,
) -> RunStats:
    """Fly every batch not yet in ``out`` on a Dask cluster (local unless ``scheduler``). A batch
    still flying at its deadline (``batch_timeout_s``, else ``batch_deadline``) is stopped and said
    in one line, the others fly on, and a CampaignError at the end names what is missing."""
    from dask.distributed import Client, LocalCluster, as_completed

    prepare_directory(campaign, out, resume)
    todo = [b for b in batches(campaign) if not batch_path(out, b).exists()]
    total = len(batches(campaign))
    done = total - len(todo)
    start = time.perf_counter()
    if progress:
        progress(done, total)
    if not todo:
        return RunStats(workers or 0, 0.0, 0)
    warm_up(campaign)
    cluster = None
    lost: list[Batch] = []
    if scheduler:
        client = Client(scheduler)
    else:
        import dask

        n = workers or os.cpu_count() or 1
        with dask.config.set(LOCAL_CLUSTER_CONFIG):  # the nannies hand it to the workers they start
            cluster = LocalCluster(
                n_workers=n,
                threads_per_worker=1,
                processes=True,
                # no dashboard, but the scheduler's HTTP routes (health, metrics) still take a port:
                # any free one, so that two campaigns at once do not warn that 8787 is in use
                dashboard_address=":0",
                # a worker's heartbeat that meets the scheduler already closed at the end logs an
                # ERROR with a traceback (seen on a loaded machine) though nothing was lost; a
                # batch's own failure comes back through its future, and is said in one line
                silence_logs=logging.CRITICAL,
            )
        client = Client(cluster)
    try:
        n_workers = len(client.scheduler_info()["workers"])
        run_id = uuid.uuid4().hex[:12]
        futures = {
            client.submit(
                run_batch_reported,
                campaign,
                b,
                run_id,
                batch_timeout_s or batch_deadline(campaign, b),
                key=f"quadsitl-{campaign.fingerprint()}-{b.index}",
                retries=3,
            ): b
            for b in todo
        }
        for future in as_completed(futures):
            batch = futures[future]
            try:
                rows = future.result()
            except Exception as exc:  # KilledWorker: it killed every worker it had (hung elsewhere, or memory)
                rows = BatchFailure(f"{_where(campaign, batch)}: {type(exc).__name__}: {exc}", "", lost=True)
            if isinstance(rows, BatchFailure):
                if not rows.lost:
                    raise _failed(campaign, out, batch, rows)
                lost.append(batch)
                say(rows.line)
                continue
            path = batch_path(out, batch)
            try:
                write_rows(rows, path)
            except OSError as exc:  # a full disk, a directory gone
                raise CampaignError(
                    f"cannot write {path}: {exc.strerror or exc}; make room and run again with --resume"
                ) from None
            done += 1
            if progress:
                progress(done, total)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    if lost:
        raise CampaignError(
            f"{len(lost)} of {total} batches did not end (batch {', '.join(str(b.index) for b in lost)}), said above;"
            f" what did is in {out / 'batches'}, and --resume flies what is missing (a mended law is another"
            " campaign: give it another --out)"
        )
    return RunStats(n_workers, time.perf_counter() - start, len(todo))


def warm_up(campaign: Campaign) -> None:
    """One short flight of every controller (and of each in a position scenario, if the campaign
    has one: its loop is another kernel), so the engine is compiled before the workers start, and
    they load it from numba's cache.

    The first flight compiles what every flight shares (the loop, the sensing step, the
    estimator: about 36 s on this VM when the cache is cold); each law after it compiles only its
    own tick (about 1 s, ``sitl.batch.loop.flight_loop``). A user's law, flown under fc's guard,
    flies the guarded loop (another kernel, which every guarded law shares) and compiles its tick
    caught, in about a second too. ``gcs campaign`` has had the loops and the laws compiled aside
    (``CompileAside``) meanwhile; this then mostly loads them."""
    for controller in campaign.controllers:
        for scenario in _loop_kinds(campaign):
            _warm_one(campaign, scenario, controller)


class CompileAside:
    """While ``gcs campaign``'s process compiles the estimator (the band floor flies it: 16-18 s
    cold on this VM) and the sensing step (``sitl.batch.sensing.sensing_kernel``), a process of its own
    compiles the flight loop against a stand-in step (``sitl.batch.sensing.sensing_stand_in``) and the
    laws' ticks: the two halves of a cold first run's compiling, side by side on two cores.
    ``done`` finishes this process's half and waits for the other; ``cancel`` stops it. Nothing is
    started on the truth's profile, or when the sensing step is already in numba's cache. If the
    process fails, the warm-up compiles what it left (and numba says why on stderr)."""

    def __init__(self, campaign: Campaign) -> None:
        self.process = None
        if load_profile(campaign.profile).truth_to_controller or sensing_compiled():
            return
        import multiprocessing

        # spawned, not forked: a fork of a process that has started numba's threads may hang
        context = multiprocessing.get_context("spawn")
        self.process = context.Process(target=_compile_loop_and_laws, args=(campaign,), daemon=True)
        self.process.start()

    def done(self) -> None:
        if self.process is None:
            return
        sensing_kernel()  # compiled into numba's cache, or loaded
        self.process.join()
        self.process = None

    def cancel(self) -> None:
        if self.process is not None:
            self.process.terminate()
            self.process.join()
            self.process = None


def _compile_loop_and_laws(campaign: Campaign) -> None:
    from fc.control.contract import CAUGHT_TICK_SIGNATURE, ENGINE_TICK_SIGNATURE
    from fc.control.law_loader import engine_tick
    from fc.kernels.jit import pointer_kernel

    guarded_or_not = {}  # a law of each loop: the guarded one and the unguarded one
    for controller in campaign.controllers:
        guarded_or_not.setdefault(campaign_guard(campaign.law(controller)) is None, controller)
    with sensing_stand_in():
        for controller in guarded_or_not.values():
            for scenario in _loop_kinds(campaign):  # judged against no band floor: it would fly the estimator
                _warm_one(campaign, scenario, controller, floor=False)
    for controller in campaign.controllers:
        law = campaign.law(controller)
        if campaign_guard(law) is None:
            pointer_kernel(engine_tick(law), ENGINE_TICK_SIGNATURE)
        else:
            pointer_kernel(engine_tick(law, caught=True), CAUGHT_TICK_SIGNATURE)


def _loop_kinds(campaign: Campaign) -> list[Scenario]:
    """A scenario of each loop the campaign flies: an attitude one, a position one, or both."""
    kinds = [campaign.scenarios[0]]
    return kinds + [s for s in campaign.scenarios if s.flies_position != kinds[0].flies_position][:1]


def _warm_one(campaign: Campaign, scenario: Scenario, controller: str, floor: bool = True) -> None:
    """A hundredth of a second of ``scenario`` flown by ``controller`` on the nominal vehicle
    (``floor``: as ``fly_truths``)."""
    from dataclasses import replace

    nominal = Truth(campaign.vehicle, 0.0, np.zeros(AIR_SIZE), 0, {})
    fly_truths(campaign, replace(scenario, duration=0.01), controller, [nominal], floor=floor)


def stderr_progress() -> Callable[[int, int], None]:
    """A progress bar on stderr (rich) on a terminal; elsewhere a line every 10 %."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn, TimeRemainingColumn

    console = Console(stderr=True)
    if console.is_terminal:
        bar = Progress(
            "batches", BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), TimeRemainingColumn(), console=console
        )
        task = None

        def show(done: int, total: int) -> None:
            nonlocal task
            if task is None:
                bar.start()
                task = bar.add_task("campaign", total=total, completed=done)
            bar.update(task, completed=done)
            if done >= total:
                bar.stop()

        return show
    last = {"decile": -1}

    def line(done: int, total: int) -> None:
        decile = int(10 * done / max(total, 1))
        if decile != last["decile"]:
            last["decile"] = decile
            print(f"gcs campaign: {done}/{total} batches", file=sys.stderr, flush=True)

    return line
