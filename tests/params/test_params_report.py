"""Text output for `ironbird params show` and `ironbird params check FILE`."""

import pytest

from ironbird.errors import InputError
from ironbird.params import check_file, format_params, load_params


def test_format_params_lists_every_parameter_by_group_with_value_unit_and_meaning():
    ps = load_params()
    text = format_params(ps)
    assert text.startswith(f"parameter set: reference ({len(ps)} parameters)")
    for group in ps.to_nested():
        assert f"\n[{group}]\n" in text
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("resistance_ohm "))
    assert line.split()[:3] == ["resistance_ohm", "1.0", "ohm"]
    assert ps.meaning("motor.resistance_ohm") in line
    assert "sensors" in text and "false" in text


def test_format_params_marks_overridden_values():
    text = format_params(load_params(overrides=["motor.resistance_ohm=0.4"]))
    assert "overrides: motor.resistance_ohm=0.4" in text
    line = next(ln for ln in text.splitlines() if ln.strip().startswith("resistance_ohm "))
    assert "0.4 *" in line
    assert "* set by --set" in text


def test_check_file_reports_ok_with_the_parameter_count(tmp_path):
    path = tmp_path / "good.toml"
    path.write_text(load_params().to_toml())
    assert check_file(path) == f"OK: {path}: {len(load_params())} parameters valid"


def test_check_file_raises_the_errors_of_a_bad_file(write_params):
    path = write_params({"motor.resistance_ohm": "-1.0"})
    with pytest.raises(InputError, match=r"motor.resistance_ohm"):
        check_file(path)
