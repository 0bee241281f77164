"""Every class of bad scenario input is reported with the file, the key, the value, the unit and the
allowed range (or choices), all problems of one file together."""

import math
import textwrap

import pytest

from ironbird.errors import InputError, InputErrors
from ironbird.scenarios import load_scenario, parse_scenario

HEAD = '[scenario]\nname = "bad"\nduration_s = 1.0\n'


def write(tmp_path, body, head=HEAD, name="bad.toml"):
    path = tmp_path / name
    path.write_text(head + textwrap.dedent(body))
    return path


def errors_of(tmp_path, body, head=HEAD) -> tuple[str, list[InputError]]:
    path = write(tmp_path, body, head)
    with pytest.raises(InputErrors) as info:
        load_scenario(path)
    for e in info.value.errors:
        assert isinstance(e, InputError)
        assert e.source == str(path) and str(e).startswith(f"{path}: ")
    return str(path), info.value.errors


def the(errors, key) -> InputError:
    found = [e for e in errors if e.key == key]
    assert len(found) == 1, [str(e) for e in errors]
    return found[0]


def test_unknown_input_is_reported_with_a_suggestion(tmp_path):
    _, errs = errors_of(
        tmp_path,
        """
        [inputs.posiiton_cmd_m]
        kind = "constant"
        value = 0.0
    """,
    )
    e = the(errs, "inputs.posiiton_cmd_m")
    assert e.suggestion == "position_cmd_m" and "unknown input" in str(e)
    assert "position_cmd_m" in e.allowed and "hinge_moment_nm" in e.allowed


def test_unknown_field_in_a_signal_is_reported_with_a_suggestion(tmp_path):
    _, errs = errors_of(
        tmp_path,
        """
        [inputs.position_cmd_m]
        kind = "step"
        time_s = 0.1
        final = 0.001
        end_tme_s = 0.5
    """,
    )
    e = the(errs, "inputs.position_cmd_m.end_tme_s")
    assert e.suggestion == "end_time_s"
    assert "time_s" in e.allowed and "final" in e.allowed
    assert "did you mean 'end_time_s'?" in str(e)


def test_unknown_kind_and_missing_kind_are_reported(tmp_path):
    _, errs = errors_of(
        tmp_path,
        """
        [inputs.position_cmd_m]
        kind = "stepp"
        [inputs.speed_cmd_rad_s]
        final = 1.0
    """,
    )
    e = the(errs, "inputs.position_cmd_m.kind")
    assert e.value == "stepp" and e.suggestion == "step" and "chirp" in e.allowed
    assert "missing field 'kind'" in str(the(errs, "inputs.speed_cmd_rad_s.kind"))


def test_missing_required_field_names_the_field_its_unit_and_range(tmp_path):
    _, errs = errors_of(
        tmp_path,
        """
        [inputs.hinge_moment_nm]
        kind = "step"
        time_s = 0.3
    """,
    )
    e = the(errs, "inputs.hinge_moment_nm.final")
    assert "missing required field" in str(e)
    assert e.unit == "N*m" and e.allowed == "[-1e+06, 1e+06]"
    assert "allowed: [-1e+06, 1e+06] N*m" in str(e)


def test_wrong_type_is_reported_with_value_unit_and_range(tmp_path):
    _, errs = errors_of(
        tmp_path,
        """
        [inputs.position_cmd_m]
        kind = "step"
        time_s = "0.1"
        final = true
    """,
    )
    e = the(errs, "inputs.position_cmd_m.time_s")
    assert "must be a number" in str(e) and "got '0.1' s" in str(e) and "allowed: [0, 1] s" in str(e)
    e = the(errs, "inputs.position_cmd_m.final")
    assert "must be a number" in str(e) and "got True m" in str(e) and "allowed: [-2, 2] m" in str(e)


@pytest.mark.parametrize("literal", ["nan", "inf", "-inf"])
def test_non_finite_values_are_rejected(tmp_path, literal):
    _, errs = errors_of(
        tmp_path,
        f"""
        [inputs.speed_cmd_rad_s]
        kind = "sine"
        amplitude = {literal}
        frequency_hz = 2.0
    """,
    )
    e = the(errs, "inputs.speed_cmd_rad_s.amplitude")
    assert "must be a finite number" in str(e) and e.unit == "rad/s"
    assert str(float(literal)) in str(e) and "allowed: [-10000, 10000] rad/s" in str(e)


def test_time_outside_the_duration_is_reported_with_the_allowed_window(tmp_path):
    _, errs = errors_of(
        tmp_path,
        """
        [inputs.position_cmd_m]
        kind = "step"
        time_s = 1.5
        final = 0.001
        [inputs.speed_cmd_rad_s]
        kind = "ramp"
        start_s = -0.1
        end_s = 0.5
        final = 1.0
    """,
    )
    e = the(errs, "inputs.position_cmd_m.time_s")
    assert "outside the scenario" in str(e) and "got 1.5 s" in str(e) and "allowed: [0, 1] s" in str(e)
    assert the(errs, "inputs.speed_cmd_rad_s.start_s").value == -0.1


def test_end_before_start_is_reported(tmp_path):
    _, errs = errors_of(
        tmp_path,
        """
        [inputs.speed_cmd_rad_s]
        kind = "step"
        time_s = 0.5
        end_time_s = 0.2
        final = 10.0
    """,
    )
    e = the(errs, "inputs.speed_cmd_rad_s.end_time_s")
    assert "must be after time_s" in str(e) and "got 0.2 s" in str(e) and "allowed: (0.5, 1] s" in str(e)


def test_non_increasing_table_times_name_the_element_and_the_previous_time(tmp_path):
    _, errs = errors_of(
        tmp_path,
        """
        [inputs.hinge_moment_nm]
        kind = "table"
        times_s = [0.0, 0.5, 0.5, 0.9]
        values = [0.0, 10.0, 20.0, 30.0]
    """,
    )
    e = the(errs, "inputs.hinge_moment_nm.times_s[2]")
    assert "strictly increasing" in str(e) and "got 0.5 s" in str(e) and "allowed: (0.5, 1] s" in str(e)


def test_table_values_must_match_the_times(tmp_path):
    _, errs = errors_of(
        tmp_path,
        """
        [inputs.hinge_moment_nm]
        kind = "table"
        times_s = [0.0, 0.5]
        values = [0.0, 10.0, 20.0]
    """,
    )
    e = the(errs, "inputs.hinge_moment_nm.values")
    assert "3 values for 2 times" in str(e)


def test_negative_duration_is_reported_in_seconds_with_the_allowed_range(tmp_path):
    _, errs = errors_of(tmp_path, "", head='[scenario]\nname = "bad"\nduration_s = -0.5\n')
    e = the(errs, "scenario.duration_s")
    assert "must be positive" in str(e) and "got -0.5 s" in str(e) and "allowed: (0.0, 86400.0] s" in str(e)


def test_missing_duration_and_missing_scenario_table_are_reported(tmp_path):
    _, errs = errors_of(tmp_path, "", head='[scenario]\nname = "bad"\n')
    assert "missing required key" in str(the(errs, "scenario.duration_s"))
    _, errs = errors_of(tmp_path, "[inputs]\nmode = 1\n", head="")
    assert "missing [scenario] table" in str(the(errs, "scenario"))


def test_out_of_range_generated_values_name_input_extreme_unit_and_range(tmp_path):
    path, errs = errors_of(
        tmp_path,
        """
        [[inputs.position_cmd_m]]
        kind = "step"
        time_s = 0.2
        final = 1.5
        [[inputs.position_cmd_m]]
        kind = "sine"
        amplitude = 1.0
        frequency_hz = 1.0
        [inputs.magnet_degradation]
        kind = "step"
        time_s = 0.5
        final = 0.97
    """,
    )
    e = the(errs, "inputs.position_cmd_m")
    # worst value: 1.5 + sin(2*pi*0.25) = 2.5 m at t = 0.25 s
    assert "out of range" in str(e) and e.unit == "m" and e.allowed == "[-2, 2]"
    assert e.value == pytest.approx(2.5, abs=1e-6) and "t = 0.25 s" in str(e)
    assert f"{path}: inputs.position_cmd_m: " in str(e) and "allowed: [-2, 2] m" in str(e)
    e = the(errs, "inputs.magnet_degradation")
    assert e.value == 0.97 and e.allowed == "[0, 0.95]" and "got 0.97" in str(e)


def test_bad_mode_string_is_reported_with_choices_and_suggestion(tmp_path):
    _, errs = errors_of(
        tmp_path,
        """
        [inputs.mode]
        kind = "constant"
        value = "positon"
        [inputs.rotor_condition]
        kind = "step"
        time_s = 0.5
        initial = "Blocked"
        final = 3
    """,
    )
    e = the(errs, "inputs.mode.value")
    assert e.value == "positon" and e.suggestion == "position"
    assert e.allowed == "position (0), speed (1), current (2)"
    assert the(errs, "inputs.rotor_condition.initial").suggestion == "blocked"
    assert "free (0), blocked (1), imposed (2)" in str(the(errs, "inputs.rotor_condition.final"))


def test_discrete_inputs_reject_oscillating_and_in_between_signals(tmp_path):
    _, errs = errors_of(
        tmp_path,
        """
        [inputs.mode]
        kind = "ramp"
        start_s = 0.0
        end_s = 1.0
        final = 2
        [inputs.rotor_condition]
        kind = "table"
        interpolation = "linear"
        times_s = [0.0, 1.0]
        values = ["free", "imposed"]
    """,
    )
    assert "cannot drive the discrete input" in str(the(errs, "inputs.mode.kind"))
    e = the(errs, "inputs.rotor_condition")
    assert "not one of the rotor_condition values" in str(e) and 0 < e.value < 2


def test_csv_missing_column_names_the_csv_file_and_suggests(tmp_path):
    (tmp_path / "load.csv").write_text("time_s,hinge_nm\n0,1\n1,2\n")
    _, errs = errors_of(
        tmp_path,
        """
        [inputs.hinge_moment_nm]
        kind = "csv"
        file = "load.csv"
        column = "hinge_mn"
        time_column = "tme_s"
    """,
    )
    e = the(errs, "inputs.hinge_moment_nm.column")
    assert str(tmp_path / "load.csv") in str(e) and e.value == "hinge_mn"
    assert e.suggestion == "hinge_nm" and e.allowed == "time_s, hinge_nm"
    assert the(errs, "inputs.hinge_moment_nm.time_column").suggestion == "time_s"


def test_csv_missing_file_bad_cell_and_non_increasing_time_are_reported(tmp_path):
    _, errs = errors_of(
        tmp_path,
        """
        [inputs.hinge_moment_nm]
        kind = "csv"
        file = "nope.csv"
        column = "m"
    """,
    )
    e = the(errs, "inputs.hinge_moment_nm.file")
    assert "CSV file not found" in str(e) and str(tmp_path / "nope.csv") in str(e)

    (tmp_path / "bad.csv").write_text("time_s,m\n0,1\n0.5,abc\n")
    _, errs = errors_of(
        tmp_path,
        """
        [inputs.hinge_moment_nm]
        kind = "csv"
        file = "bad.csv"
        column = "m"
    """,
    )
    e = the(errs, "inputs.hinge_moment_nm.column")
    assert "line 3" in str(e) and "not a number" in str(e) and "'abc'" in str(e)

    (tmp_path / "bad.csv").write_text("time_s,m\n0,1\n0.5,2\n0.5,3\n")
    _, errs = errors_of(
        tmp_path,
        """
        [inputs.hinge_moment_nm]
        kind = "csv"
        file = "bad.csv"
        column = "m"
    """,
    )
    e = the(errs, "inputs.hinge_moment_nm.time_column")
    assert "line 4" in str(e) and "strictly increasing" in str(e) and "got 0.5 s" in str(e)


def test_csv_digest_mismatch_is_reported(tmp_path):
    (tmp_path / "c.csv").write_text("time_s,m\n0,1\n")
    _, errs = errors_of(
        tmp_path,
        """
        [inputs.hinge_moment_nm]
        kind = "csv"
        file = "c.csv"
        column = "m"
        sha256 = "00"
    """,
    )
    assert "has changed" in str(the(errs, "inputs.hinge_moment_nm.sha256"))


def test_bad_frequency_phase_and_interpolation_are_reported(tmp_path):
    _, errs = errors_of(
        tmp_path,
        """
        [inputs.hinge_moment_nm]
        kind = "chirp"
        amplitude = 1.0
        f0_hz = 0.0
        f1_hz = 5.0
        phase_rad = 10.0
        [inputs.position_cmd_m]
        kind = "table"
        times_s = [0.0]
        values = [0.0]
        interpolation = "linaer"
    """,
    )
    e = the(errs, "inputs.hinge_moment_nm.f0_hz")
    assert "got 0.0 Hz" in str(e) and "allowed: > 0 Hz" in str(e)
    assert the(errs, "inputs.hinge_moment_nm.phase_rad").unit == "rad"
    assert the(errs, "inputs.position_cmd_m.interpolation").suggestion == "linear"


def test_unknown_top_level_scenario_key_and_initial_condition_are_reported(tmp_path):
    _, errs = errors_of(
        tmp_path,
        """
        [initial]
        rod_positon_m = 0.0
        [input.mode]
        kind = "constant"
        value = 0
    """,
        head='[scenario]\nname = "bad"\nduration_s = 1.0\ndurration = 2\n',
    )
    assert the(errs, "scenario.durration").suggestion == "duration_s"
    assert the(errs, "initial.rod_positon_m").suggestion == "rod_position_m"
    assert the(errs, "input").suggestion == "inputs"


def test_initial_condition_out_of_range_is_reported(tmp_path):
    _, errs = errors_of(tmp_path, "[initial]\nrod_position_m = 3.0\n")
    e = the(errs, "initial.rod_position_m")
    assert "got 3.0 m" in str(e) and "allowed: [-2.0, 2.0] m" in str(e)


def test_all_problems_of_one_file_are_reported_together(tmp_path):
    _, errs = errors_of(
        tmp_path,
        """
        [inputs.mode]
        kind = "constant"
        value = "positon"
        [inputs.speed_cmd_rad_s]
        kind = "step"
        time_s = 2.0
        final = nan
        [inputs.hinge_moment_nm]
        kind = "constant"
        value = 2e6
    """,
    )
    assert {e.key for e in errs} == {
        "inputs.mode.value",
        "inputs.speed_cmd_rad_s.time_s",
        "inputs.speed_cmd_rad_s.final",
        "inputs.hinge_moment_nm",
    }


def test_toml_syntax_error_is_one_input_error_naming_the_file(tmp_path):
    path = tmp_path / "broken.toml"
    path.write_text("[scenario\nduration_s = 1.0\n")
    with pytest.raises(InputError) as info:
        load_scenario(path)
    assert not isinstance(info.value, InputErrors)
    assert info.value.source == str(path) and "TOML syntax error" in str(info.value)
    assert "line 1" in str(info.value)


def test_missing_file_is_one_input_error_naming_the_file(tmp_path):
    path = tmp_path / "missing.toml"
    with pytest.raises(InputError) as info:
        load_scenario(path)
    assert info.value.source == str(path) and "not found" in str(info.value)
    with pytest.raises(InputError) as info:
        load_scenario(str(path))
    assert str(path) in str(info.value)


def test_unknown_builtin_name_suggests_the_closest(tmp_path):
    with pytest.raises(InputError) as info:
        load_scenario("positon_loop")
    assert info.value.suggestion == "position_loop" and "speed_loop" in info.value.allowed


def test_bad_step_rate_is_reported_in_hz():
    sc = load_scenario("position_loop")
    for bad in (0.0, -1.0, math.nan, 1.0):  # 1 Hz on 0.6 s: round(0.6) = 1 step is fine
        if bad == 1.0:
            assert sc.inputs(bad).shape[0] == 1
            continue
        with pytest.raises(InputError) as info:
            sc.inputs(bad)
        assert info.value.key == "step_rate_hz" and info.value.unit == "Hz"
    with pytest.raises(InputError, match="too low"):
        sc.inputs(0.5)


def test_parse_scenario_names_the_given_source():
    with pytest.raises(InputErrors) as info:
        parse_scenario({"scenario": {"name": "x", "duration_s": 0.0}}, "my-dict")
    assert str(info.value).startswith("my-dict: scenario.duration_s: ")
