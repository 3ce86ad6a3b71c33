"""Every option fc accepts flies; what the links cannot serve is refused at start; the GCS socket
is on loopback unless the user says otherwise."""

import subprocess
import sys

import pytest
from gcs_script import ScriptedGcs, fc_process, free_udp_port, wall_paced

from fc.process.link import gcs_bind_address, is_loopback


def _fc(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "fc.cli", "--udp", str(free_udp_port()), *args],
        capture_output=True,
        text=True,
        timeout=60,
    )


@wall_paced
@pytest.mark.parametrize("rate", [100, 1000, 2000])
def test_every_accepted_control_rate_flies_in_real_time(rate):
    with fc_process("--rate", str(rate)) as (_proc, port):
        g = ScriptedGcs(port)
        g.wait_for("STATUSTEXT", timeout=30, condition=lambda m: "plant connected" in m.text)
        loop = g.wait_for("NAMED_VALUE_FLOAT", timeout=10, condition=lambda m: m.name == "LOOP_HZ" and m.value > 0)
        loop = g.wait_for("NAMED_VALUE_FLOAT", timeout=10, condition=lambda m: m.name == "LOOP_HZ")
        assert loop.value > 0.5 * rate  # the loop runs at its rate, and it hears the plant
        assert g.wait_for("ATTITUDE", timeout=5) is not None
        g.close()


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--rate", "2000", "--speedup", "2"], "4000 per wall second"),
        (["--speedup", "20"], "5000 per wall second"),
        (["--rate", "2500"], "outside [50, 2000]"),
        (["--listen", "192.0.2.1"], "cannot open the GCS link on 192.0.2.1"),
    ],
)
def test_what_the_loops_cannot_serve_is_refused_at_start_in_one_line(args, expected):
    out = _fc(*args)
    assert out.returncode == 2, out.stderr
    assert expected in out.stderr and "Traceback" not in out.stderr
    assert len(out.stderr.strip().splitlines()) == 1


def test_a_profile_whose_physics_rate_is_not_a_multiple_of_its_imu_rate_is_refused(tmp_path):
    from fc.process.profiles import PROFILE_DIR

    bad = tmp_path / "odd.toml"
    bad.write_text((PROFILE_DIR / "ideal.toml").read_text().replace("imu_rate_hz = 250.0", "imu_rate_hz = 300.0"))
    assert "imu_rate_hz = 300.0" in bad.read_text()
    out = _fc("--profile", str(bad))
    assert out.returncode == 2 and "whole multiple of imu_rate_hz" in out.stderr and "Traceback" not in out.stderr


def test_speedup_in_lockstep_is_not_limited_by_the_wall_clock():
    out = _fc("--lockstep", "--speedup", "20", "--duration", "1")
    assert out.returncode == 0, out.stderr


def test_the_gcs_socket_is_on_loopback_by_default():
    with fc_process("--lockstep", "--gcs-sync", "0.5") as (proc, port):
        g = ScriptedGcs(port)
        g.fly(0.5, lambda g, t: None)
        g.close()
    assert f"ground stations: 127.0.0.1:{port} (from 127.0.0.1:" in proc.output
    assert "listens on" not in proc.output


def test_listening_on_every_interface_is_said_at_start():
    with fc_process("--listen", "0.0.0.0", "--lockstep", "--gcs-sync", "0.5") as (proc, port):
        g = ScriptedGcs(port)
        g.fly(0.5, lambda g, t: None)
        g.close()
    assert "GCS link listens on 0.0.0.0: any host that reaches it can command the vehicle" in proc.output
    assert "(from 0.0.0.0:" in proc.output


def test_a_remote_ground_station_opens_every_interface_and_loopback_ones_do_not():
    assert gcs_bind_address(None, [("127.0.0.1", 14550), ("localhost", 14551)]) == ("127.0.0.1", None)
    bind, warning = gcs_bind_address(None, [("127.0.0.1", 14550), ("192.0.2.7", 14550)])
    assert bind == "0.0.0.0" and "192.0.2.7:14550" in warning
    assert gcs_bind_address("127.0.0.5", [("192.0.2.7", 14550)]) == ("127.0.0.5", None)
    assert is_loopback("::1") and is_loopback("localhost") and not is_loopback("192.0.2.7")
