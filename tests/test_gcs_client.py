"""The `gcs` vehicle commands against a real fc process."""

import subprocess
import sys

import pytest
from gcs_script import fc_process, free_udp_port

TIMEOUT = 120


def gcs(*args):
    return subprocess.run(
        [sys.executable, "-m", "groundstation.cli", *args], capture_output=True, text=True, timeout=TIMEOUT
    )


def test_no_vehicle_is_a_clear_error():
    out = gcs("status", "--connect", f"udpin:127.0.0.1:{free_udp_port()}", "--timeout", "1")
    assert out.returncode == 1 and "no vehicle heard" in out.stderr and "Traceback" not in out.stderr


def test_demo_flies_a_first_flight_and_the_commands_report_the_vehicles_answers():
    with fc_process("--speedup", "2") as (proc, port):
        connect = ("--connect", f"udpin:127.0.0.1:{port}")
        status = gcs("status", *connect, "--json")
        assert status.returncode == 0, status.stderr
        assert '"mode": "ALT_HOLD"' in status.stdout and '"armed": false' in status.stdout
        refused = gcs("param", "set", "ATT_K2", "100", *connect)
        assert refused.returncode == 1 and "kept 0.2" in refused.stderr and "sampled-data bound" in refused.stderr
        bad_mode = gcs("mode", "CIRCLE", *connect)
        assert bad_mode.returncode == 1 and "unknown mode 'CIRCLE'" in bad_mode.stderr
        demo = gcs("demo", *connect, "--altitude", "1.5", "--hold", "3")
        if demo.returncode != 0:
            proc.terminate()
            log, _ = proc.communicate(timeout=10)
            raise AssertionError(f"{demo.stderr}{demo.stdout}\nfc said:\n{log}")
        assert "landed and disarmed" in demo.stdout
        flew = demo.stdout.strip().splitlines()[-1]  # "flew to 1.49 m and held roll 19.3 deg"
        altitude, roll = float(flew.split()[2]), float(flew.split()[-2])
        assert altitude == pytest.approx(1.5, abs=0.1) and roll == pytest.approx(20.0, abs=2.0)
