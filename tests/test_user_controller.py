"""A user's own control law, one file outside the package, flown everywhere unchanged: in process,
in the batched engine, in a campaign on Dask workers that cannot see the file, in fc over MAVLink;
selected by path, by module:NAME and by an installed package's entry point; and every kind of bad
file refused in one line before anything flies."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from gcs_script import fc_process

ROOT = Path(__file__).resolve().parents[1]
CASCADE = ROOT / "examples" / "controllers" / "cascade.py"
SCENARIOS = ROOT / "scenarios"

# A law of the user's, not the paper's: a quaternion PD with the altitude law of a spring.
PD = '''
"""A quaternion PD law."""
from fc.control.contract import Gain, altitude, attitude, body_rates, climb_rate, gain_index, gravity
from fc.control.contract import inertia, mass, quat_product, target_altitude, target_attitude

NAME = "{name}"
GAINS = {{
    "kp": Gain(40.0, "1/s^2", 0.0, 1000.0, "attitude stiffness"),
    "kd": Gain(12.0, "1/s", 0.0, 1000.0, "attitude damping"),
}}
G = gain_index(GAINS)


def helper(a, b):
    return a * b


def tick(state, setpoint, rotor_speeds, gains, memory, dt, vehicle, out):
    qw, qx, qy, qz = attitude(state)
    dw, dx, dy, dz = target_attitude(setpoint)
    ew, ex, ey, ez = quat_product(qw, -qx, -qy, -qz, dw, dx, dy, dz)
    s = 1.0 if ew >= 0.0 else -1.0
    p, q, r = body_rates(state)
    jx, jy, jz = inertia(vehicle)
    out[1] = jx * (2.0 * gains[G.kp] * s * ex - helper(gains[G.kd], p))
    out[2] = jy * (2.0 * gains[G.kp] * s * ey - gains[G.kd] * q)
    out[3] = jz * (2.0 * gains[G.kp] * s * ez - gains[G.kd] * r)
    out[0] = mass(vehicle) * (gravity(vehicle) + 4.0 * (target_altitude(setpoint) - altitude(state))
                              - 4.0 * climb_rate(state))
'''


def gcs(*args: str, env: dict | None = None, timeout: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "groundstation.cli", *args], capture_output=True, text=True, timeout=timeout, env=env
    )


def _pd(tmp_path: Path, name: str = "my-pd") -> Path:
    path = tmp_path / "my_pd.py"
    path.write_text(PD.format(name=name))
    return path


def test_a_user_file_flies_the_same_in_process_batched_and_in_fc_over_mavlink(tmp_path):
    out = gcs("check-controller", str(_pd(tmp_path)), "--json")
    assert out.returncode == 0, out.stderr + out.stdout
    doc = json.loads(out.stdout)
    assert doc["controller"] == "my-pd" and doc["agree"]
    paths = doc["paths"]
    roll = [paths[p]["roll"]["settling_time"] for p in ("in_process", "batched", "fc_in_process", "fc_mavlink")]
    assert all(r is not None and 0.2 < r < 3.0 for r in roll), roll
    assert roll[0] == pytest.approx(roll[1], rel=1e-9)
    assert roll[2] == pytest.approx(roll[3], rel=0.01)


def test_check_controller_exits_1_when_the_paths_disagree(tmp_path, monkeypatch):
    from groundstation import check_controller as cc

    real = cc.fly_over_mavlink

    def skewed(spec, text, params=None):
        doc = real(spec, text, params)
        doc["channels"]["roll"]["iae"] *= 1.05  # what a wire that lost every twentieth setpoint would do
        return doc

    monkeypatch.setattr(cc, "fly_over_mavlink", skewed)
    result = cc.check_controller(str(_pd(tmp_path)))
    assert result.engine_ok and not result.wire_ok and not result.ok
    assert "DISAGREE" in cc.format_table(result)


def test_a_campaign_of_a_user_file_beside_the_paper_flies_on_workers_that_cannot_see_it(tmp_path):
    from fc.kernels.jit import cache_root
    from groundstation.campaign.runner import batch_path, batches, read_rows, run
    from groundstation.campaign.spec import load_campaign

    laws = tmp_path / "laws"
    laws.mkdir()
    shutil.copy(CASCADE, laws / "cascade.py")
    (tmp_path / "c.toml").write_text(
        f'name = "mine"\nscenarios = ["{SCENARIOS / "roll-45-step.toml"}"]\n'
        'controllers = ["proposed", "laws/cascade.py"]\nlevels = [0.0, 0.2]\nsamples = 3\nseed = 4\n'
        "rate_hz = 4000\n[uncertainty]\nmass = 1.0\ninertia = 1.0\n"
    )
    campaign = load_campaign(tmp_path / "c.toml")
    shutil.rmtree(laws)  # what the workers get is the law's text, inside the campaign:
    for copy in cache_root("laws").glob("quadsitl_law_cascade_*.py"):  # nor the copy imported here
        copy.unlink()
    run(campaign, tmp_path / "out", workers=2)
    rows = read_rows([batch_path(tmp_path / "out", b) for b in batches(campaign)]).to_pylist()
    mine = [r for r in rows if r["controller"] == "cascade"]
    assert len(mine) == 6 and len(rows) == 12
    assert all(r["success"] for r in mine), [r["diverged_reason"] for r in mine]
    # the nominal flight of the campaign is gcs sim's flight of the same file
    from groundstation.scenario import load_scenario
    from groundstation.sim import SimConfig, simulate

    nominal = next(r for r in mine if r["level"] == 0.0)
    sim = simulate(load_scenario(SCENARIOS / "roll-45-step.toml"), SimConfig(controller=str(CASCADE)))
    assert nominal["roll_settling_time"] == pytest.approx(sim.metrics["roll"]["settling_time"], rel=1e-9)
    assert nominal["roll_iae"] == pytest.approx(sim.metrics["roll"]["iae"], rel=1e-9)


def test_module_name_and_an_installed_entry_point_select_a_law(tmp_path):
    package = tmp_path / "mylaws"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "pd.py").write_text(PD.format(name="pkg-pd"))
    dist = tmp_path / "mylaws-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: mylaws\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[quadsitl.controllers]\nfancy-pd = mylaws.pd\n")
    env = {**os.environ, "PYTHONPATH": f"{tmp_path}:{ROOT}"}
    scenario = str(SCENARIOS / "roll-45-step.toml")
    by_module = gcs("sim", scenario, "--controller", "mylaws:pd", "--json", env=env)
    by_entry_point = gcs("sim", scenario, "--controller", "fancy-pd", "--gain", "kp=30", "--json", env=env)
    assert by_module.returncode == 0, by_module.stderr
    assert by_entry_point.returncode == 0, by_entry_point.stderr
    a, b = json.loads(by_module.stdout), json.loads(by_entry_point.stdout)
    assert a["controller"] == b["controller"] == "pkg-pd"
    # kp = 30 is a softer law than the default 40: the gain reached the tick
    assert b["channels"]["roll"]["settling_time"] > a["channels"]["roll"]["settling_time"]
    listed = gcs("sim", "--help", env=env)
    assert "fancy-pd" in listed.stdout


def test_a_user_laws_gains_are_fc_parameters_set_in_flight(tmp_path):
    from gcs_script import SYNC_S, ScriptedGcs, mavlink

    with fc_process("--lockstep", "--gcs-sync", str(SYNC_S), "--profile", "ideal", "--controller", str(CASCADE)) as (
        _,
        port,
    ):
        g = ScriptedGcs(port)

        def step(g, t):
            if t < 0.1:
                g.mav.param_request_list_send(1, 1)
            if 0.5 <= t < 0.52:
                g.mav.param_set_send(1, 1, b"U_RATE_P", 30.0, mavlink.MAV_PARAM_TYPE_REAL32)
                g.mav.param_set_send(1, 1, b"U_RATE_P", 9999.0, mavlink.MAV_PARAM_TYPE_REAL32)

        try:
            g.fly(2.0, step)
        finally:
            g.close()
    values = {m.param_id: m.param_value for _, m in g.log if m.get_type() == "PARAM_VALUE"}
    assert values["FC_CTRL"] == 8 and values["GRD_FALLBACK"] == 0  # after the eight built-ins
    assert {"U_ATT_P", "U_RATE_I", "U_VZ_I", "GRD_TILT_MAX", "GRD_BUDGET_MS", "GRD_REARM"} <= set(values)
    assert values["U_RATE_P"] == 30.0  # the second, out of its declared bounds [0, 400], was refused
    assert any("U_RATE_P refused" in s and "400" in s for s in g.statustexts), g.statustexts


BAD = {
    "missing": (None, "no such controller file"),
    "syntax": ("def tick(state, setpoint:\n", ":1: syntax error"),
    "import": ("import numpy\nimport no_such_module_here\n", ":2: does not import: ModuleNotFoundError"),
    "no tick": ("GAINS = {}\n", "no tick function; expected def tick(state, setpoint, rotor_speeds, gains,"),
    "arguments": ("def tick(state, setpoint, out):\n    out[0] = 1.0\n", ":1: tick takes 3 arguments; expected the 8"),
    "no default": (
        "from fc.control.contract import Gain\nGAINS = {'kp': Gain(unit='1/s')}\n"
        "def tick(state, setpoint, rotor_speeds, gains, memory, dt, vehicle, out):\n    out[:] = 1.0\n",
        "gain 'kp' has no default; expected Gain(default=",
    ),
    "returns": (
        "def tick(state, setpoint, rotor_speeds, gains, memory, dt, vehicle, out):\n    out[:] = 1.0\n    return out\n",
        ":1: tick returned ndarray; it must return nothing and write the wrench",
    ),
    "shape": (
        "def tick(state, setpoint, rotor_speeds, gains, memory, dt, vehicle, out):\n"
        "    out[0] = 1.0\n    out[4] = 0.0\n",
        ":3: tick indexes past an array",
    ),
    "unwritten": (
        "def tick(state, setpoint, rotor_speeds, gains, memory, dt, vehicle, out):\n    out[0] = 6.4\n",
        "tick left out[1, 2, 3] unwritten",
    ),
    "numba": (
        "import json\n\n\ndef tick(state, setpoint, rotor_speeds, gains, memory, dt, vehicle, out):\n"
        "    out[:] = 0.0\n    out[0] = 6.4 + len(json.dumps(dt))\n",
        ":6: numba cannot compile tick",
    ),
}


@pytest.mark.parametrize("kind", sorted(BAD))
def test_a_bad_law_file_is_one_line_naming_it_before_anything_flies(tmp_path, kind):
    text, message = BAD[kind]
    path = tmp_path / f"bad_{kind.replace(' ', '_')}.py"
    if text is not None:
        path.write_text(text)
    out = gcs("sim", str(SCENARIOS / "roll-45-step.toml"), "--controller", str(path))
    assert out.returncode == 2, out.stdout + out.stderr
    assert len(out.stderr.strip().splitlines()) == 1 and "Traceback" not in out.stderr, out.stderr
    assert str(path) in out.stderr and message in out.stderr, out.stderr
    assert out.stdout == ""


def test_a_tick_that_does_not_return_at_hover_is_refused_when_the_law_loads(tmp_path, monkeypatch):
    """Compiled, an endless tick could never be stopped; as plain Python, the smoke test stops it at
    PLAIN_TICK_LIMIT_S (10 s; half a second here) and refuses the law in one line naming the loop."""
    from fc.control import law_loader
    from fc.model.vehicle import VehicleParams

    monkeypatch.setattr(law_loader, "PLAIN_TICK_LIMIT_S", 0.5)
    path = tmp_path / "endless.py"
    path.write_text(
        "def tick(state, setpoint, rotor_speeds, gains, memory, dt, vehicle, out):\n    out[:] = 1.0\n"
        "    while out[0] > 0.0:\n        memory[0] += 1.0\n"
    )
    law = law_loader.load_law(str(path))
    started = time.monotonic()
    with pytest.raises(law_loader.LawError) as refused:
        law_loader.smoke_test(law, {}, VehicleParams(), 250.0)
    assert time.monotonic() - started < 5.0
    message = str(refused.value)
    assert "\n" not in message and message.startswith(f"{path}:3: tick did not return within 0.5 s at hover")
    assert "an endless loop" in message


def test_fc_refuses_to_start_with_a_law_it_cannot_fly(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def tick(state, setpoint, rotor_speeds, gains, memory, dt, vehicle, out):\n    out[0] = 6.4\n")
    done = subprocess.run(
        [sys.executable, "-m", "fc.cli", "--udp", "9", "--controller", str(bad)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 2
    assert "tick left out[1, 2, 3] unwritten" in done.stderr and "Traceback" not in done.stderr
    assert "controller" not in done.stdout  # it never said what it flies: it flies nothing


# One law, one compile, broken after 2 s in the way its FAULT gain says: 0 a NaN thrust, 1 a
# torque that tumbles it. The same text serves every test below, so numba compiles it once.
BREAKING = (
    PD.replace("    out[0] = mass(vehicle)", "    memory[0] += dt\n    out[0] = mass(vehicle)")
    .replace('"""A quaternion PD law."""', '"""A quaternion PD law, broken after 2 s."""\nimport math\nMEMORY = 1')
    .replace('    "kd": Gain(', '    "fault": Gain(0.0, "", 0.0, 1.0, "0: NaN thrust, 1: tumble"),\n    "kd": Gain(')
    .format(name="pd-breaking")
    + "\n    if memory[0] >= 2.0:\n        if gains[G.fault] < 0.5:\n            out[0] = math.nan\n"
    + "        else:\n            out[1] = 1.0\n"
)
FAULTS = {"nan": 0.0, "tumble": 1.0}


@pytest.mark.parametrize("kind", sorted(FAULTS))
def test_the_engines_guard_flies_as_fcs_guard_in_process(tmp_path, kind):
    """A campaign's guard (the batched engine, no time budget) trips when fc's GuardedController
    does, and the fallback's flight that follows is the same flight to 1e-9."""
    import math

    from fc.control.controllers import make_controller
    from fc.control.flight_controller import FlightController
    from fc.control.guard import Envelope, GuardedController
    from fc.model.signals import hover_state
    from fc.model.vehicle import VehicleParams
    from groundstation.campaign.engine import fallback_controller, fly
    from groundstation.metrics import flight_metrics
    from groundstation.scenario import load_scenario
    from sitl.lockstep import fly as fly_lockstep
    from sitl.plant import Plant

    law = tmp_path / "pd_breaking.py"
    law.write_text(BREAKING)
    s = load_scenario(SCENARIOS / "roll-45-step.toml")
    v, rate = VehicleParams(), 4000.0
    fault = {"fault": FAULTS[kind]}
    batch = fly(s, str(law), v, [v, v], rate, guard=Envelope(), gains=fault)
    guarded = GuardedController(
        make_controller(str(law), v, rate, **fault), fallback_controller(v, rate), Envelope(), math.inf, rate
    )
    record = fly_lockstep(
        Plant(v, rate, ground=False, state=hover_state(s.initial_altitude)),
        FlightController(guarded, v, rate),
        s.setpoints(rate),
    )
    refs = s.references(rate)
    metrics = flight_metrics(record.t, record.state, {n: refs[n][0] for n in refs}, record.setpoints)
    reason, at = batch.guard_trip(0)
    assert guarded.state.tripped and guarded.state.reason.startswith(reason.split(" (")[0])
    assert at == pytest.approx(guarded.state.at_s, abs=1e-9)
    assert (2.0 <= at <= 2.001) if kind == "nan" else (2.05 <= at <= 2.5)
    assert batch.guard_trip(1) == batch.guard_trip(0)
    assert batch.diverged_reason(0) is None and not record.diverged
    for channel in ("roll", "pitch", "yaw", "altitude"):
        for m in ("settling_time", "iae", "max_error"):
            ours, theirs = batch.channel(0, channel)[m], metrics[channel][m]
            assert (ours is None and theirs is None) or ours == pytest.approx(theirs, rel=1e-9, abs=1e-12)


def test_a_campaigns_rows_say_when_the_guard_rescued_a_users_law(tmp_path):
    from groundstation.campaign.runner import batches, run_batch
    from groundstation.campaign.spec import load_campaign

    (tmp_path / "pd_nan.py").write_text(BREAKING)  # FAULT 0, its default: a NaN thrust after 2 s
    (tmp_path / "c.toml").write_text(
        f'name = "rescue"\nscenarios = ["{SCENARIOS / "roll-45-step.toml"}"]\n'
        'controllers = ["proposed", "pd_nan.py"]\nlevels = [0.0]\nsamples = 2\nseed = 4\nrate_hz = 4000\n'
    )
    campaign = load_campaign(tmp_path / "c.toml")
    rows = [row for b in batches(campaign) for row in run_batch(campaign, b)]
    paper = [r for r in rows if r["controller"] == "proposed"]
    mine = [r for r in rows if r["controller"] == "pd-breaking"]
    assert all(not r["guard_tripped"] and r["guard_reason"] is None and r["success"] for r in paper)
    assert all(r["guard_tripped"] and r["guard_reason"] == "tick returned a non-finite wrench" for r in mine)
    assert all(r["guard_at_s"] == pytest.approx(2.0, abs=1e-3) for r in mine)
    assert all(not r["diverged"] and not r["success"] for r in mine)  # rescued: the fallback's flight, not a success


def test_mavproxy_changes_a_user_laws_gain_while_armed(tmp_path):
    """MAVProxy, typing its own `param set`, changes the cascade's U_RATE_P in fc while armed."""
    import select as select_
    import time

    from gcs_script import fc_process as fc_

    here = Path(__file__).resolve().parent
    with fc_("--profile", "ideal", "--controller", str(CASCADE)) as (_, port):
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(here), os.environ.get("PYTHONPATH", "")])}
        env["QUADSITL_PROBE_SET"] = "U_RATE_P 30"
        cmd = [sys.executable, "-m", "MAVProxy.mavproxy", f"--master=udpin:127.0.0.1:{port}", "--non-interactive"]
        cmd += [f"--state-basedir={tmp_path}", "--cmd=module load mavproxy_quadsitl_probe"]
        proc = subprocess.Popen(cmd, cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        lines: list[str] = []
        try:
            end = time.monotonic() + 120
            while time.monotonic() < end and not any("PROBE done" in line for line in lines):
                if select_.select([proc.stdout], [], [], 0.2)[0]:
                    line = proc.stdout.readline()
                    if not line:
                        break
                    lines.append(line.rstrip("\n"))
        finally:
            proc.kill()
            proc.wait(timeout=10)
            proc.stdout.close()
    probe = [line[line.index("PROBE ") + 6 :] for line in lines if "PROBE " in line]
    assert "set U_RATE_P 30 armed True" in probe, "\n".join(lines)
    assert not any(p.startswith("timeout") for p in probe), "\n".join(lines)


def test_the_law_cache_keeps_the_three_versions_of_a_file_used_last(tmp_path, monkeypatch):
    """Each edit of a law file is a new copy in the cache (numba's compiled ticks and engine loops
    of it beside it in jit/); the cache keeps the LAW_VERSIONS_KEPT versions used last of each file
    and forgets the rest, compiled files included."""
    from fc.control import law_loader

    monkeypatch.setattr(law_loader, "cache_root", lambda kind="aot": _own(tmp_path / kind))
    source = (Path(__file__).resolve().parents[1] / "examples" / "controllers" / "cascade.py").read_text()
    stem = "prune_me"
    versions = []
    for version in range(5):
        before = {p.stem for p in (tmp_path / "laws").glob(f"quadsitl_law_{stem}_*.py")}
        law_loader.law_from_text(source + f"\n# edit {version}\n", f"{stem}.py")
        (new,) = {p.stem for p in (tmp_path / "laws").glob(f"quadsitl_law_{stem}_*.py")} - before
        versions.append(new)
        compiled = _own(tmp_path / "jit" / "key" / "laws_x") / f"{new}.tick-14.py311.nbi"
        compiled.write_text("")  # what numba writes when the tick compiles
        stamp = time.time() - 100 + version  # each version used after the one before, all in the past
        os.utime(tmp_path / "laws" / f"{new}.py", (stamp, stamp))
    kept = {p.stem for p in (tmp_path / "laws").glob(f"quadsitl_law_{stem}_*.py")}
    assert kept == set(versions[-law_loader.LAW_VERSIONS_KEPT :])
    ticks = {p.name.split(".")[0] for p in (tmp_path / "jit").glob("*/*/*.nbi")}
    assert ticks == kept | {versions[-1]}  # the newest's tick was written after its pruning ran
    law_loader.law_from_text(source + "\n# edit 2\n", f"{stem}.py")  # used again: kept the longest
    law_loader.law_from_text(source + "\n# edit 5\n", f"{stem}.py")
    kept = {p.stem for p in (tmp_path / "laws").glob(f"quadsitl_law_{stem}_*.py")}
    assert versions[2] in kept and versions[3] not in kept


def _own(path):
    path.mkdir(parents=True, exist_ok=True)
    return path
