"""Scenarios that name a place (``north``, ``east``): flown by fc's position loop in ``gcs sim
--profile``, in ``gcs fly`` against ``fc --lockstep`` and in the batched engine (a campaign), with
the same metrics; refused in one line where no position loop flies them (the paper's loop) or no
position is known (a campaign without GPS, or on the complementary filter)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from gcs_script import fc_process

ROOT = Path(__file__).resolve().parents[1]
NORTH_STEP = ROOT / "scenarios" / "north-10m-step.toml"


def gcs(*args: str, timeout: float = 180.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "groundstation.cli", *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT
    )


@pytest.fixture(scope="module")
def in_process():
    out = gcs("sim", str(NORTH_STEP), "--profile", "ideal", "--json")
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


def test_gcs_fly_against_fc_lockstep_gives_gcs_sims_position_metrics(in_process):
    with fc_process("--lockstep", "--profile", "ideal") as (_, port):
        out = gcs("fly", str(NORTH_STEP), "--connect", f"udpin:127.0.0.1:{port}", "--json")
    assert out.returncode == 0, out.stderr + out.stdout
    wire = json.loads(out.stdout)
    assert not wire["diverged"], wire["diverged_reason"]
    for metric in ("settling_time", "overshoot_pct", "iae"):
        a, b = in_process["channels"]["north"][metric], wire["channels"]["north"][metric]
        assert a == pytest.approx(b, rel=0.02), (metric, a, b)


def test_where_no_position_loop_flies_a_place_is_refused_in_one_line(tmp_path):
    paper = gcs("sim", str(NORTH_STEP))
    assert paper.returncode == 2 and "Traceback" not in paper.stderr
    assert len(paper.stderr.strip().splitlines()) == 1
    assert "flown by fc's position loop, which gcs sim without --profile" in paper.stderr
    assert "gcs sim --profile ideal" in paper.stderr

    both = tmp_path / "both.toml"
    both.write_text('duration = 5.0\n[roll]\nshape = "step"\nfinal = 10.0\n[east]\nshape = "step"\nfinal = 3.0\n')
    mixed = gcs("sim", str(both), "--profile", "ideal")
    assert mixed.returncode == 2 and len(mixed.stderr.strip().splitlines()) == 1, mixed.stderr
    assert "[roll] beside [north] or [east]" in mixed.stderr

    (tmp_path / "north.toml").write_text(NORTH_STEP.read_text())
    for extra, why in (
        ('profile = "realistic"\nestimator = "mahony"\n', "the mahony estimator has no horizontal position"),
        ('profile = "realistic-nogps"\n', "profile realistic-nogps has no GPS"),
    ):
        campaign = tmp_path / "campaign.toml"
        campaign.write_text('name = "holds"\nscenarios = ["north.toml"]\ncontrollers = ["proposed"]\nlevels = [0.0]\n'
                            f"samples = 2\nseed = 1\nrate_hz = 4000\n{extra}")  # fmt: skip
        refused = gcs("campaign", str(campaign), "--out", str(tmp_path / "out"))
        assert refused.returncode == 2 and len(refused.stderr.strip().splitlines()) == 1, refused.stderr
        assert "scenarios[0]" in refused.stderr and why in refused.stderr, refused.stderr
        assert not (tmp_path / "out" / "batches").exists()


def test_a_north_step_flies_as_the_position_loops_step_response_in_gcs_sim_and_in_a_campaign(in_process, tmp_path):
    """docs/navigation.md's 10 m step (bench/position_step.py: overshoot 4.6 %, settling 5.95 s),
    here from a scenario file: the east and the altitude held, the heading kept, no tilt judged (the
    position loop makes it). Then a campaign of it: the batched engine flies fc's position loop (one
    kernel, fc.navigation.position_control) over the law, as fc's GUIDED flies gcs fly's streamed
    position target, so its nominal flights in still air give gcs sim --profile ideal's metrics
    (fc's defaults: proposed, the realtime gains, 250 Hz over a 1 kHz plant); its rows judge north
    and east (the step must settle for success), and the summary and report give them."""
    channels = in_process["channels"]
    assert not in_process["diverged"]
    assert set(channels) == {"yaw", "altitude", "north", "east"}
    north = channels["north"]
    assert 4.0 < north["settling_time"] < 8.0, north
    assert 0.5 < north["overshoot_pct"] < 5.0, north
    assert north["max_error"] == pytest.approx(10.0, abs=0.05)  # the step itself, at its start
    assert channels["east"]["max_error"] < 0.05 and channels["altitude"]["max_error"] < 0.05
    assert channels["yaw"]["max_error"] < 0.5
    (tmp_path / "north.toml").write_text(NORTH_STEP.read_text())
    campaign = tmp_path / "campaign.toml"
    campaign.write_text('name = "steps"\nscenarios = ["north.toml"]\ncontrollers = ["proposed"]\nlevels = [0.0, 0.5]\n'
                        'samples = 3\nseed = 1\nrate_hz = 250\nplant_rate_hz = 1000\ngain_set = "realtime"\n'
                        "[wind]\nmean_mps = 10.0\ngust_mps = 6.0\n")  # fmt: skip
    out = tmp_path / "out"
    done = gcs("campaign", str(campaign), "--out", str(out), "--workers", "1", timeout=600)
    assert done.returncode == 0, done.stderr
    rows = pq.read_table(out / "flights.parquet").to_pylist()
    assert len(rows) == 6
    for row in rows:
        assert row["success"] == (row["north_settling_time"] is not None and not row["diverged"])
    calm = [r for r in rows if r["level"] == 0.0]
    windy = [r for r in rows if r["level"] == 0.5]
    for row in calm:  # the nominal vehicle in still air: gcs sim's step, east and the altitude untouched
        assert row["success"] and row["north_max_error"] == pytest.approx(10.0, abs=1e-3)
        for metric in ("settling_time", "overshoot_pct", "iae"):
            a, b = in_process["channels"]["north"][metric], row[f"north_{metric}"]
            assert a == pytest.approx(b, rel=0.02), (metric, a, b)
        assert row["east_max_error"] < 1e-3 and row["altitude_max_error"] < 0.01
    # 5 m/s of mean wind from any heading, its turbulence and gust push the vehicle off its line
    # (the drift before the step moves north's largest error off 10 m too): held within 1.5 m
    assert all(0.1 < r["east_max_error"] < 1.5 for r in windy), [r["east_max_error"] for r in windy]
    assert any(abs(r["north_max_error"] - 10.0) > 0.02 for r in windy)
    summary = json.loads((out / "summary.json").read_text())
    assert all(set(group["settling_time"]) == {"north"} for group in summary["groups"]), summary
    assert all(set(group["max_error"]) == {"north", "east"} for group in summary["groups"])  # east held
    assert "east, held: largest error" in (out / "robustness.md").read_text()
    # one flight again, alone: its row's north and east, and a picture of them
    windy_flight = windy[-1]["flight"]
    again = gcs("campaign", str(campaign), "--flight", str(windy_flight), "--json", "--plot", str(tmp_path / "f.png"))
    assert again.returncode == 0, again.stderr
    channels = json.loads(again.stdout)["channels"]
    for name in ("north", "east"):
        for metric, value in channels[name].items():
            assert value == windy[-1][f"{name}_{metric}"], (name, metric)
    assert (tmp_path / "f.png").stat().st_size > 10_000


@pytest.mark.parametrize("seed", [1, 3])
def test_on_a_noisy_profile_a_position_scenario_starts_from_the_hold_point_without_a_tilt_step(seed, tmp_path):
    # the scenario's places are about GUIDED's hold point; about where the noisy estimate happened
    # to be (10-20 cm off) its first target stepped, and the position loop tilted 6-7 deg for a
    # tenth of a second before the step the scenario gives at 1 s
    import numpy as np

    from fc.model.frames import quat_to_euler
    from groundstation.link.tlog import read_tlog

    tlog = tmp_path / "north.tlog"
    out = gcs("sim", str(NORTH_STEP), "--profile", "realistic", "--seed", str(seed), "--json", "--tlog", str(tlog))
    assert out.returncode == 0, out.stderr
    start = json.loads(out.stdout)["window_s"][0]
    tilts = [
        np.degrees(np.abs(quat_to_euler(np.array(m.q))[:2])).max()
        for _, m in read_tlog(str(tlog)).messages
        if m.get_type() == "ATTITUDE_TARGET" and start - 0.1 <= m.time_boot_ms * 1e-3 <= start + 0.9
    ]
    assert len(tilts) > 50 and max(tilts) < 3.0, max(tilts)
