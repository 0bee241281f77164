"""``export-fmu`` on a parser built the way ironbird.cli builds its own (register(sub))."""

import argparse
import json

import pytest

from ironbird.errors import InputError
from ironbird.fmu.cli import register


def _parse(argv):
    parser = argparse.ArgumentParser(prog="ironbird")
    sub = parser.add_subparsers(dest="command", required=True)
    register(sub)
    return parser.parse_args(argv)


@pytest.mark.slow
def test_export_fmu_writes_the_fmu_and_prints_a_summary(tmp_path, capsys):
    out = tmp_path / "v22.fmu"
    args = _parse(
        [
            "export-fmu",
            "--level",
            "V22",
            "--fault",
            "EMSE=0.5",
            "--step",
            "0.001",
            "--set",
            "supply.voltage_v=280",
            "--out",
            str(out),
            "--json",
        ]
    )
    assert args.func(args) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["fmu"] == str(out) and out.is_file()
    assert (summary["level"], summary["steps_per_communication_step"]) == ("V22", 12)
    assert summary["faults"] == {"eccentricity": 0.5}
    from ironbird.fmu import fmu_metadata

    meta = fmu_metadata(out)
    assert meta["start_values"]["eccentricity"] == 0.5 and meta["start_values"]["tts_onset"] == 1
    assert meta["parameter_overrides"] == ["supply.voltage_v=280"]
    assert meta["fmi_parameters"][0]["start"] == 280.0
    args = _parse(["export-fmu", "--out", str(tmp_path / "plain.fmu")])
    assert args.func(args) == 0
    text = capsys.readouterr().out
    assert "level full (V14)" in text and "24 steps" in text and "x86-64" in text


def test_bad_step_is_an_input_error_naming_value_unit_and_multiples(tmp_path):
    args = _parse(["export-fmu", "--step", "0.00205", "--out", str(tmp_path / "x.fmu")])
    with pytest.raises(InputError) as err:
        args.func(args)
    assert str(err.value).startswith(
        "--step: communication step: must be a whole multiple of "
        "the model step 1/12000 s; got 0.00205 s; allowed: k/12000"
    )
    assert str(err.value).endswith("nearest: 0.002 (24 steps), 0.00208333333 (25 steps) s")
    assert not (tmp_path / "x.fmu").exists()


def test_out_is_required():
    with pytest.raises(SystemExit):
        _parse(["export-fmu"])
