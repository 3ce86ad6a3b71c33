"""Editing a kernel recompiles every kernel that uses it (fc/kernels/jit.py keys numba's cache by the
hash of all kernel sources): no flight runs on stale compiled code."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAW = "v = -k3 * (h - sp[10]) - k4 * (dh - sp[11])"
STIFFER = "v = -2.0 * k3 * (h - sp[10]) - k4 * (dh - sp[11])"


def _sim(tree: Path) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "QUADSITL_"))}
    env["PYTHONPATH"] = str(tree)
    code = (
        "import fc, sys; assert fc.__file__.startswith(sys.argv[1]), fc.__file__;"
        " from groundstation.cli import main; main(sys.argv[2:])"
    )
    out = subprocess.run(
        [sys.executable, "-c", code, str(tree), "sim", str(tree / "scenarios" / "step-3.toml"), "--json"],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout)["channels"]["altitude"]


@pytest.fixture
def tree(tmp_path: Path) -> Path:
    for name in ("fc", "sitl", "groundstation", "scenarios"):
        shutil.copytree(ROOT / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


def test_editing_a_called_kernel_changes_the_flight_and_reverting_restores_it(tree: Path):
    # altitude_thrust (fc/control/altitude.py) is called from proposed_wrench (fc/control/controllers/proposed.py):
    # numba's own per-file cache would keep the old one compiled into the caller
    law = tree / "fc" / "control" / "altitude.py"
    source = law.read_text()
    assert source.count(LAW) == 1
    before = _sim(tree)
    law.write_text(source.replace(LAW, STIFFER))
    edited = _sim(tree)
    law.write_text(source)
    reverted = _sim(tree)
    assert edited["iae"] != pytest.approx(before["iae"], rel=1e-3)
    assert edited["settling_time"] != before["settling_time"]
    assert reverted == before
