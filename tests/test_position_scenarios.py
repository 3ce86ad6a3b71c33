"""Scenarios that name a place (``north``, ``east``): flown by fc's position loop in ``gcs sim
--profile`` and in ``gcs fly`` against ``fc --lockstep``, with the same metrics; refused in one line
where no position loop flies them (the paper's loop, the batched engine, a campaign)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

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


def test_a_north_step_flies_as_the_position_loops_step_response(in_process):
    """docs/navigation.md's 10 m step (bench/position_step.py: overshoot 2.6 %, settling 5.9 s),
    here from a scenario file: the east and the altitude held, the heading kept, no tilt judged
    (the position loop makes it)."""
    channels = in_process["channels"]
    assert not in_process["diverged"]
    assert set(channels) == {"yaw", "altitude", "north", "east"}
    north = channels["north"]
    assert 4.0 < north["settling_time"] < 8.0, north
    assert 0.5 < north["overshoot_pct"] < 5.0, north
    assert north["max_error"] == pytest.approx(10.0, abs=0.05)  # the step itself, at its start
    assert channels["east"]["max_error"] < 0.05 and channels["altitude"]["max_error"] < 0.05
    assert channels["yaw"]["max_error"] < 0.5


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
    campaign = tmp_path / "campaign.toml"
    campaign.write_text('name = "holds"\nscenarios = ["north.toml"]\ncontrollers = ["proposed"]\nlevels = [0.0]\n'
                        "samples = 2\nseed = 1\nrate_hz = 4000\n")  # fmt: skip
    refused = gcs("campaign", str(campaign), "--out", str(tmp_path / "out"))
    assert refused.returncode == 2 and len(refused.stderr.strip().splitlines()) == 1, refused.stderr
    assert "scenarios[0]" in refused.stderr and "which a campaign's engine does not have yet" in refused.stderr
    assert not (tmp_path / "out" / "batches").exists()
