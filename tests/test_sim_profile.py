"""``gcs sim --profile/--seed/--params`` flies what ``fc`` flies: the same scenario, flown by
``gcs fly`` against ``fc --lockstep`` and by ``gcs sim`` in process with the same profile, seed
and parameters, gives the same metrics (1 % with the ideal profile, 5 % with the realistic one)."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys

import pytest
from gcs_script import fc_process

# A roll step and an altitude step in one flight, so that both kinds of channel are judged. The
# climb is 20 m (flown at ALT_VEL_MAX, 3 m/s, then the law's own tail), so that the estimate
# crosses its 2 % settling band (40 cm) steeply: with the realistic profile's few centimetres of
# noise on the estimated altitude a 5 m climb's 10 cm band was crossed slowly enough for the
# noise to move its settling time by up to 8 % between two runs of the same path.
SCENARIO = """\
name = "roll-and-climb"
duration = 12.0
[roll]
shape = "step"
final = 20.0
start = 0.5
[altitude]
shape = "step"
final = 20.0
start = 1.0
"""
# Not fc's defaults: a softer roll gain and a stiffer altitude law, so a path that ignored the
# file would fly a visibly different flight.
PARAMS = "ATT_K1 3.0\nALT_K3 5.0\n"
COMMANDED = ("roll", "altitude")
METRICS = ("settling_time", "iae", "max_error")


def gcs(*args: str, timeout: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "groundstation.cli", *args], capture_output=True, text=True, timeout=timeout
    )


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("simfc")
    (d / "scenario.toml").write_text(SCENARIO)
    (d / "fc.params").write_text(PARAMS)
    return d


def _fly_over_the_wire(files, *fc_args: str, params: str | None = None) -> dict:
    """``gcs fly`` against ``fc --lockstep FC_ARGS`` (with a copy of ``params``: fc writes its file)."""
    copy = None
    if params is not None:
        copy = files / ("wire" + "".join(fc_args).replace("-", "_") + ".params")
        copy.write_text(params)
    with fc_process("--lockstep", *fc_args, params=None if copy is None else str(copy)) as (_, port):
        out = gcs("fly", str(files / "scenario.toml"), "--connect", f"udpin:127.0.0.1:{port}", "--json")
    assert out.returncode == 0, out.stderr + out.stdout
    return json.loads(out.stdout)


def _fly_in_process(files, *sim_args: str) -> dict:
    out = gcs("sim", str(files / "scenario.toml"), *sim_args, "--json")
    assert out.returncode == 0, out.stderr + out.stdout
    return json.loads(out.stdout)


def _assert_same_flight(local: dict, wire: dict, controller: str, tolerance: float) -> None:
    for flight in (wire, local):
        assert not flight["diverged"], flight["diverged_reason"]
        assert flight["controller"] == controller and flight["rate_hz"] == 250
    for channel in COMMANDED:
        for metric in METRICS:
            a, b = local["channels"][channel][metric], wire["channels"][channel][metric]
            assert a is not None and b is not None, (channel, metric)
            assert a == pytest.approx(b, rel=tolerance), (channel, metric, a, b)


@pytest.mark.parametrize(("profile", "tolerance"), [("ideal", 0.01), ("realistic", 0.05)])
def test_gcs_sim_with_a_profile_gives_the_metrics_of_gcs_fly_against_fc_lockstep(files, profile, tolerance):
    wire = _fly_over_the_wire(files, "--profile", profile, "--seed", "3", params=PARAMS)
    before = (files / "fc.params").read_bytes()
    local = _fly_in_process(files, "--profile", profile, "--seed", "3", "--params", str(files / "fc.params"))
    assert (files / "fc.params").read_bytes() == before  # read, never written
    assert local["path"] == "fc" and local["profile"] == profile and local["seed"] == 3
    _assert_same_flight(local, wire, "proposed", tolerance)


def test_the_parameter_file_is_what_flies(files):
    """ATT_K1 3 is a slower roll than fc's default 4: the file changes the flight, in process."""
    with_file = _fly_in_process(files, "--profile", "ideal", "--seed", "0", "--params", str(files / "fc.params"))
    without = _fly_in_process(files, "--profile", "ideal")
    slow, fast = with_file["channels"]["roll"]["settling_time"], without["channels"]["roll"]["settling_time"]
    assert slow > fast * 1.15
    # --gain names the controller's gain and sets the parameter, over the file's value (the
    # file's ALT_K3 stays, and moves the roll's settling by a millisecond through the coupling)
    again = gcs("sim", str(files / "scenario.toml"), "--params", str(files / "fc.params"), "--gain", "k1=4", "--json")
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout)["channels"]["roll"]["settling_time"] == pytest.approx(fast, rel=0.01)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (("--params", "no-such.params"), "no-such.params: no such parameter file"),
        (("--profile", "windy"), "unknown profile 'windy'"),
        (("--seed", "3"), "--seed goes with --profile or --params"),
        (("--profile", "ideal", "--plant-rate", "2000"), "--plant-rate does not go with --profile"),
        (("--profile", "ideal", "--gain", "q9=1"), "proposed has no gain 'q9'"),
        (("--profile", "ideal", "--rate", "7000"), "FC_RATE_HZ: 7000 is outside"),
    ],
)
def test_bad_fc_mode_input_is_one_line_before_anything_flies(files, extra, message):
    out = gcs("sim", str(files / "scenario.toml"), *extra)
    assert out.returncode == 2, out.stdout
    assert message in out.stderr and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and out.stdout == ""


def test_a_refused_retry_still_says_why():
    """fc says a refusal's reason at most once a second; an arming retry inside that second is
    refused with no new STATUSTEXT, and the ground station repeats the reason it was given."""
    from groundstation.link.client import arm_when_ready
    from groundstation.link.simulated_vehicle import SimulatedVehicle
    from sitl.inprocess import InProcessVehicle

    v = SimulatedVehicle(InProcessVehicle(profile="realistic", seed=1, gcs_socket=False))
    said: list[str] = []
    arm_when_ready(v, said.append)
    waits = [line for line in said if line.startswith("waiting:")]
    assert len(waits) >= 2, said  # the estimator is not valid at boot: at least one retry
    assert all("estimate not valid yet" in line for line in waits), waits
    assert not any("no reason given" in line for line in said), said
    assert said[-1] == "armed"


@pytest.mark.parametrize("law", ["indi", "proposed-robust", "cascade"])
def test_fc_flies_the_robust_laws_as_gcs_sim_does(files, law):
    """``fc --controller LAW`` over MAVLink with fc's default (realistic) profile: the roll step and
    the climb, flown by ``gcs fly`` against ``fc --lockstep``, give ``gcs sim --profile realistic``'s
    metrics for the same law and seed within the paper's laws' 5 %."""
    wire = _fly_over_the_wire(files, "--seed", "5", "--controller", law)
    local = _fly_in_process(files, "--controller", law, "--profile", "realistic", "--seed", "5")
    _assert_same_flight(local, wire, law, 0.05)


def test_a_sensing_flights_plot_draws_the_truth_beside_the_estimate_and_its_labels_do_not_pile_up(tmp_path):
    """fc sends the plant's truth as SIM_STATE on a sensing profile: the telemetry series has it,
    within centimetres and tenths of a degree of the estimate fc reports, and the plot draws it; the
    dozen events of the first seconds (plant connected, pre-arm, GPS aiding, mode, armed...) are
    grouped into labels that stand apart."""
    from pathlib import Path

    import numpy as np

    from groundstation.link.tlog import telemetry_series
    from groundstation.plots import LABEL_SPACING, event_labels, plot_telemetry
    from groundstation.scenario import load_scenario
    from groundstation.sim import FcSimConfig, simulate_fc

    root = Path(__file__).resolve().parents[1]

    result = simulate_fc(load_scenario(root / "scenarios" / "hover.toml"), FcSimConfig(profile="realistic", seed=2))
    s = telemetry_series(result.recording)
    assert len(s["t_truth"]) > 100
    late = s["t_truth"] > s["t_truth"][-1] - 5.0
    estimate = np.interp(s["t_truth"][late], s["t_position"], s["altitude"])
    assert np.max(np.abs(estimate - s["truth_altitude"][late])) < 0.1
    assert np.max(np.abs(s["truth_attitude"][late, :2])) < 1.0  # the truth level, as the estimate says
    span = float(s["t"][-1] - s["t"][0])
    labels = event_labels(s["events"], span)
    assert len(labels) < len(s["events"]) and any("more)" in text for _, text in labels)
    times = [t for t, _ in labels]
    assert all(b - a > LABEL_SPACING * span for a, b in itertools.pairwise(times))
    plot_telemetry(result.recording, str(tmp_path / "flight.png"))
    assert (tmp_path / "flight.png").stat().st_size > 20_000
