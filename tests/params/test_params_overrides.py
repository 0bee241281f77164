"""``--set group.key=value`` overrides: parsing to the schema type, validation, error messages."""

import pytest
from params_helpers import assert_mentions, error_text

from ironbird.errors import InputError, InputErrors
from ironbird.params import load_params, parse_override


def test_override_is_parsed_to_float_and_applied():
    ps = load_params(overrides=["motor.resistance_ohm=0.4"])
    assert ps["motor.resistance_ohm"] == 0.4 and type(ps["motor.resistance_ohm"]) is float
    assert ps.overrides == ("motor.resistance_ohm=0.4",)
    assert ps.source == "reference"


def test_override_parses_int_bool_and_tolerates_spaces():
    assert parse_override("motor.pole_pairs=4") == ("motor.pole_pairs", 4)
    assert parse_override(" motor.pole_pairs = 4.0 ") == ("motor.pole_pairs", 4)
    assert parse_override("sensors.noise_enabled=true") == ("sensors.noise_enabled", True)
    assert parse_override("sensors.noise_enabled=False") == ("sensors.noise_enabled", False)
    assert parse_override("supply.voltage_v=28") == ("supply.voltage_v", 28.0)
    assert parse_override("screw.lead_m=4e-3") == ("screw.lead_m", 0.004)


def test_later_override_of_the_same_key_wins():
    ps = load_params(overrides=["motor.resistance_ohm=0.4", "motor.resistance_ohm=0.5"])
    assert ps["motor.resistance_ohm"] == 0.5


def test_override_with_unknown_key_suggests_the_closest_key():
    msg = error_text(parse_override, "motor.resistanse_ohm=0.4")
    assert_mentions(
        msg,
        "--set motor.resistanse_ohm=0.4",
        "motor.resistanse_ohm",
        "unknown parameter",
        "'0.4' ohm",
        "[0.0001, 100.0] ohm",
        "did you mean 'motor.resistance_ohm'?",
    )


def test_override_in_the_wrong_group_or_without_group_suggests_the_dotted_key():
    assert_mentions(error_text(parse_override, "controller.pole_pairs=3"), "did you mean 'motor.pole_pairs'?")
    assert_mentions(error_text(parse_override, "resistance_ohm=1"), "did you mean 'motor.resistance_ohm'?")


def test_override_with_a_bad_type_is_rejected():
    msg = error_text(parse_override, "motor.resistance_ohm=abc")
    assert_mentions(
        msg,
        "--set motor.resistance_ohm=abc",
        "motor.resistance_ohm",
        "must be a number",
        "'abc' ohm",
        "[0.0001, 100.0] ohm",
    )
    msg = error_text(parse_override, "motor.pole_pairs=3.5")
    assert_mentions(msg, "--set motor.pole_pairs=3.5", "must be an integer", "'3.5'", "integer in [1, 24]")
    msg = error_text(parse_override, "sensors.noise_enabled=yes")
    assert_mentions(msg, "sensors.noise_enabled", "must be true or false", "'yes'")
    msg = error_text(parse_override, "motor.resistance_ohm=")
    assert_mentions(msg, "motor.resistance_ohm", "must be a number", "''")


def test_override_out_of_range_is_rejected():
    msg = error_text(parse_override, "motor.resistance_ohm=1000")
    assert_mentions(
        msg,
        "--set motor.resistance_ohm=1000",
        "motor.resistance_ohm",
        "out of range",
        "1000.0 ohm",
        "[0.0001, 100.0] ohm",
    )


@pytest.mark.parametrize("text", ["motor.resistance_ohm=nan", "motor.resistance_ohm=inf"])
def test_override_nan_or_inf_is_rejected(text):
    assert_mentions(error_text(parse_override, text), f"--set {text}", "must be a finite number")


@pytest.mark.parametrize("text", ["motor.resistance_ohm", "=0.4", ""])
def test_malformed_override_without_equals_sign_or_key_is_rejected(text):
    msg = error_text(parse_override, text)
    assert_mentions(
        msg, f"--set {text}", "malformed override, expected GROUP.KEY=VALUE", "motor.resistance_ohm=0.4"
    )


def test_override_that_breaks_a_combination_names_the_override():
    msg = error_text(load_params, overrides=["controller.current_limit_a=25"])
    assert_mentions(
        msg,
        "--set controller.current_limit_a=25",
        "controller.current_limit_a",
        "motor.max_current_a = 20.0 A",
        "got 25.0 A",
    )


def test_override_can_restore_a_consistent_combination():
    ps = load_params(overrides=["motor.max_current_a=30", "controller.current_limit_a=25"])
    assert ps["controller.current_limit_a"] == 25.0


def test_all_bad_overrides_are_reported_together():
    with pytest.raises(InputErrors) as info:
        load_params(overrides=["motor.resistance_ohm=abc", "nope", "motor.pole_pairs=99"])
    assert [e.source for e in info.value.errors] == [
        "--set motor.resistance_ohm=abc",
        "--set nope",
        "--set motor.pole_pairs=99",
    ]


def test_file_errors_and_override_errors_are_reported_together(write_params):
    path = write_params({"motor.resistance_ohm": "-1.0"})
    with pytest.raises(InputErrors) as info:
        load_params(path, overrides=["screw.lead_m=1"])
    assert {e.source for e in info.value.errors} == {str(path), "--set screw.lead_m=1"}


def test_with_overrides_returns_a_new_set_and_keeps_the_original():
    ref = load_params()
    ps = ref.with_overrides(["motor.resistance_ohm=0.4"]).with_overrides(["motor.pole_pairs=4"])
    assert ref["motor.resistance_ohm"] == 1.0 and ref.overrides == ()
    assert ps["motor.resistance_ohm"] == 0.4 and ps["motor.pole_pairs"] == 4
    assert ps.overrides == ("motor.resistance_ohm=0.4", "motor.pole_pairs=4")
    assert ps.source == ref.source


def test_with_overrides_rejects_bad_input_with_an_input_error():
    with pytest.raises(InputError):
        load_params().with_overrides(["motor.resistance_ohm=-3"])
