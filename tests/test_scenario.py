import math
from pathlib import Path

import numpy as np
import pytest

from fc.model.frames import quat_conjugate, quat_multiply
from groundstation.scenario import Channel, ScenarioError, load_scenario, parse_scenario

ROOT = Path(__file__).resolve().parents[1]


def _write(tmp_path, text):
    f = tmp_path / "s.toml"
    f.write_text(text)
    return f


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        (
            'duration = 5\n[roll]\nshape = "stepp"\nfinal = 1\n',
            "[roll] shape 'stepp' is not one of step, ramp, parabola, sine, points",
        ),
        ('duration = 5\n[rol]\nshape = "step"\nfinal = 1\n', "unknown key 'rol'"),
        ("duration = -1\n", "duration = -1 must be positive"),
        ("name = 'x'\n", "missing key 'duration'"),
        ('duration = 5\n[roll]\nshape = "ramp"\nfinal = 1\nrise = 0\n', "[roll] rise = 0 must be positive"),
        ('duration = 5\n[roll]\nshape = "ramp"\nfinal = 1\n', "[roll] shape 'ramp' needs 'rise'"),
        (
            'duration = 5\n[roll]\nshape = "step"\nfinal = 1\nrise = 2\n',
            "[roll] unknown key 'rise' for shape 'step'; expected final, start, initial",
        ),
        ('duration = 5\n[roll]\nshape = "step"\nfinal = "big"\n', "[roll] final must be a number"),
        ("duration = 5\n[roll]\nfinal = 1\n", "[roll] has no 'shape'"),
        ("duration = 5\nroll = 3\n", "'roll' must be a table"),
        (
            'duration = 5\n[yaw]\nshape = "points"\npoints = [[0, 0], [2, 1], [1, 2]]\n',
            "[yaw] points[2] time 1 comes before the previous point's 2",
        ),
        ('duration = 5\n[yaw]\nshape = "points"\npoints = [[0, 0, 1]]\n', "[yaw] points[0] must be a [t, value] pair"),
        ('duration = 5\n[yaw]\nshape = "points"\npoints = []\n', "[yaw] points must be a non-empty list"),
        ("duration = 5\ninitial_altitude = nan\n", "initial_altitude must be finite"),
        ("duration = 1e9\n", "at most 600 s"),
        ("duration = \n", "not valid TOML"),
    ],
)
def test_bad_scenarios_say_what_is_wrong_and_where(tmp_path, text, expected):
    f = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as err:
        load_scenario(f)
    assert str(err.value).startswith(f"{f}: ") and expected in str(err.value)


def test_missing_scenario_file_is_a_clear_error(tmp_path):
    with pytest.raises(ScenarioError, match="no such scenario file"):
        load_scenario(tmp_path / "nope.toml")


def test_design_md_example_parses_with_every_shape():
    s = load_scenario(ROOT / "tests" / "data" / "design-example.toml")
    assert {c.shape for c in s.channels.values()} == {"step", "ramp", "sine", "points"}
    assert s.duration == 10.0 and s.name == "roll-45-step"


@pytest.mark.parametrize(
    "channel",
    [
        Channel("roll", "ramp", {"final": 30.0, "rise": 4.0, "start": 1.0, "initial": -5.0}),
        Channel("roll", "parabola", {"final": 45.0, "rise": 15.0, "start": 0.0, "initial": 0.0}),
        Channel("roll", "sine", {"amplitude": 45.0, "frequency": 1.0, "offset": 2.0}),
        Channel("roll", "points", {"points": ((0.0, 0.0), (5.0, 30.0), (5.0, 40.0), (10.0, 30.0))}),
    ],
)
def test_analytic_derivatives_match_finite_differences(channel):
    t = np.linspace(0.013, 19.9, 4001)
    h = 1e-5
    _, d, dd = channel.evaluate(t)
    vp, dp, _ = channel.evaluate(t + h)
    vm, dm, _ = channel.evaluate(t - h)
    smooth = np.abs((vp - vm) / (2 * h) - d) < 1e-3 * (1 + np.abs(d))
    # away from the corners (start, end of rise, points) the derivatives are exact
    assert smooth.mean() > 0.995
    np.testing.assert_allclose(((dp - dm) / (2 * h))[smooth], dd[smooth], atol=1e-3 * (1 + np.abs(dd).max()))


def test_saturated_ramp_and_parabola_reach_final_after_rise_and_hold():
    for shape in ("ramp", "parabola"):
        c = Channel("roll", shape, {"final": 45.0, "rise": 15.0, "start": 0.0, "initial": 0.0})
        value, d, dd = c.evaluate(np.array([0.0, 7.5, 15.0, 20.0]))
        assert value[0] == 0.0 and value[2] == 45.0 and value[3] == 45.0 and d[3] == 0.0 and dd[3] == 0.0
        assert value[1] == (22.5 if shape == "ramp" else 11.25)


def test_points_repeat_a_time_to_jump_and_hold_after_the_last():
    c = Channel("yaw", "points", {"points": ((0.0, 0.0), (5.0, 30.0), (5.0, 40.0), (10.0, 60.0))})
    value, d, _ = c.evaluate(np.array([2.5, 4.999, 5.0, 7.5, 12.0]))
    np.testing.assert_allclose(value, [15.0, 29.994, 40.0, 50.0, 60.0])
    np.testing.assert_allclose(d, [6.0, 6.0, 4.0, 4.0, 0.0])


def test_absent_channels_hold_zero_and_altitude_is_relative_to_the_start():
    s = parse_scenario({"duration": 1.0, "initial_altitude": 2.0, "altitude": {"shape": "step", "final": 1.0}})
    refs = s.references(100.0)
    assert np.all(refs["roll"][0] == 0.0) and np.all(refs["yaw"][0] == 0.0)
    assert np.all(refs["altitude"][0] == 3.0)
    assert len(refs["altitude"][0]) == 100


def test_setpoint_body_rates_are_the_rates_of_the_reference_quaternion():
    s = parse_scenario(
        {
            "duration": 10.0,
            "roll": {"shape": "sine", "amplitude": 45.0, "frequency": 1.0},
            "pitch": {"shape": "parabola", "final": 30.0, "rise": 10.0},
            "yaw": {"shape": "sine", "amplitude": 30.0, "frequency": 1.0},
        }
    )
    rate = 10000.0
    sp = s.setpoints(rate)
    k = np.arange(1000, 90000, 7919)
    for i in k:
        dq = (sp[i + 1, 0:4] - sp[i - 1, 0:4]) * rate / 2
        omega = 2 * quat_multiply(quat_conjugate(sp[i, 0:4]), dq)[1:]
        np.testing.assert_allclose(omega, sp[i, 4:7], atol=1e-6)
        domega = (sp[i + 1, 4:7] - sp[i - 1, 4:7]) * rate / 2
        np.testing.assert_allclose(domega, sp[i, 7:10], atol=1e-5)


def test_shipped_scenarios_load():
    files = sorted((ROOT / "scenarios").glob("*.toml"))
    assert files
    for f in files:
        s = load_scenario(f)
        assert s.duration > 0 and math.isfinite(s.initial_altitude)
