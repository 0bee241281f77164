"""The one field description and error collector: reading values, tables, messages."""

import math
import subprocess
import sys

import pytest

from ironbird.config.fields import BAD, REQUIRED, Errors, Field, read_table
from ironbird.config.toml import MAX_DEPTH, depth, parse_toml
from ironbird.errors import MAX_ECHO, MAX_LISTED, InputError, InputErrors


def read(field, raw):
    errors = Errors("f.toml")
    return field.read(errors, field.name, raw), errors.errors


def test_float_field_coerces_ints_and_rejects_bools_strings_nan_and_out_of_range():
    f = Field("gain", "float", "V/A", 0.0, 10.0, "a gain")
    assert read(f, 3) == (3.0, []) and type(read(f, 3)[0]) is float
    for raw, problem in (
        (True, "must be a number"),
        ("1", "must be a number"),
        (math.nan, "must be a finite number"),
        (math.inf, "must be a finite number"),
        (10**400, "number too large"),
        (10.5, "out of range"),
    ):
        value, errs = read(f, raw)
        assert value is BAD and len(errs) == 1 and problem in errs[0].problem
        assert errs[0].unit == "V/A" and errs[0].allowed == "[0.0, 10.0]" and errs[0].source == "f.toml"


def test_int_bool_choice_and_name_fields():
    n = Field("n", "int", min=1, max=24)
    assert read(n, 3) == (3, [])
    assert "not a float" in read(n, 3.0)[1][0].problem and n.allowed() == "integer in [1, 24]"
    assert "out of range" in read(n, 10**500)[1][0].problem
    b = Field("b", "bool")
    assert read(b, False) == (False, []) and "boolean" in read(b, 0)[1][0].problem
    c = Field("mode", "choice", choices=("hold_brake", "hold", "neutral"))
    assert c.allowed() == "hold_brake, hold or neutral"
    err = read(c, "hold_brakes")[1][0]
    assert "unknown choice" in err.problem and err.suggestion == "hold_brake"
    order = Field("order", "choice", choices=(1, 2))
    assert read(order, 2) == (2, []) and read(order, 2.0)[0] is BAD and read(order, True)[0] is BAD
    name = Field("name", "name")
    assert read(name, "a_1") == ("a_1", []) and "invalid name" in read(name, "1a")[1][0].problem


def test_open_bounds_in_allowed_text_contains_and_json_schema():
    f = Field("onset_s", "float", "s", 0.0, 0.3, "onset", hi_open=True)
    assert f.allowed() == "[0.0, 0.3)" and f.contains(0.0) and not f.contains(0.3)
    assert f.json_schema() == {
        "type": "number",
        "minimum": 0.0,
        "exclusiveMaximum": 0.3,
        "description": "onset [s]",
    }
    assert Field("x", "float", min=0.0, lo_open=True).allowed() == "> 0.0"


def test_read_table_reports_unknown_with_close_match_missing_and_fills_defaults():
    fields = {
        f.name: f
        for f in (
            Field("name", "name"),
            Field("level", "choice", choices=("full", "lean"), default="full"),
            Field("phase_deg", "float", "deg", -360.0, 360.0, default=None),
        )
    }
    errors = Errors("rig.toml")
    out = read_table(errors, "actuator[0]", {"levl": "full"}, fields)
    assert out == {"level": "full"}
    by_key = {e.key: e for e in errors.errors}
    assert by_key["actuator[0].levl"].suggestion == "level"
    assert "missing key" in by_key["actuator[0].name"].problem
    assert fields["name"].default is REQUIRED


def test_errors_raise_one_or_all_and_absorb_other_errors():
    errors = Errors("a.toml")
    errors.raise_if_any()
    errors.err("k", "bad")
    with pytest.raises(InputError):
        errors.raise_if_any()
    errors.absorb(InputErrors([InputError("b.toml", "x", "worse"), InputError("b.toml", "y", "worst")]))
    with pytest.raises(InputErrors) as info:
        errors.raise_if_any()
    assert [e.key for e in info.value.errors] == ["k", "x", "y"]


def test_echoed_values_and_keys_are_cut_and_long_lists_are_counted():
    err = InputError("f.toml", "k" * 5000, "bad", value="v" * 5000)
    text = str(err)
    assert len(text) < 3 * MAX_ECHO + 100 and "(5002 characters)" in text and "(5000 characters)" in text
    assert err.value == "v" * 5000 and err.key == "k" * 5000  # the attributes keep everything
    many = InputErrors([InputError("f.toml", f"k{i}", "bad") for i in range(MAX_LISTED + 25)])
    lines = str(many).splitlines()
    assert len(lines) == MAX_LISTED + 1 and "25 more errors" in lines[-1]
    assert len(many.errors) == MAX_LISTED + 25
    assert "integer of about 5000 digits" in str(InputError("f", "k", "bad", value=10**4999))


@pytest.mark.parametrize(
    "text, problem",
    [
        ("x = " + "9" * 5000, "integer too long"),
        ("x = " + "[" * 5000 + "]" * 5000, "nested too deeply"),
        ("x = " + "[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1), "nested too deeply"),
        ("x = [1,", "TOML syntax error"),
    ],
)
def test_hostile_toml_gives_one_input_error(text, problem):
    with pytest.raises(InputError) as info:
        parse_toml(text.encode(), "h.toml")
    assert problem in str(info.value) and str(info.value).startswith("h.toml: (syntax)")


def test_depth_counts_without_recursion():
    assert depth(1) == 0 and depth({"a": [1, {"b": []}]}) == 4
    deep = []
    for _ in range(100_000):
        deep = [deep]
    assert depth(deep) == MAX_DEPTH + 1


@pytest.mark.parametrize(
    "module",
    [
        "ironbird.campaign.spec",
        "ironbird.rt.rig",
        "ironbird.params",
        "ironbird.scenarios",
        "ironbird.config.fields",
    ],
)
def test_configuration_parsers_do_not_load_numba(module):
    code = f"import sys, {module}; print('numba' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
