"""Loading parameter files: the reference set, and one test per class of bad input.

Each bad-input test writes an edited copy of the reference file into tmp_path and checks that the
message names the file, the full key, the offending value, the unit and the allowed range
(dimensionless keys, unit "1", print no unit).
"""

import re

import pytest
from params_helpers import assert_mentions, error_text

from ironbird.errors import InputError, InputErrors
from ironbird.params import REFERENCE_PATH, ParameterSet, load_params, load_schema


def test_reference_set_loads_with_every_schema_parameter():
    ps = load_params()
    assert isinstance(ps, ParameterSet)
    assert ps.source == "reference"
    assert ps.overrides == ()
    assert list(ps.values) == list(load_schema())
    assert ps["motor.pole_pairs"] == 3 and type(ps["motor.pole_pairs"]) is int
    assert ps["supply.voltage_v"] == 270.0 and type(ps["supply.voltage_v"]) is float
    assert ps["sensors.noise_enabled"] is False


def test_reference_set_loaded_by_path_equals_the_default_and_names_the_path():
    ps = load_params(REFERENCE_PATH)
    assert ps == load_params()
    assert ps.source == str(REFERENCE_PATH)


def test_an_int_is_accepted_for_a_float_key_and_stored_as_float(write_params):
    ps = load_params(write_params({"supply.voltage_v": "270"}))
    assert ps["supply.voltage_v"] == 270.0 and type(ps["supply.voltage_v"]) is float


def test_unknown_key_typo_is_rejected_with_in_group_suggestion(write_params):
    path = write_params({"motor.resistance_ohm": ("line", "resistanse_ohm = 1.0")})
    msg = error_text(load_params, path)
    assert_mentions(
        msg,
        str(path),
        "motor.resistanse_ohm",
        "unknown parameter",
        "1.0 ohm",
        "[0.0001, 100.0] ohm",
        "did you mean 'resistance_ohm'?",
    )


def test_key_in_the_wrong_group_is_rejected_with_the_right_group_key(write_params):
    path = write_params({}, add={"sensors": ["voltage_v = 28.0"]})
    msg = error_text(load_params, path)
    assert_mentions(
        msg, str(path), "sensors.voltage_v", "28.0 V", "[12.0, 1000.0] V", "did you mean 'supply.voltage_v'?"
    )


def test_misspelt_key_in_the_wrong_group_suggests_the_dotted_key_of_its_group(write_params):
    path = write_params({}, add={"controller": ["resistanse_ohm = 1.0"]})
    msg = error_text(load_params, path)
    assert_mentions(msg, str(path), "controller.resistanse_ohm", "did you mean 'motor.resistance_ohm'?")


def test_unknown_group_is_rejected_with_suggestion_and_the_list_of_groups(reference_text, tmp_path):
    path = tmp_path / "typo_group.toml"
    path.write_text(reference_text.replace("[brake]", "[brakes]"))
    msg = error_text(load_params, path)
    assert_mentions(
        msg,
        str(path),
        "unknown parameter group [brakes]",
        "did you mean 'brake'?",
        "allowed: supply, inverter, motor",
        "brake: missing table [brake]",
        "holding_torque_nm",
    )


def test_value_outside_any_group_is_rejected_with_its_dotted_home(write_params):
    path = write_params({}, prefix="resistance_ohm = 1.0\n")
    msg = error_text(load_params, path)
    assert_mentions(
        msg,
        str(path),
        "resistance_ohm",
        "outside any [group] table",
        "1.0 ohm",
        "[0.0001, 100.0] ohm",
        "did you mean 'motor.resistance_ohm'?",
    )


def test_group_given_as_a_value_instead_of_a_table_is_rejected(tmp_path, reference_text):
    path = tmp_path / "flat.toml"
    path.write_text("brake = 5.0\n" + re.sub(r"\[brake\]\n[^\[]*", "", reference_text))
    msg = error_text(load_params, path)
    assert_mentions(msg, str(path), "brake: must be a table [brake]", "got 5.0")


def test_missing_key_is_rejected_with_unit_and_range(write_params):
    path = write_params({"motor.resistance_ohm": None})
    msg = error_text(load_params, path)
    assert_mentions(msg, str(path), "motor.resistance_ohm", "missing parameter", "[0.0001, 100.0] ohm")


def test_string_where_a_float_is_expected_is_rejected(write_params):
    path = write_params({"motor.resistance_ohm": '"1.0"'})
    msg = error_text(load_params, path)
    assert_mentions(
        msg, str(path), "motor.resistance_ohm", "must be a number", "'1.0' ohm", "[0.0001, 100.0] ohm"
    )


def test_float_for_an_int_key_is_rejected_even_when_integral(write_params):
    path = write_params({"motor.pole_pairs": "3.0"})
    msg = error_text(load_params, path)
    assert_mentions(msg, str(path), "motor.pole_pairs", "must be an integer", "got 3.0", "integer in [1, 24]")


def test_bool_is_not_accepted_as_a_number(write_params):
    path = write_params({"screw.lead_m": "true"})
    msg = error_text(load_params, path)
    assert_mentions(msg, str(path), "screw.lead_m", "must be a number", "True m", "[0.0001, 0.1] m")


def test_number_for_a_bool_key_is_rejected(write_params):
    path = write_params({"sensors.noise_enabled": "1"})
    msg = error_text(load_params, path)
    assert_mentions(msg, str(path), "sensors.noise_enabled", "must be a boolean", "got 1", "true or false")


def test_value_above_the_range_is_rejected(write_params):
    path = write_params({"motor.resistance_ohm": "250.0"})
    msg = error_text(load_params, path)
    assert_mentions(
        msg, str(path), "motor.resistance_ohm", "out of range", "250.0 ohm", "[0.0001, 100.0] ohm"
    )


def test_value_below_the_range_is_rejected(write_params):
    path = write_params({"thermal.ambient_temperature_k": "100.0"})
    msg = error_text(load_params, path)
    assert_mentions(
        msg, str(path), "thermal.ambient_temperature_k", "out of range", "100.0 K", "[173.15, 423.15] K"
    )


def test_range_bounds_are_inclusive(write_params):
    ps = load_params(write_params({"motor.resistance_ohm": "100.0", "faults.tts_max_fraction": "0.9"}))
    assert ps["motor.resistance_ohm"] == 100.0 and ps["faults.tts_max_fraction"] == 0.9


@pytest.mark.parametrize("literal, shown", [("nan", "nan"), ("inf", "inf"), ("-inf", "-inf")])
def test_nan_and_infinite_values_are_rejected(write_params, literal, shown):
    path = write_params({"screw.lead_m": literal})
    msg = error_text(load_params, path)
    assert_mentions(
        msg, str(path), "screw.lead_m", "must be a finite number", f"got {shown} m", "[0.0001, 0.1] m"
    )


def test_toml_syntax_error_names_the_file_and_the_tomllib_message(tmp_path):
    path = tmp_path / "syntax.toml"
    path.write_text("[motor]\nresistance_ohm = = 1.0\n")
    msg = error_text(load_params, path)
    assert_mentions(msg, str(path), "TOML syntax error", "line 2")


def test_duplicate_key_is_a_syntax_error(write_params):
    path = write_params({}, add={"motor": ["pole_pairs = 4"]})
    msg = error_text(load_params, path)
    assert_mentions(msg, str(path), "TOML syntax error")


def test_missing_file_is_reported_with_its_path(tmp_path):
    path = tmp_path / "nowhere.toml"
    with pytest.raises(InputError) as info:
        load_params(path)
    assert_mentions(str(info.value), str(path), "no such parameter file")


def test_directory_instead_of_a_file_is_reported(tmp_path):
    msg = error_text(load_params, tmp_path)
    assert_mentions(msg, str(tmp_path), "is a directory")


def test_all_problems_of_a_file_are_reported_together(write_params):
    path = write_params(
        {
            "motor.resistance_ohm": "-1.0",
            "motor.pole_pairs": '"three"',
            "screw.lead_m": None,
            "controller.current_limit_a": "30.0",
        },
        add={"surface": ["inertia_kg_m = 1.5"]},
    )
    with pytest.raises(InputErrors) as info:
        load_params(path)
    errors = info.value.errors
    keys = {e.key for e in errors}
    assert {
        "motor.resistance_ohm",
        "motor.pole_pairs",
        "screw.lead_m",
        "controller.current_limit_a",
        "surface.inertia_kg_m",
    } <= keys
    assert all(e.source == str(path) for e in errors)
    msg = str(info.value)
    assert_mentions(msg, "-1.0 ohm", "'three'", "30.0 A", "did you mean 'inertia_kg_m2'?")
    assert len(msg.splitlines()) == len(errors)
