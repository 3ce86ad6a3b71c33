"""The reproduction's tables, verdicts and files, on synthetic and on real (reduced) runs."""

import json

import pytest

from groundstation.paper.document import write_reproduction
from groundstation.paper.numbers import CASES, CHANNELS, CONTROLLERS, PAPER_CONTROLLERS, PAPER_NUMBERS, TABLES
from groundstation.paper.report import Results, table_markdown, verdicts
from groundstation.paper.reproduction import RunOutcome, RunSpec, run_all


def _fake(values):
    """Outcomes whose every metric comes from ``values(scenario, controller, channel, metric)``."""
    outcomes = []
    for table, (prefix, _metric, _) in TABLES.items():
        for case in CASES:
            for c in CONTROLLERS:
                channels = {
                    ch: {"settling_time": values(table, case, c, ch), "iae": values(table, case, c, ch)}
                    for ch in CHANNELS
                }
                result = {"diverged": False, "diverged_reason": None, "channels": channels}
                outcomes.append(RunOutcome(RunSpec("main", f"{prefix}-{case}", c), result))
    return Results(outcomes)


def test_tables_contain_every_case_and_controller_with_the_paper_beside_ours():
    results = _fake(lambda *_: 1.0)
    for table in TABLES:
        text = table_markdown(results, table)
        for case in CASES:
            for c in CONTROLLERS:
                assert f"| {case} | {c} |" in text
        for case in CASES:
            for c in PAPER_CONTROLLERS:
                for ch in CHANNELS:
                    printed = PAPER_NUMBERS.printed(table, case, c, ch)
                    assert printed is None or f"({printed})" in text


def test_paper_numbers_are_complete():
    for table in TABLES:
        for case in CASES:
            for c in PAPER_CONTROLLERS:
                assert c in PAPER_NUMBERS.data[table][f"case{case}"]
    assert PAPER_NUMBERS.cell("table2", 1, "proposed", "roll") == 1.77
    assert PAPER_NUMBERS.cell("table4", 1, "proposed", "roll") == 0.0  # printed "~0"
    assert PAPER_NUMBERS.printed("table4", 1, "proposed", "roll") == "~0"
    assert PAPER_NUMBERS.cell("table2", 1, "nonlinear3", "altitude") is None  # "Na"


def test_verdicts_follow_the_numbers_and_ignore_ties():
    def proposed_best(table, case, c, ch):
        return {"proposed": 1.0, "nonlinear3": 1.0 + 1e-9}.get(c, 2.0)  # a tie with the borrowed law

    claims = {c.split(" ")[1]: holds for c, holds, _ in verdicts(_fake(proposed_best))}
    assert claims["proposed"] is True  # best altitude and smallest IAE, ties with nonlinear3 ignored

    def nonlinear2_worst(table, case, c, ch):
        return {"nonlinear2": 9.0, "nonlinear3": 0.1}.get(c, 1.0)

    out = verdicts(_fake(nonlinear2_worst))
    assert out[3][1] is True and "12 of 12" in out[3][2]  # Nonlinear2 has the largest errors
    assert out[2][1] is False  # nonlinear3 beats proposed on IAE


@pytest.fixture(scope="module")
def small_reproduction(tmp_path_factory):
    specs = [RunSpec("main", "step-1", c, duration=4.0) for c in ("proposed", "nonlinear3")]
    specs += [RunSpec("corner", "pitch-flip", "nonlinear1", duration=4.0)]
    outcomes = run_all(specs, jobs=2, progress=lambda _: None)
    out = tmp_path_factory.mktemp("paper")
    data = write_reproduction(outcomes, out, 1.0, "test")
    return out, data, outcomes


def test_reproduction_runs_in_parallel_and_writes_report_figures_and_json(small_reproduction):
    out, data, outcomes = small_reproduction
    assert {o.spec.controller for o in outcomes} == {"proposed", "nonlinear3", "nonlinear1"}
    text = (out / "paper-reproduction.md").read_text()
    assert "| 1 | proposed | 1.97 (1.77)" in text and "not run" in text
    for name in ("fig3-rotor-speeds.png", "fig4-step-case1.png", "rate-study.png", "corner-pitch-flip.png"):
        assert (out / "paper-figures" / name).read_bytes()[:4] == b"\x89PNG"
    saved = json.loads((out / "paper-results.json").read_text())
    assert saved == json.loads(json.dumps(data))
    run = next(r for r in saved["runs"] if r["controller"] == "proposed")
    assert run["study"] == "main" and 1.9 < run["channels"]["roll"]["settling_time"] < 2.1
    assert saved["tables"]["table2"]["case1"]["proposed"]["roll"] == pytest.approx(1.97, abs=0.01)
