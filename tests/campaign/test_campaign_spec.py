"""Campaign spec validation: every problem reported at once, each naming file, key, value, unit and
allowed range, with close-match suggestions for unknown names."""

from __future__ import annotations

import pytest
from campaign_helpers import TINY, tiny_text, write_spec

from ironbird.campaign import load_spec
from ironbird.campaign.values import Dist, Fixed, Grid
from ironbird.errors import InputError, InputErrors


def errors_of(tmp_path, text) -> list[InputError]:
    path = write_spec(tmp_path, text)
    with pytest.raises((InputError, InputErrors)) as info:
        load_spec(path)
    err = info.value
    errs = err.errors if isinstance(err, InputErrors) else [err]
    for e in errs:
        assert e.source in (str(path),) or e.source.endswith(".toml") or e.source.startswith("builtin:")
    return errs


def one(errs, key) -> InputError:
    hits = [e for e in errs if e.key == key]
    assert len(hits) == 1, (key, [str(e) for e in errs])
    return hits[0]


def test_tiny_spec_is_valid_and_typed():
    spec = load_spec(TINY)
    assert spec.name == "tiny" and spec.seed == 7 and spec.rate_hz == 1000.0
    assert spec.fault_types == ("healthy", "EMDMD", "MTEL", "EMSE", "EMTTS", "MBDO", "MTBCKL", "REBCKL")
    assert spec.faults["EMDMD"]["severity"] == Fixed(0.3)
    assert isinstance(spec.faults["MTEL"]["severity"], Dist)
    assert spec.faults["MTEL"]["rate_per_s"] == Fixed(0.0)  # documented default: a step
    assert spec.scenarios[0].duration_s == 0.3
    assert spec.output_dir.is_absolute()


def test_unknown_keys_get_close_match_suggestions(tmp_path):
    text = tiny_text(seed="7\nsed = 3", rate_hz="1000.0\nrate_hx = 5")
    text = text.replace("[faults.EMDMD]\nseverity", "[faults.EMDMD]\nseverty")
    text = text.replace("[dispersion]", "[dispersions]")
    errs = errors_of(tmp_path, text)
    assert one(errs, "campaign.sed").suggestion == "seed"
    assert one(errs, "record.rate_hx").suggestion == "rate_hz"
    assert one(errs, "faults.EMDMD.severty").suggestion == "severity"
    assert one(errs, "dispersions").suggestion == "dispersion"
    # the misspelt severity is also missing: reported with its unit and range
    missing = one(errs, "faults.EMDMD.severity")
    assert "missing" in missing.problem and missing.allowed == "(0.0, 0.95]"


def test_out_of_range_values_name_unit_and_range(tmp_path):
    text = tiny_text(duration_s="0.3").replace("severity = 0.3", "severity = 1.2")
    text = text.replace("onset_s = 0.1\nrate_per_s = 0.5", "onset_s = 0.4\nrate_per_s = 0.5")
    errs = errors_of(tmp_path, text)
    sev = one(errs, "faults.EMDMD.severity")
    assert sev.value == 1.2 and sev.unit == "1" and sev.allowed == "(0.0, 0.95]"
    onset = one(errs, "faults.EMDMD.onset_s")
    assert onset.value == 0.4 and onset.unit == "s" and onset.allowed == "[0.0, 0.3)"
    assert "0.4 s" in str(onset) and "allowed: [0.0, 0.3) s" in str(onset)


def test_bad_distributions(tmp_path):
    text = tiny_text().replace(
        'severity = { kind = "uniform", low = 0.2, high = 0.4 }',
        'severity = { kind = "unifrom", low = 0.2, high = 0.4 }',
    )
    text = text.replace(
        'onset_s = { kind = "uniform", low = 0.05, high = 0.15 }',
        'onset_s = { kind = "normal", mean = 0.1, std = -1.0 }',
    )
    text = text.replace(
        '"thermal.ambient_temperature_k" = { kind = "uniform", low = 273.15, high = 313.15 }',
        '"thermal.ambient_temperature_k" = { kind = "uniform", low = 100.0, high = 313.15 }\n'
        '"motor.resistance_ohm" = { kind = "normal", std = 0.1, clip = [0.5, 2.0] }\n'
        '"motor.pole_pairs" = { kind = "uniform", low = 3, high = 5 }',
    )
    errs = errors_of(tmp_path, text)
    kind = one(errs, "faults.MTEL.severity.kind")
    assert kind.suggestion == "uniform" and "unknown distribution" in kind.problem
    assert "positive" in one(errs, "faults.EMSE.onset_s.std").problem
    amb = one(errs, "dispersion.thermal.ambient_temperature_k")
    assert amb.unit == "K" and "outside the allowed range" in amb.problem
    assert "reason" in one(errs, "dispersion.motor.resistance_ohm.reason").problem
    assert "choice" in one(errs, "dispersion.motor.pole_pairs.kind").problem


def test_unknown_parameter_signal_fault_and_scenario(tmp_path):
    text = tiny_text(
        scenarios='["position_lop"]',
        signals='["rod_position_m", "i_q_amps"]',
        types='["healthy", "EMDDM", "MTEL"]',
    )
    text = text.replace('"thermal.ambient_temperature_k"', '"thermal.ambient_temperatur_k"')
    text = text.replace("[faults.EMSE]", "[faults.EMSE_]")
    errs = errors_of(tmp_path, text)
    assert one(errs, "campaign.scenarios[0]").suggestion == "position_loop"
    assert one(errs, "record.signals[1]").suggestion == "i_q_a"
    assert one(errs, "faults.types[1]").suggestion == "EMDMD"
    par = one(errs, "dispersion.thermal.ambient_temperatur_k")
    assert par.suggestion == "thermal.ambient_temperature_k" and par.unit == "K"
    assert one(errs, "faults.EMSE_").suggestion == "EMSE"
    # tables of faults that types does not list are errors too (not silently ignored)
    assert "does not list" in one(errs, "faults.EMTTS").problem


def test_all_errors_of_a_file_reported_together(tmp_path):
    text = tiny_text(seed="-1", rate_hz="700.0", batch_size="0", signals='["nope"]')
    errs = errors_of(tmp_path, text)
    keys = {e.key for e in errs}
    assert {"campaign.seed", "record.rate_hz", "campaign.batch_size", "record.signals[0]"} <= keys
    rate = one(errs, "record.rate_hz")
    assert rate.unit == "Hz" and "12000" in rate.allowed


def test_grid_values_and_run_count(tmp_path):
    text = tiny_text(runs_per_case="2").replace("severity = 0.3", "severity = [0.1, 0.2, 0.3]")
    spec = load_spec(write_spec(tmp_path, text))
    assert spec.faults["EMDMD"]["severity"] == Grid((0.1, 0.2, 0.3))
    from ironbird.campaign import plan

    runs = plan(spec)
    assert len(runs) == 2 * (7 + 3)
    errs = errors_of(tmp_path, text.replace("[0.1, 0.2, 0.3]", "[0.1, 0.1]"))
    assert "twice" in one(errs, "faults.EMDMD.severity").problem


def test_fault_parameter_given_twice_and_fault_inputs_not_modifiable(tmp_path):
    text = tiny_text() + (
        '"faults.backlash_wear_rate_m_per_j" = 1e-6\n'
        "[inputs.magnet_degradation]\nscale = 2.0\n"
        "[inputs.hinge_moment_nm]\nscale = 2.0\nofset = 1.0\n"
    )
    errs = errors_of(tmp_path, text)
    assert "[dispersion] also sets" in one(errs, "faults.MTBCKL.wear_rate_m_per_j").problem
    assert "fault input" in one(errs, "inputs.magnet_degradation").problem
    assert one(errs, "inputs.hinge_moment_nm.ofset").suggestion == "offset"


def test_missing_file_and_syntax_error(tmp_path):
    with pytest.raises(InputError, match="no such campaign spec file"):
        load_spec(tmp_path / "absent.toml")
    bad = write_spec(tmp_path, "[campaign\nseed = 1\n")
    with pytest.raises(InputError, match="TOML syntax error"):
        load_spec(bad)
