"""`gcs sim` as a user runs it: a real process, real files, real exit codes."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
ROLL = str(ROOT / "scenarios" / "roll-45-step.toml")
TIMEOUT = 120


def gcs(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "groundstation.cli", *args], capture_output=True, text=True, timeout=TIMEOUT, cwd=cwd
    )


def test_sim_prints_a_table_with_every_channel():
    out = gcs("sim", ROLL)
    assert out.returncode == 0, out.stderr
    for channel in ("roll (deg)", "pitch (deg)", "yaw (deg)", "altitude (m)"):
        assert channel in out.stdout
    assert "x real time" in out.stdout


def test_sim_json_has_the_design_md_names_and_real_numbers():
    out = gcs("sim", ROLL, "--json")
    assert out.returncode == 0, out.stderr
    data = json.loads(out.stdout)
    for key in (
        "controller",
        "scenario",
        "rate_hz",
        "plant_rate_hz",
        "duration_s",
        "wall_time_s",
        "real_time_factor",
        "diverged",
        "diverged_reason",
        "channels",
    ):
        assert key in data
    assert data["controller"] == "proposed" and data["scenario"] == "roll-45-step"
    assert data["rate_hz"] == 4000 and data["plant_rate_hz"] == 4000 and data["duration_s"] == 10.0
    assert data["diverged"] is False and data["diverged_reason"] is None
    assert data["real_time_factor"] > 1 and data["wall_time_s"] > 0
    roll = data["channels"]["roll"]
    assert set(roll) == {"settling_time", "overshoot_pct", "steady_state_error", "max_error", "iae", "mae"}
    assert 1.8 < roll["settling_time"] < 2.2 and math.isclose(roll["max_error"], 45.0, rel_tol=1e-6)
    assert data["vehicle"]["Jz"] == 1.3e-3


def test_sim_writes_a_trace_and_a_plot(tmp_path):
    trace, plot = tmp_path / "t.csv", tmp_path / "p.png"
    out = gcs("sim", ROLL, "--trace", str(trace), "--plot", str(plot), "--rate", "2000")
    assert out.returncode == 0, out.stderr
    table = np.genfromtxt(trace, delimiter=",", names=True)
    assert len(table) == 20000
    assert table["t"][1] == pytest.approx(1 / 2000)
    assert table["roll_deg"][-1] == pytest.approx(45.0, abs=0.01)
    assert table["roll_ref_deg"][0] == 45.0
    assert np.all(table["w1_rps"] <= 450.0)
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and plot.stat().st_size > 20000


def test_vehicle_file_changes_the_vehicle(tmp_path):
    out = gcs("sim", ROLL, "--json", "--vehicle", str(ROOT / "vehicles" / "jz-corrected.toml"), "--rate", "1000")
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["vehicle"]["Jz"] == 1.3e-2


def test_diverging_run_is_reported_not_raised():
    out = gcs("sim", ROLL, "--rate", "500", "--unchecked", "--saturation", "per-rotor", "--json")
    assert out.returncode == 1, out.stderr
    data = json.loads(out.stdout)
    assert data["diverged"] is True and " at t = " in data["diverged_reason"]
    assert data["gains_checked"] is False
    assert "Traceback" not in out.stderr


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (("sim", "nope.toml"), "no such scenario file"),
        (("sim", ROLL, "--rate", "1000"), "yaw axis"),
        (("sim", ROLL, "--rate", "4000", "--plant-rate", "6000"), "whole multiple"),
        (("sim", ROLL, "--gain", "k1=0.01"), "must exceed 1/8"),
        (("sim", ROLL, "--gain", "kx=1"), "unknown gain"),
        (("sim", ROLL, "--vehicle", "missing.toml"), "no such vehicle file"),
        (("sim", ROLL, "--trace", "/nonexistent/dir/t.csv"), "cannot write"),
    ],
)
def test_bad_input_is_one_clear_line_and_exit_2(args, expected):
    out = gcs(*args)
    assert out.returncode == 2
    assert expected in out.stderr and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize("bad", ["--rate=-5", "--rate=nan", "--gain=k2", "--controller=pid"])
def test_bad_options_are_refused_by_the_parser(bad):
    out = gcs("sim", ROLL, bad)
    assert out.returncode == 2 and "Traceback" not in out.stderr and "usage:" in out.stderr


def test_help_explains_the_sampled_data_bound():
    out = gcs("sim", "--help")
    assert out.returncode == 0 and "1538 Hz" in out.stdout and "--unchecked" in out.stdout


@pytest.mark.parametrize(("module", "expected"), [("fc.cli", "127.0.0.1:14550"), ("sitl.cli", "HIL_SENSOR")])
def test_process_commands_explain_themselves(module, expected):
    out = subprocess.run([sys.executable, "-m", module, "--help"], capture_output=True, text=True, timeout=TIMEOUT)
    assert out.returncode == 0 and expected in out.stdout
