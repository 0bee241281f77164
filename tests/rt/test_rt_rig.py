"""Rig files: the shipped rigs, and an error message of parameter-file quality for each mistake."""

import textwrap

import pytest

from ironbird.errors import InputError, InputErrors
from ironbird.rt import load_rig, rig_names
from ironbird.sim.levels import LEVELS

GOOD_ACT = """
[[actuator]]
name = "a1"
level = "full"
"""


def _write(tmp_path, text, name="rig.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


def _errors(path):
    with pytest.raises((InputError, InputErrors)) as ei:
        load_rig(path)
    e = ei.value
    return e.errors if isinstance(e, InputErrors) else [e]


def _one(path, key):
    errs = [e for e in _errors(path) if e.key == key]
    assert errs, [str(e) for e in _errors(path)]
    return errs[0]


def test_shipped_rigs():
    assert {"half_wing", "single"} <= set(rig_names())
    rig = load_rig("half_wing")
    assert len(rig.actuators) == 14 and all(a.level == "full" for a in rig.actuators)
    assert len(rig.servos) >= 5 and rig.steps_per_frame == 24
    names = [a.name for a in rig.actuators] + [s.name for s in rig.servos]
    assert len(set(names)) == len(names)
    for want in ("aileron_inboard", "spoiler_4", "rudder", "elevator_left", "main_gear_left"):
        assert want in names
    assert len(load_rig("single").actuators) == 1


def test_half_wing_builds_and_steps():
    rt = load_rig("half_wing").build()
    assert rt.n_actuators == 14 and rt.n_servos == len(load_rig("half_wing").servos)
    rt.frame(0.5)
    snap = rt.snapshot()
    assert set(snap) == set(rt.batch.names) | set(rt.servos.names)


def test_missing_file_and_syntax_error(tmp_path):
    e = _errors(tmp_path / "nope.toml")[0]
    assert e.key == "(file)" and "no such rig file" in str(e) and "nope.toml" in str(e)
    e = _errors(_write(tmp_path, "[rig\nname = 1"))[0]
    assert e.key == "(syntax)" and "TOML syntax error" in str(e)


def test_unknown_rig_name_suggests():
    with pytest.raises(InputError) as ei:
        load_rig("half_wng")
    assert ei.value.suggestion == "half_wing" and "single" in ei.value.allowed


def test_unknown_top_level_key_suggests(tmp_path):
    e = _one(_write(tmp_path, GOOD_ACT + '\n[[actuators]]\nname = "x"\n'), "actuators")
    assert e.suggestion == "actuator" and "[[servo]]" in e.allowed


def test_unknown_actuator_key_suggests(tmp_path):
    e = _one(_write(tmp_path, GOOD_ACT + 'levl = "full"\n'), "actuator[0] (a1).levl")
    assert "unknown key" in str(e) and e.suggestion == "level" and "rod_position_m" in e.allowed


def test_unknown_level_lists_the_levels_and_suggests(tmp_path):
    e = _one(_write(tmp_path, '[[actuator]]\nname = "a1"\nlevel = "ful"\n'), "actuator[0] (a1).level")
    assert e.suggestion == "full" and e.value == "ful"
    for name in LEVELS:
        assert name in e.allowed
    assert str(e).startswith(str(tmp_path / "rig.toml"))


def test_wrong_type(tmp_path):
    e = _one(_write(tmp_path, GOOD_ACT + 'rod_position_m = "zero"\n'), "actuator[0] (a1).rod_position_m")
    assert "must be a number" in str(e) and "m" == e.unit and e.allowed == "[-2.0, 2.0]"
    e = _one(_write(tmp_path, GOOD_ACT + "rod_position_m = true\n"), "actuator[0] (a1).rod_position_m")
    assert "must be a number" in str(e)


def test_out_of_range_rod_position_names_the_endstops(tmp_path):
    e = _one(_write(tmp_path, GOOD_ACT + "rod_position_m = 0.05\n"), "actuator[0] (a1).rod_position_m")
    assert "endstops" in e.problem and e.value == 0.05 and e.unit == "m"
    assert e.allowed == "[-0.018, 0.0202]"
    e = _one(
        _write(tmp_path, GOOD_ACT + "rod_position_m = 0.015\ncommand_amplitude_m = 0.01\n"),
        "actuator[0] (a1).command_amplitude_m",
    )
    assert "beyond an endstop" in e.problem and e.allowed == "[0, 0.0052]"


def test_missing_and_duplicate_names(tmp_path):
    e = _one(_write(tmp_path, GOOD_ACT + '\n[[actuator]]\nlevel = "V9"\n'), "actuator[1].name")
    assert "missing key" in str(e)
    e = _one(_write(tmp_path, GOOD_ACT + GOOD_ACT), "actuator[1] (a1).name")
    assert "duplicate name" in e.problem and "actuator[0]" in e.problem
    e = _one(_write(tmp_path, '[[actuator]]\nname = "1st"\n'), "actuator[0] (1st).name")
    assert "invalid name" in e.problem


def test_table_instead_of_array_and_empty_rig(tmp_path):
    e = _one(_write(tmp_path, '[actuator]\nname = "a1"\n'), "actuator")
    assert "[[actuator]]" in e.problem
    e = _one(_write(tmp_path, '[rig]\nname = "empty"\n'), "actuator")
    assert "at least one" in e.problem


def test_frame_rate_must_divide_the_step_rate(tmp_path):
    e = _one(_write(tmp_path, "[rig]\nframe_rate_hz = 700.0\n" + GOOD_ACT), "rig.frame_rate_hz")
    assert "integer multiple" in e.problem and "500" in e.allowed and e.unit == "Hz"
    e = _one(_write(tmp_path, "[rig]\nframe_rate_hz = -5\n" + GOOD_ACT), "rig.frame_rate_hz")
    assert "out of range" in e.problem


def test_parameter_set_problems(tmp_path):
    e = _one(_write(tmp_path, GOOD_ACT + 'params = "missing.toml"\n'), "actuator[0] (a1).params")
    assert "no such parameter file" in e.problem and "reference" in e.allowed
    e = _one(_write(tmp_path, GOOD_ACT + 'set = ["motor.resistance_ohm=-0.4"]\n'), "actuator[0] (a1).set")
    assert "invalid parameter set" in e.problem and "motor.resistance_ohm" in e.problem
    assert "allowed: [0.0001, 100.0] ohm" in e.problem
    rig = load_rig(_write(tmp_path, GOOD_ACT + 'set = ["motor.resistance_ohm=0.5"]\n'))
    assert rig.param_sets["a1"]["motor.resistance_ohm"] == 0.5


def test_parameter_file_relative_to_the_rig(tmp_path):
    from ironbird.params import REFERENCE_PATH

    (tmp_path / "sets").mkdir()
    (tmp_path / "sets" / "mine.toml").write_text(REFERENCE_PATH.read_text())
    rig = load_rig(_write(tmp_path, GOOD_ACT + 'params = "sets/mine.toml"\n'))
    assert rig.param_sets["a1"].source.endswith("mine.toml")


def test_servo_errors(tmp_path):
    text = """
    [[servo]]
    name = "s1"
    order = 3
    stroke_min_m = 0.1
    stroke_max_m = 0.05
    dampin_ratio = 0.7
    """
    errs = {e.key: e for e in _errors(_write(tmp_path, text))}
    assert "1 or 2" in errs["servo[0] (s1).order"].allowed
    assert "greater than stroke_min_m" in errs["servo[0] (s1).stroke_max_m"].problem
    assert errs["servo[0] (s1).dampin_ratio"].suggestion == "damping_ratio"


def test_every_problem_is_reported_at_once(tmp_path):
    text = """
    [rig]
    nam = "x"
    [[actuator]]
    name = "a1"
    level = "V99"
    [[actuator]]
    name = "a1"
    """
    errs = _errors(_write(tmp_path, text))
    keys = {e.key for e in errs}
    assert {"rig.nam", "actuator[0] (a1).level", "actuator[1] (a1).name"} <= keys
    assert next(e for e in errs if e.key == "rig.nam").suggestion == "name"
