"""A battery (issue 18, item 4): the pack of ``fc.model.battery`` in the plant, its voltage,
current and charge in SYS_STATUS and BATTERY_STATUS, and the low-battery failsafe, in process
and end to end against a real fc at --speedup."""

import itertools
import math
import time

import pytest
from gcs_script import fc_process, free_udp_port
from pymavlink import mavutil

from fc.model.battery import (
    OCV_CURVE,
    Battery,
    BatteryParams,
    cell_ocv,
    current_for,
    electrical_power,
    hover_endurance_s,
)
from fc.model.vehicle import VehicleParams
from fc.process.modes import LAND
from sitl.inprocess import InProcessVehicle

mavlink = mavutil.mavlink
V = VehicleParams()
W_HOVER = math.sqrt(V.m * V.g / (4 * V.kf))


def test_the_current_solves_the_power_balance_and_the_voltage_sags_with_it():
    p = BatteryParams()
    power = electrical_power([W_HOVER] * 4, V.kM, p)
    assert power == pytest.approx(4 * V.kM * W_HOVER**3 / p.efficiency + p.avionics_w)
    ocv = 3 * cell_ocv(0.5)
    i = current_for(power, ocv, p)
    v = ocv - i * p.resistance_ohm
    assert v * i == pytest.approx(power, rel=1e-12)  # V I = P: the smaller root of R I^2 - OCV I + P
    assert 4.0 < i < 5.0 and v < ocv


def test_hover_endurance_is_the_usable_energy_of_the_discharge_curve_over_the_hover_power():
    p = BatteryParams()
    endurance = hover_endurance_s(V.m, V.g, V.kf, V.kM, p)
    # the usable 80 % of the charge times the mean open-circuit voltage over it (the curve is
    # piecewise linear: the trapezoid rule is exact), over the hover power; the IR loss is the rest
    energy_wh = 0.0
    for (s0, _), (s1, _) in itertools.pairwise(OCV_CURVE):
        lo, hi = max(s0, 0.2), s1
        if hi > lo:
            energy_wh += (cell_ocv(lo) + cell_ocv(hi)) / 2 * (hi - lo) * p.capacity_mah / 1000.0 * p.cells
    expected_s = energy_wh / electrical_power([W_HOVER] * 4, V.kM, p) * 3600.0
    assert endurance == pytest.approx(expected_s, rel=0.02)
    assert 22 * 60 < endurance < 26 * 60  # the docstring's "about 24 minutes"


def test_the_plant_reports_its_pack_and_fc_passes_it_on_in_sys_status_and_battery_status():
    v = InProcessVehicle(profile="ideal", altitude=2.0)
    try:
        v.run(0.1)
        v.autopilot.arm(v.t, force=True)
        v.run(10.0)
        pack = v.plant.battery
        assert pack.drawn_mah == pytest.approx(pack.current_a * 10.1 / 3.6, rel=0.05)  # hovering all along
        status = v.messages("SYS_STATUS")[-1]
        assert status.voltage_battery == pytest.approx(pack.voltage_v * 1000.0, abs=20)
        assert status.current_battery == pytest.approx(pack.current_a * 100.0, abs=5)
        assert status.battery_remaining == round(pack.soc * 100.0)
        assert status.onboard_control_sensors_health & mavlink.MAV_SYS_STATUS_SENSOR_BATTERY
        battery = v.messages("BATTERY_STATUS")[-1]
        assert battery.voltages[:3] == [pytest.approx(pack.voltage_v / 3 * 1000.0, abs=10)] * 3
        assert battery.voltages[3] == 65535  # three cells
        assert battery.current_consumed == pytest.approx(pack.drawn_mah, abs=1.5)  # sent at 1 Hz: up to 1 s old
    finally:
        v.close()


def test_a_low_voltage_held_for_batt_low_timer_lands_once():
    v = InProcessVehicle(profile="ideal", altitude=3.0)
    try:
        v.plant.battery = Battery(BatteryParams(capacity_mah=12.0))  # about 10 s of hover
        v.run(0.1)
        v.autopilot.arm(v.t, force=True)
        timer = v.autopilot.params["BATT_LOW_TIMER"]
        low_at = None
        while v.t < 60.0 and v.autopilot.mode != LAND:
            v.run(0.1)
            if low_at is None and v.plant.battery.voltage_v < v.autopilot.params["BATT_LOW_VOLT"]:
                low_at = v.t
        assert low_at is not None and v.autopilot.mode == LAND
        assert v.t - low_at == pytest.approx(timer, abs=0.3)  # held below for the timer, then LAND
        texts = v.statustexts()
        assert sum(t.startswith("battery low:") for t in texts) == 1
        assert "mode LAND: failsafe: battery low (BATT_FS_LOW_ACT)" in texts
    finally:
        v.close()


def test_end_to_end_at_speedup_the_low_battery_failsafe_lands_and_disarms():
    port = free_udp_port()
    with fc_process("--profile", "ideal", "--speedup", "4", "--battery-mah", "15", port=port) as (fc, _):
        conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190)
        try:
            texts, modes, volts = [], [], []
            state = "boot"
            end = time.monotonic() + 90
            last = 0.0
            while time.monotonic() < end and state != "disarmed":
                m = conn.recv_match(blocking=True, timeout=0.2)
                if time.monotonic() - last > 0.25:
                    last = time.monotonic()
                    conn.mav.heartbeat_send(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                    if state == "ready":
                        conn.mav.command_long_send(1, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
                    elif state == "armed":
                        conn.mav.command_long_send(1, 1, 22, 0, 0, 0, 0, 0, 0, 0, 3.0)
                if m is None:
                    continue
                kind = m.get_type()
                if kind == "STATUSTEXT":
                    texts.append(m.text)
                elif kind == "SYS_STATUS" and m.voltage_battery != 65535:
                    volts.append(m.voltage_battery / 1000.0)
                elif kind == "HEARTBEAT" and m.get_srcComponent() == 1:
                    armed = bool(m.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
                    modes.append(m.custom_mode)
                    if state == "boot" and m.system_status != mavlink.MAV_STATE_BOOT:
                        state = "ready"
                    elif state == "ready" and armed:
                        state = "armed"
                    elif state == "armed" and any(t.startswith("takeoff to") for t in texts):
                        state = "flying"
                    elif state == "flying" and not armed:
                        state = "disarmed"
        finally:
            conn.close()
    assert state == "disarmed", "\n".join(texts)
    assert any(t.startswith("battery low:") for t in texts)
    assert LAND in modes and any(t.startswith("disarmed: landed") for t in texts)
    assert volts[0] > 12.0 > 10.5 > min(volts)  # full at the start, below BATT_LOW_VOLT at the end
    assert "Traceback" not in fc.output
