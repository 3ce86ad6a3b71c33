import math

import pytest

from fc.model.vehicle import VehicleParams, parameter_table


def test_defaults_are_table_1():
    v = VehicleParams()
    assert (v.m, v.Jx, v.Jy, v.Jz, v.Jr, v.l, v.kf, v.kM) == (0.65, 7.5e-3, 7.5e-3, 1.3e-3, 6e-5, 0.23, 3.13e-5, 7.5e-7)
    assert (v.krx, v.kry, v.krz, v.ktx, v.kty, v.ktz, v.g, v.rotor_max) == (0.1, 0.1, 0.15, 0.1, 0.1, 0.15, 9.81, 450)
    assert v.motor_tau == 0.0  # the paper assumes instant rotors


def test_hover_rotor_speed_is_about_225_7():
    assert math.isclose(VehicleParams().hover_rotor_speed, 225.7, abs_tol=0.05)


def test_every_parameter_has_a_unit_and_a_source():
    for row in parameter_table():
        assert row["unit"] and row["source"] and row["doc"]


def test_toml_file_overrides_jz(tmp_path):
    f = tmp_path / "v.toml"
    f.write_text("Jz = 1.3e-2\n")
    v = VehicleParams.from_toml(f)
    assert v.Jz == 1.3e-2 and v.Jx == 7.5e-3


def test_toml_vehicle_table_is_accepted(tmp_path):
    f = tmp_path / "v.toml"
    f.write_text("[vehicle]\nm = 1\n")
    assert VehicleParams.from_toml(f).m == 1.0


def test_shipped_jz_corrected_file_loads():
    assert VehicleParams.from_toml("vehicles/jz-corrected.toml").Jz == 1.3e-2


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("Jzz = 1\n", "unknown vehicle parameter(s) Jzz"),
        ("m = -1\n", "m = -1.0 is below its minimum"),
        ("m = 'heavy'\n", "m must be a finite number"),
        ("m = nan\n", "m must be a finite number"),
        ("m = \n", "not valid TOML"),
    ],
)
def test_bad_vehicle_files_name_the_file_and_the_key(tmp_path, text, expected):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ValueError) as err:
        VehicleParams.from_toml(f)
    assert str(f) in str(err.value) and expected in str(err.value)


def test_missing_vehicle_file_is_a_clear_error(tmp_path):
    with pytest.raises(ValueError, match="no such vehicle file"):
        VehicleParams.from_toml(tmp_path / "nope.toml")
