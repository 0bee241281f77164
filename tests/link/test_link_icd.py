"""Interface control document: generation, naming patterns, round trip, validation messages."""

import re

import pytest

from ironbird.cli import main as link_main
from ironbird.errors import InputError, InputErrors
from ironbird.link import icd as I
from ironbird.rt.rig import load_rig


@pytest.fixture(scope="module")
def half_wing():
    return load_rig("half_wing")


def test_generated_icd_covers_every_unit_of_the_half_wing(half_wing, tmp_path):
    icd = I.generate_icd(half_wing)
    n_ema, n_srv = len(half_wing.actuators), len(half_wing.servos)
    assert n_ema == 14
    assert len(icd.inputs) == n_ema * len(I.DEFAULT_EMA_INPUTS) + n_srv * len(I.DEFAULT_SERVO_INPUTS)
    assert len(icd.outputs) == (
        len(I.LINK_OUTPUTS)
        + len(I.DEFAULT_BUS_OUTPUTS)  # no [dc_network]: no network outputs
        + n_ema * len(I.DEFAULT_EMA_OUTPUTS)
        + n_srv * len(I.DEFAULT_SERVO_OUTPUTS)
    )
    assert [s.index for s in icd.inputs] == list(range(len(icd.inputs)))
    # every fault input of the model is in the ICD, per EMA, with its unit and a wire type
    for a in half_wing.actuators:
        for sig in (
            "position_cmd",
            "brake_release",
            "mode",
            "hinge_moment",
            "magnet_degradation",
            "efficiency_loss",
            "eccentricity",
            "tts_onset",
            "switch_open",
            "backlash_fault",
        ):
            assert icd.find("inputs", a.name, sig) is not None
        for sig in (
            "rod_position",
            "surface_angle",
            "rotor_speed",
            "i_a",
            "i_b",
            "i_c",
            "dc_current",
            "dc_power",
            "winding_temperature",
            "status",
            "flags",
        ):
            assert icd.find("outputs", a.name, sig) is not None
    s = icd.inputs[icd.input_index("aileron_inboard.position_cmd")]
    assert (s.unit, s.type) == ("m", "float")
    assert icd.outputs[icd.output_index("aileron_inboard.status")].type == "integer"
    assert icd.outputs[icd.output_index("link.echo_sequence")].type == "integer"
    path = I.write_icd(icd, tmp_path / "hw.toml")
    back = I.load_icd(path, half_wing)
    assert back.inputs == icd.inputs and back.outputs == icd.outputs and back.link == icd.link


def test_naming_pattern(half_wing):
    icd = I.generate_icd(half_wing, "EMA_{ACTUATOR}_{SIGNAL}")
    assert icd.inputs[0].name == "EMA_AILERON_INBOARD_POSITION_CMD"
    assert icd.outputs[icd.output_index("EMA_SPOILER_3_DC_POWER")].signal == "dc_power"
    assert I.generate_icd(half_wing, "{actuator}/{signal}").inputs[0].name == "aileron_inboard/position_cmd"
    with pytest.raises(InputError, match=r"unknown placeholder.*did you mean '\{signal\}'"):
        I.generate_icd(half_wing, "{actuator}.{signl}")
    with pytest.raises(InputError, match="must contain an actuator and a signal"):
        I.generate_icd(half_wing, "{actuator}")
    with pytest.raises(InputError, match="invalid signal name"):
        I.generate_icd(half_wing, "{actuator} {signal}")


def _edit(tmp_path, half_wing, *subs):
    text = I.format_icd(I.generate_icd(half_wing))
    for old, new in subs:
        assert old in text, old
        text = text.replace(old, new, 1)
    p = tmp_path / "edited.toml"
    p.write_text(text)
    return p


def test_errors_name_file_key_value_allowed_and_suggest(half_wing, tmp_path):
    p = _edit(tmp_path, half_wing, ('actuator = "spoiler_2"', 'actuator = "spoilr_2"'))
    with pytest.raises(InputError) as e:
        I.load_icd(p, half_wing)
    msg = str(e.value)
    assert str(p) in msg and "inputs.signals[36]" in msg and ".actuator" in msg
    assert "got 'spoilr_2'" in msg and "did you mean 'spoiler_2'?" in msg

    p = _edit(
        tmp_path,
        half_wing,
        ('signal = "magnet_degradation", unit = "1"    ,', 'signal = "magnet_degradaton", unit = "1"    ,'),
    )
    with pytest.raises(InputError, match=r"unknown input signal of an EMA.*did you mean 'magnet_degrad"):
        I.load_icd(p, half_wing)

    p = _edit(
        tmp_path,
        half_wing,
        ('signal = "position_cmd"      , unit = "m"    ', 'signal = "position_cmd"      , unit = "mm"   '),
    )
    with pytest.raises(InputError, match=r"\.unit: wrong unit for position_cmd; got 'mm'; allowed: \"m\""):
        I.load_icd(p, half_wing)


def test_every_problem_of_a_file_is_reported_at_once(half_wing, tmp_path):
    p = _edit(
        tmp_path,
        half_wing,
        ("index =    1,", "index =    0,"),  # duplicate index
        ('type = "integer" }', 'type = "int" }'),  # bad type
        ('rig = "half_wing"', 'rig = "half_wing_v2"'),  # other rig
        ("timeout_s = 0.1", "timeout_s = -1.0"),  # out of range
        ('safe_state = "hold_brake"', 'safe_state = "hold_brakes"'),  # unknown choice
        ("[link]", "[lnk]"),
    )  # unknown table
    with pytest.raises(InputErrors) as e:
        I.load_icd(p, half_wing)
    text = str(e.value)
    assert len(e.value.errors) >= 4
    assert "duplicate index" in text
    assert "wrong type for brake_release; got 'int'" in text and "did you mean 'integer'?" in text
    assert "the ICD was made for another rig; got 'half_wing_v2'" in text
    assert "unknown top-level table" in text and "did you mean 'link'?" in text


def test_link_settings_checked(half_wing, tmp_path):
    p = _edit(
        tmp_path,
        half_wing,
        ("timeout_s = 0.1", "timeout_s = -1.0"),
        ('safe_state = "hold_brake"', 'safe_state = "hold_brakes"'),
    )
    with pytest.raises(InputErrors) as e:
        I.load_icd(p, half_wing)
    text = str(e.value)
    assert "link.timeout_s: out of range; got -1.0 s" in text
    assert (
        "link.safe_state: unknown choice; got 'hold_brakes'" in text and "did you mean 'hold_brake'" in text
    )
    icd = I.with_link(I.generate_icd(half_wing), timeout_s=0.5, safe_state="neutral")
    assert icd.link.timeout_s == 0.5 and icd.link.safe_state == "neutral"
    with pytest.raises(InputError, match="--timeout"):
        I.with_link(icd, timeout_s=1e9)


def test_checked_against_another_rig(half_wing, tmp_path):
    p = I.write_icd(I.generate_icd(half_wing), tmp_path / "hw.toml")
    with pytest.raises(InputErrors) as e:
        I.load_icd(p, "single")
    text = str(e.value)
    assert "the ICD was made for another rig" in text
    assert "no such actuator or servo in the rig; got 'aileron_outboard'" in text


def test_edited_icd_subset_and_extra_signals_load(half_wing, tmp_path):
    icd = I.generate_icd(half_wing)
    # keep two inputs and three outputs, one of them not generated by default
    ins = [
        I.IcdSignal(0, "AIL_CMD", "aileron_inboard", "position_cmd", "m", "float"),
        I.IcdSignal(1, "AIL_HM", "aileron_inboard", "hinge_moment", "N*m", "float"),
    ]
    outs = [
        I.IcdSignal(0, "AIL_POS", "aileron_inboard", "rod_position", "m", "float"),
        I.IcdSignal(1, "AIL_TORQUE", "aileron_inboard", "motor_torque", "N*m", "float"),
        I.IcdSignal(2, "BUS_P", "bus", "dc_power", "W", "float"),
    ]
    small = I.Icd(icd.rig, icd.frame_rate_hz, ins, outs)
    back = I.load_icd(I.write_icd(small, tmp_path / "small.toml"), half_wing)
    assert [s.name for s in back.outputs] == ["AIL_POS", "AIL_TORQUE", "BUS_P"]


def test_icd_command_line(tmp_path, capsys):
    out = tmp_path / "icd.toml"
    assert (
        link_main(["icd", "--rig", "half_wing", "--pattern", "EMA_{ACTUATOR}_{SIGNAL}", "--out", str(out)])
        == 0
    )
    assert "184 inputs" in capsys.readouterr().out
    assert re.search(r'name = "EMA_AILERON_INBOARD_POSITION_CMD"', out.read_text())
    assert link_main(["icd", "--rig", "half_wing", "--check", str(out)]) == 0
    assert capsys.readouterr().out.startswith("OK: ")
    bad = tmp_path / "bad.toml"
    bad.write_text(out.read_text().replace('unit = "rad"', 'unit = "deg"', 1))
    assert link_main(["icd", "--rig", "half_wing", "--check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ironbird: error: ") and "wrong unit for surface_angle" in err
    assert link_main(["icd", "--list"]) == 0
    assert "magnet_degradation" in capsys.readouterr().out
