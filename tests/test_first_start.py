"""The README's first flight on a first start: `fc --udp PORT`, and at once `gcs demo`, flies.

A copy of the source with no compiled kernels stands in for a fresh clone (the install is what
CI's own `pip install -e` does): fc spends its first ~20 s compiling, heartbeating BOOT at 1 Hz,
and gcs waits for it with one line saying why, instead of "no vehicle heard"."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

from gcs_script import free_udp_port

ROOT = Path(__file__).resolve().parents[1]


def test_fc_and_at_once_gcs_demo_fly_on_a_first_start(tmp_path):
    for name in ("fc", "sitl", "groundstation"):
        shutil.copytree(ROOT / name, tmp_path / name, ignore=shutil.ignore_patterns("__pycache__"))
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA_", "QUADSITL_"))}
    env["PYTHONPATH"] = str(tmp_path)
    port = free_udp_port()
    fc = subprocess.Popen(
        [sys.executable, "-m", "fc.cli", "--udp", str(port)],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )
    try:
        demo = subprocess.run(
            [sys.executable, "-m", "groundstation.cli", "demo", "--connect", f"udpin:127.0.0.1:{port}"],
            cwd=tmp_path,
            env=env,
            capture_output=True,
            text=True,
            timeout=600,
        )
    finally:
        fc.terminate()
        try:
            out, _ = fc.communicate(timeout=10)
        except subprocess.TimeoutExpired:
            os.killpg(fc.pid, 9)
            out, _ = fc.communicate()
    assert "compiling the kernels ahead of time" in out  # it was a first start
    assert demo.returncode == 0, demo.stdout + demo.stderr + out[-2000:]
    assert "vehicle starting: compiling its kernels" in demo.stderr
    assert "no vehicle heard" not in demo.stderr
    assert "landed and disarmed" in demo.stdout
