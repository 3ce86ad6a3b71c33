"""gcs campaign end to end with a small campaign on a real local Dask cluster: the same results
for one worker or two, and when a worker is killed mid-campaign; --resume; refusals; bad files;
a flight flown again alone gives its row's numbers; the summary's arithmetic."""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from groundstation.campaign.report import clopper_pearson, flights_to_show_robust
from groundstation.campaign.runner import prepare_directory
from groundstation.campaign.spec import load_campaign

ROOT = Path(__file__).resolve().parents[1]

SCENARIO = """name = "short-roll"
duration = 2.0
initial_altitude = 0.0
[roll]
shape = "step"
final = 30.0
"""

CAMPAIGN = """name = "test"
scenarios = ["short-roll.toml"]
controllers = ["proposed", "nonlinear3"]
levels = [0.0, 0.1, 0.3]
samples = {samples}
seed = 11
rate_hz = 4000

[uncertainty]
mass = 1.0
inertia = 1.0
drag = 1.0
motor_time_constant_s = 0.02
delay_s = 0.002

[wind]
mean_mps = 8.0
turbulence = "dryden"
gust_mps = 4.0
"""


def _write(tmp: Path, samples: int = 60, **changes: str) -> Path:
    (tmp / "short-roll.toml").write_text(SCENARIO)
    text = CAMPAIGN.format(samples=samples)
    for old, new in changes.items():
        text = text.replace(old, new)
    path = tmp / "campaign.toml"
    path.write_text(text)
    return path


def _gcs(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "groundstation.cli", "campaign", *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )


def _table(out: Path) -> dict:
    return pq.read_table(out / "flights.parquet").to_pydict()


@pytest.fixture(scope="module")
def one_worker(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("one")
    path = _write(tmp)
    run = _gcs(str(path), "--out", str(tmp / "out"), "--workers", "1", "--json")
    assert run.returncode == 0, run.stderr
    return {"path": path, "out": tmp / "out", "summary": json.loads(run.stdout), "stderr": run.stderr}


def _descendants(pid: int) -> list[int]:
    """Every process below ``pid``, whichever of its threads started it (Dask's nannies start
    their workers from the event loop's thread, so /proc/PID/task/PID/children misses them)."""
    out = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            kids = [int(p) for p in (task / "children").read_text().split()]
        except (FileNotFoundError, ProcessLookupError):
            continue
        for k in kids:
            out += [k, *_descendants(k)]
    return out


def _cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read().replace(b"\0", b" ").decode()
    except FileNotFoundError:
        return ""


def test_a_campaign_writes_its_table_summary_report_and_figures(one_worker):
    out, summary = one_worker["out"], one_worker["summary"]
    t = _table(out)
    assert len(t["flight"]) == 2 * 3 * 60 and t["flight"] == sorted(t["flight"])
    for column in ("truth_mass", "truth_jz", "truth_wind_mean_mps", "success", "diverged_reason", "roll_settling_time"):
        assert column in t
    assert {round(w, 9) for w, lv in zip(t["truth_wind_mean_mps"], t["level"], strict=True) if lv == 0.3} == {2.4}
    assert max(t["truth_mass"]) <= 0.65 * 1.3 + 1e-12 and min(t["truth_mass"]) >= 0.65 * 0.7 - 1e-12
    assert summary["flights"] == 360 and summary["workers"] == 1 and len(summary["groups"]) == 6
    g = summary["groups"][0]
    assert g["flights"] == 60 and g["successes"] == 60 and g["ci95"] == pytest.approx(list(clopper_pearson(60, 60)))
    assert summary["vehicle_steps"] == sum(t["vehicle_steps"])
    assert json.loads((out / "summary.json").read_text()) == summary
    report = (out / "robustness.md").read_text()
    assert "Success rate" in report and "## Verdicts" in report
    # 60 of 60 bound the rate only above 94.0 %: the verdict says the sample was too small, not the law
    assert g["level"] == 0.0 and clopper_pearson(60, 60)[0] < 0.95 <= clopper_pearson(72, 72)[0]
    assert flights_to_show_robust() == 72
    assert f"{g['controller']}**: {g['scenario']}: all 60 flights on the nominal model succeeded, too few" in report
    for png in ("success-rate.png", "settling-time-box.png", "iae-box.png", "settling-ecdf.png"):
        assert (out / png).stat().st_size > 10_000 and f"]({png})" in report
    assert "batches" in one_worker["stderr"]  # progress was shown


def test_two_workers_with_one_killed_mid_campaign_give_the_same_results(one_worker, tmp_path):
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "groundstation.cli",
            "campaign",
            str(one_worker["path"]),
            "--out",
            str(out),
            "--workers",
            "2",
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    killed = None
    end = time.monotonic() + 240
    while proc.poll() is None and time.monotonic() < end:
        if killed is None and any((out / "batches").glob("*.parquet")):
            workers = [p for p in _descendants(proc.pid) if "multiprocessing" in _cmdline(p) and "spawn" in _cmdline(p)]
            workers = [p for p in workers if "resource_tracker" not in _cmdline(p)]
            if workers:
                killed = workers[-1]
                os.kill(killed, signal.SIGKILL)
        time.sleep(0.05)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert killed is not None, "no worker was running to kill"
    assert len(list((out / "batches").glob("*.parquet"))) == 6
    assert _table(out) == _table(one_worker["out"])


def test_resume_flies_only_what_is_missing_and_the_results_are_the_same(one_worker, tmp_path):
    out = tmp_path / "out"
    first = _gcs(str(one_worker["path"]), "--out", str(out), "--workers", "1")
    assert first.returncode == 0, first.stderr
    again = _gcs(str(one_worker["path"]), "--out", str(out), "--workers", "1")
    assert again.returncode == 2 and "add --resume" in again.stderr
    batches = sorted((out / "batches").glob("*.parquet"))
    batches[2].unlink()
    resumed = _gcs(str(one_worker["path"]), "--out", str(out), "--workers", "1", "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert "5/6 batches" in resumed.stderr and "0/6" not in resumed.stderr
    assert _table(out) == _table(one_worker["out"])


def test_resume_refuses_batches_that_other_code_flew(one_worker, tmp_path):
    """A campaign resumed after a kernel's source changed would mix two versions' flights in one
    table without a word: refused, and the way out said. Its manifest names the code it flew."""
    from fc.kernels.jit import cache_key

    out = tmp_path / "stale"
    shutil.copytree(one_worker["out"], out)
    manifest = json.loads((out / "campaign.json").read_text())
    assert manifest["kernels"] == cache_key()
    manifest["kernels"] = "0" * 64  # as an older checkout of the engine flew them
    (out / "campaign.json").write_text(json.dumps(manifest))
    (out / "batches" / "batch-00004.parquet").unlink()
    resumed = _gcs(str(one_worker["path"]), "--out", str(out), "--workers", "1", "--resume")
    assert resumed.returncode == 2
    assert "its batches were flown by other code (kernels 000000000000" in resumed.stderr
    assert f"remove {out / 'batches'} to fly them all again" in resumed.stderr
    assert len(list((out / "batches").glob("*.parquet"))) == 5  # nothing flown, nothing removed


def _older_rows(one_worker, tmp_path: Path, version: int) -> Path:
    """A copy of the one-worker campaign as an older quadsitl wrote it: without the columns later
    versions added, one batch still to fly, the manifest's ``rows`` as that version said it."""
    out = tmp_path / f"v{version}"
    shutil.copytree(one_worker["out"], out)
    (out / "batches" / "batch-00004.parquet").unlink()
    added = [f"{ch}_{m}" for ch in ("north", "east") for m in ("settling_time", "overshoot_pct", "iae", "max_error")]
    if version == 1:
        added += ["guard_tripped", "guard_reason", "guard_at_s"]
    for path in (out / "batches").glob("*.parquet"):
        pq.write_table(pq.read_table(path).drop_columns(added), path)
    manifest = json.loads((out / "campaign.json").read_text())
    if version == 1:
        manifest.pop("rows", None)  # as the oldest version wrote it: the columns say
    else:
        manifest["rows"] = version
    (out / "campaign.json").write_text(json.dumps(manifest))
    return out


def test_an_older_versions_directory_resumes_migrated_and_an_unknown_version_is_refused(one_worker, tmp_path):
    """Rows of version 1 (before the guard flew in campaigns: no guard columns) or 2 (before
    position scenarios: no north and east columns) resume with what later versions added filled as
    the engine flew then ("no trip", nothing judged), never two schemas in one table; a version
    this code does not know is refused in one line that says what to do."""
    out = _older_rows(one_worker, tmp_path, 1)
    resumed = _gcs(str(one_worker["path"]), "--out", str(out), "--workers", "1", "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert "5 batches of rows version 1 brought to version 3" in resumed.stderr
    schemas = {tuple(pq.read_schema(p).names) for p in (out / "batches").glob("*.parquet")}
    assert len(schemas) == 1
    assert _table(out) == _table(one_worker["out"])  # the same rows: no flight tripped the guard
    # version 2, in process (the same resume, one migration fewer): the rows it brings up are version 3's
    two = _older_rows(one_worker, tmp_path, 2)
    said = prepare_directory(load_campaign(one_worker["path"]), two, resume=True)
    assert said is not None and "5 batches of rows version 2 brought to version 3" in said
    for path in (two / "batches").glob("*.parquet"):
        assert pq.read_table(path).to_pylist() == pq.read_table(one_worker["out"] / "batches" / path.name).to_pylist()
    manifest = json.loads((out / "campaign.json").read_text())
    manifest["rows"] = 99
    (out / "campaign.json").write_text(json.dumps(manifest))
    refused = _gcs(str(one_worker["path"]), "--out", str(out), "--resume")
    assert refused.returncode == 2 and "rows are version 99" in refused.stderr and "another --out" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1


SLOW_LAW = """
import math

from fc.control.contract import altitude, climb_rate, gravity, mass, target_altitude

NAME = "slow"
GAINS = {}
MEMORY = 1


def tick(state, setpoint, rotor_speeds, gains, memory, dt, vehicle, out):
    spent = 0.0
    for i in range(WORK):  # about a nanosecond an iteration, compiled
        spent += math.sin(i * 1e-9)
    out[0] = mass(vehicle) * (gravity(vehicle) + 4.0 * (target_altitude(setpoint) - altitude(state))
                              - 4.0 * climb_rate(state)) + 0.0 * spent
    out[1] = out[2] = out[3] = 0.0
"""


RAISING_LAW = """
from fc.control.contract import altitude, climb_rate, gravity, mass, target_altitude

NAME = "newcomer"
GAINS = {}
MEMORY = 1  # its clock


def tick(state, setpoint, rotor_speeds, gains, memory, dt, vehicle, out):
    memory[0] += dt
    out[0] = mass(vehicle) * (gravity(vehicle) + 4.0 * (target_altitude(setpoint) - altitude(state))
                              - 4.0 * climb_rate(state))
    out[1] = out[2] = out[3] = 0.0
    if memory[0] > 1.0:
        raise ValueError("newcomer law gave up")
"""


def test_a_law_that_raises_after_1_s_is_a_guard_trip_and_the_campaign_completes(tmp_path):
    """Issue 24's report: a law that raised after its first second ended a 12-flight campaign
    (a worker's traceback, then exit 2). Now the raise hands each flight to the trusted law on that
    tick, as a NaN does, and flights.parquet says so."""
    (tmp_path / "newcomer.py").write_text(RAISING_LAW)
    path = _write(tmp_path, samples=2, **{'controllers = ["proposed", "nonlinear3"]': 'controllers = ["newcomer.py"]'})
    run = _gcs(str(path), "--out", str(tmp_path / "out"), "--workers", "1")
    assert run.returncode == 0, run.stderr
    assert "Traceback" not in run.stderr and "Warning" not in run.stderr, run.stderr
    flights = pq.read_table(tmp_path / "out" / "flights.parquet").to_pydict()
    assert len(flights["flight"]) == 6 and all(flights["guard_tripped"])
    assert all(reason.startswith("raised") for reason in flights["guard_reason"])
    assert all(1.0 < at <= 1.0 + 2.0 / 4000 for at in flights["guard_at_s"])  # on the tick that raised
    assert not any(flights["diverged"])  # the trusted law flew on


HANGING_LAW = """
from fc.control.contract import altitude, climb_rate, gravity, mass, target_altitude

NAME = "stuck"
GAINS = {}
MEMORY = 2  # its clock, and what its endless loop counts


def tick(state, setpoint, rotor_speeds, gains, memory, dt, vehicle, out):
    memory[0] += dt
    out[0] = mass(vehicle) * (gravity(vehicle) + 4.0 * (target_altitude(setpoint) - altitude(state))
                              - 4.0 * climb_rate(state))
    out[1] = out[2] = out[3] = 0.0
    while memory[0] > 1.0:  # its second second never comes
        memory[1] += 1.0
"""


def test_a_tick_that_never_returns_ends_its_batch_and_the_rest_completes(tmp_path):
    """Issue 24: a law whose tick loops forever after 1 s, beside the proposed law. Its batch is
    stopped at the deadline with one line naming the law, the scenario and the flight; the proposed
    law's batch is written; --resume flies only what is missing (and stops it again)."""
    (tmp_path / "stuck.py").write_text(HANGING_LAW)
    path = _write(
        tmp_path,
        samples=2,
        **{
            'controllers = ["proposed", "nonlinear3"]': 'controllers = ["proposed", "stuck.py"]',
            "0.0, 0.1, 0.3": "0.0",
        },
    )
    out = tmp_path / "out"
    args = (str(path), "--out", str(out), "--workers", "1", "--batch-timeout", "5")
    run = _gcs(*args)
    assert run.returncode == 2, run.stderr
    assert "Traceback" not in run.stderr, run.stderr
    said = [line for line in run.stderr.splitlines() if "still in the air" in line]
    assert len(said) == 1, run.stderr
    assert "batch 1 (short-roll, stuck): flight 2 (sample 0, level 0)" in said[0], said
    assert "after 5 s" in said[0] and "--resume" in said[0]
    assert "1 of 2 batches did not end (batch 1)" in run.stderr.splitlines()[-1], run.stderr
    assert sorted(p.name for p in (out / "batches").iterdir()) == ["batch-00000.parquet"]
    assert not (out / "flights.parquet").exists()  # no table of half a campaign
    again = _gcs(*args, "--resume")
    assert again.returncode == 2 and "1 of 2 batches did not end (batch 1)" in again.stderr, again.stderr
    assert "gcs campaign: 0/2 batches" not in again.stderr  # the written batch was not flown again


def test_a_batch_that_fails_in_a_worker_is_one_line_and_its_traceback_goes_to_a_log(tmp_path, monkeypatch):
    """What a worker sends home when a batch raises (a missing file, a bug): one line that names
    the batch, the law, the error and the log, as the local errors are said; the traceback in the log."""
    from groundstation.campaign import runner
    from groundstation.campaign.spec import CampaignError, load_campaign

    campaign = load_campaign(_write(tmp_path, samples=2))
    batch = runner.batches(campaign)[1]

    def broken(campaign, batch):
        raise FileNotFoundError(2, "No such file or directory", "short-roll.toml")

    monkeypatch.setattr(runner, "run_batch", broken)
    failure = runner.run_batch_reported(campaign, batch)
    assert isinstance(failure, runner.BatchFailure)
    error = runner._failed(campaign, tmp_path, batch, failure)
    assert isinstance(error, CampaignError) and "\n" not in str(error)
    assert str(error).startswith("batch 1 (short-roll, proposed): FileNotFoundError:")
    assert str(tmp_path / "errors.log") in str(error) and "--resume" in str(error)
    log = (tmp_path / "errors.log").read_text()
    assert "Traceback" in log and "No such file or directory" in log


@pytest.mark.parametrize(("work", "refused"), [(30_000_000, True), (10, False)])
def test_a_law_whose_tick_cannot_meet_grd_budget_ms_is_refused_before_anything_flies(tmp_path, work, refused):
    (tmp_path / "slow.py").write_text(f"WORK = {work}\n" + SLOW_LAW)
    path = _write(tmp_path, samples=1, **{'controllers = ["proposed", "nonlinear3"]': 'controllers = ["slow.py"]'})
    run = _gcs(str(path), "--out", str(tmp_path / "out"), "--workers", "1")
    if refused:
        assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1, run.stderr
        assert "more than fc's GRD_BUDGET_MS (2 ms)" in run.stderr and " h on one core" in run.stderr
        assert not (tmp_path / "out" / "batches").exists()  # nothing flew
    else:
        assert run.returncode == 0, run.stderr
        assert "slow: tick " in run.stderr and "us at hover" in run.stderr  # the expected time, said first


def test_a_directory_with_another_campaigns_results_is_refused(one_worker, tmp_path):
    other = _write(tmp_path, samples=3)
    run = _gcs(str(other), "--out", str(one_worker["out"]), "--resume")
    assert run.returncode == 2 and "holds the results of another campaign" in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        ({"seed = 11": "seed = 11\nsamples_per_level = 3"}, "samples_per_level: unknown key"),
        ({"mass = 1.0": "mass = 4.0"}, "uncertainty.mass: impossible distribution: level 0.3 x half-width 4 = 1.2"),
        ({"short-roll.toml": "no-such.toml"}, "no such scenario file"),
        ({'"nonlinear3"': '"nonlinear9"'}, "unknown controller 'nonlinear9'"),
        ({"rate_hz = 4000": "rate_hz = 500"}, "rate_hz: proposed: ATT_K2 = 4 at 500 Hz breaks the sampled-data bound"),
        ({'turbulence = "dryden"': 'turbulence = "karman"'}, "wind.turbulence: 'karman' is not one of"),
        ({"rate_hz = 4000": 'rate_hz = 4000\nprofile = "windy"'}, "profile: 'windy': choose one of ideal, realistic"),
        ({"rate_hz = 4000": 'rate_hz = 4000\ngain_set = "fast"'}, "gain_set: 'fast': choose one of paper, realtime"),
        ({"rate_hz = 4000": "rate_hz = 4000\nprofile_timing = true"}, "profile_timing: the ideal profile has no lag"),
        ({"rate_hz = 4000": 'rate_hz = 4000\nprofile_timing = "yes"'}, "profile_timing: expected true or false"),
        ({"rate_hz = 4000": 'rate_hz = 4000\nestimator = "ekf"'}, "estimator: the ideal profile flies on the truth"),
        (
            {"rate_hz = 4000": 'rate_hz = 250\ngain_set = "realtime"\nprofile = "realistic"\nestimator = "ukf"'},
            "estimator: 'ukf': choose one of mahony, ekf",
        ),
    ],
)
def test_a_bad_campaign_file_is_a_one_line_error_naming_the_file_and_key(tmp_path, change, expected):
    path = _write(tmp_path, **change)
    start = time.monotonic()
    run = _gcs(str(path), "--out", str(tmp_path / "out"))
    assert run.returncode == 2
    assert expected in run.stderr and str(path) in run.stderr and "Traceback" not in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out" / "batches").exists()  # before any flight
    assert time.monotonic() - start < 60


def test_fcs_gain_set_and_its_profiles_timing_are_what_the_flights_fly(tmp_path):
    """gain_set = "realtime" flies fc's gains (the paper's k2 = 4 cannot fly at 250 Hz; fc's 0.2
    can), profile_timing puts the realistic profile's 20 ms of motor lag and its frame of latency
    under every draw, and a campaign that sets neither keeps its fingerprint."""
    from groundstation.campaign.draws import draw
    from groundstation.campaign.spec import CampaignError, load_campaign

    plain = load_campaign(_write(tmp_path))
    explicit = load_campaign(_write(tmp_path, **{"rate_hz = 4000": 'rate_hz = 4000\ngain_set = "paper"'}))
    assert plain.fingerprint() == explicit.fingerprint()
    with pytest.raises(CampaignError, match="ATT_K2 = 4 at 250 Hz"):
        load_campaign(_write(tmp_path, **{"rate_hz = 4000": "rate_hz = 250"}))
    fc_like = 'rate_hz = 250\ngain_set = "realtime"\nprofile = "realistic"\nprofile_timing = true'
    c = load_campaign(_write(tmp_path, **{"rate_hz = 4000": fc_like}))
    assert c.gains("proposed") == {"k2": 0.2} and c.fingerprint() != plain.fingerprint()
    level0 = draw(c, c.flight(0))
    assert level0.vehicle.motor_tau == pytest.approx(0.02) and level0.delay_s == pytest.approx(0.004)
    top = [draw(c, c.flight(i)) for i in range(c.flight_count) if c.flight(i).level == max(c.levels)]
    assert all(t.delay_s >= 0.004 and t.vehicle.motor_tau >= 0.02 for t in top)
    assert max(t.vehicle.motor_tau for t in top) > 0.021  # the draws add to the profile's


def test_a_campaign_on_fcs_estimator_judges_within_a_band_its_sensors_allow(tmp_path):
    """On a sensing profile no band is tighter than 3x the estimator's steady error at hover,
    derived from the estimator alone (groundstation.campaign.bands): the EKF's, on the realistic
    profile, is under the roll step's 2 % (0.9 deg) but over the altitude's 2 cm; the
    complementary filter's is wider; the truth's is none. The estimator and its floor are in the
    fingerprint: a directory of one does not resume as the other."""
    from groundstation.campaign.bands import estimator_band_floor
    from groundstation.campaign.engine import channel_judging
    from groundstation.campaign.spec import load_campaign
    from groundstation.scenario import load_scenario

    ekf, mahony = estimator_band_floor("realistic", "ekf"), estimator_band_floor("realistic", "mahony")
    assert 0.0 < ekf["roll"] < 0.9 and ekf["altitude"] > 0.02
    assert mahony["attitude"] > ekf["attitude"] and mahony["altitude"] > ekf["altitude"]
    assert set(estimator_band_floor("ideal").values()) == {0.0}
    fc_like = 'rate_hz = 250\ngain_set = "realtime"\nprofile = "realistic"'
    c = load_campaign(_write(tmp_path, **{"rate_hz = 4000": fc_like}))
    other = load_campaign(_write(tmp_path, **{"rate_hz = 4000": fc_like + '\nestimator = "mahony"'}))
    assert c.estimator == "ekf" and c.band_floor == ekf and c.fingerprint() != other.fingerprint()
    scenario = load_scenario(ROOT / "scenarios" / "altitude-step-15s.toml")
    plain = channel_judging(scenario, 250.0)[1]
    floored = channel_judging(scenario, 250.0, band_floor=c.band_floor)[1]
    assert floored["altitude"].band == max(plain["altitude"].band, ekf["altitude"])
    assert floored["yaw"].band == max(plain["yaw"].band, ekf["yaw"])


def test_a_flight_flown_again_alone_gives_its_rows_numbers(one_worker, tmp_path):
    t = _table(one_worker["out"])
    failed = [i for i, ok in enumerate(t["success"]) if not ok]
    index = failed[0] if failed else len(t["flight"]) - 1
    run = _gcs(
        str(one_worker["path"]),
        "--flight",
        str(t["flight"][index]),
        "--json",
        "--plot",
        str(tmp_path / "f.png"),
        "--trace",
        str(tmp_path / "f.csv"),
    )
    doc = json.loads(run.stdout)
    assert doc["truth_mass"] == t["truth_mass"][index]
    assert doc["diverged_reason"] == t["diverged_reason"][index]
    for name in ("roll", "attitude"):
        for metric in ("settling_time", "iae", "max_error"):
            assert doc["channels"][name][metric] == t[f"{name}_{metric}"][index]
    assert (tmp_path / "f.png").stat().st_size > 10_000
    rows = (tmp_path / "f.csv").read_text().splitlines()
    assert rows[0].startswith("t,roll_deg") and len(rows) > 100


def test_clopper_pearson_matches_known_intervals():
    assert clopper_pearson(0, 6) == pytest.approx((0.0, 0.45925), abs=1e-5)
    assert clopper_pearson(6, 6) == pytest.approx((0.54074, 1.0), abs=1e-5)
    assert clopper_pearson(197, 200) == pytest.approx((0.95675, 0.99689), abs=1e-4)
