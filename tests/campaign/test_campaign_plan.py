"""Planning: the run list is a deterministic function of the spec and its seed."""

from __future__ import annotations

import numpy as np
import pytest
from campaign_helpers import TINY, tiny_text, write_spec

from ironbird.campaign import load_spec, plan
from ironbird.campaign.plan import frame_onset, run_params
from ironbird.campaign.schedule import frame_inputs, labels, severity_at
from ironbird.core import layout
from ironbird.errors import InputError, InputErrors


def _spec(tmp_path, text, name="spec.toml"):
    return load_spec(write_spec(tmp_path, text, name))


def test_same_spec_same_plan_and_seed_changes_samples(tmp_path):
    a = plan(load_spec(TINY))
    b = plan(load_spec(TINY))
    assert [r.to_dict() for r in a] == [r.to_dict() for r in b]
    c = plan(_spec(tmp_path, tiny_text(seed="8")))
    assert [r.run_id for r in c] == [r.run_id for r in a]
    assert [r.fault for r in c] == [r.fault for r in a]
    amb = "dispersion.thermal.ambient_temperature_k"
    assert all(x.sampled[amb] != y.sampled[amb] for x, y in zip(a, c))
    assert [r.seed for r in a] == [(7, i) for i in range(len(a))]


def test_plan_order_ids_and_classes(tmp_path):
    runs = plan(_spec(tmp_path, tiny_text(runs_per_case="3")))
    assert len(runs) == 8 * 3
    assert [r.run_id for r in runs] == [f"{i:06d}" for i in range(24)]
    assert [r.fault for r in runs[:6]] == ["healthy"] * 3 + ["EMDMD"] * 3
    assert [r.repeat for r in runs[:3]] == [0, 1, 2]
    # repeats of a case differ only by their samples
    amb = "dispersion.thermal.ambient_temperature_k"
    assert len({r.sampled[amb] for r in runs[:3]}) == 3


def test_samples_of_a_key_do_not_depend_on_other_keys(tmp_path):
    base = plan(load_spec(TINY))
    text = TINY.read_text().replace(
        "[dispersion]\n",
        '[dispersion]\n"motor.resistance_ohm" = { kind = "uniform", low = 0.9, high = 1.1 }\n',
    )
    more = plan(_spec(tmp_path, text))
    amb = "dispersion.thermal.ambient_temperature_k"
    assert [r.sampled[amb] for r in more] == [r.sampled[amb] for r in base]
    assert all(0.9 <= r.params["motor.resistance_ohm"] <= 1.1 for r in more)


def test_distributions_sample_what_they_say(tmp_path):
    text = tiny_text(("MTEL",), runs_per_case="400")
    text = text.replace(
        'severity = { kind = "uniform", low = 0.2, high = 0.4 }',
        'severity = { kind = "normal", mean = 0.3, std = 0.05, truncate = [0.25, 0.4], reason = "test" }',
    )
    text = text.replace(
        '"thermal.ambient_temperature_k" = { kind = "uniform", low = 273.15, high = 313.15 }',
        '"motor.resistance_ohm" = { kind = "lognormal", sigma = 0.1, relative = true }\n'
        '"motor.pole_pairs" = { kind = "choice", values = [4, 5], weights = [3, 1] }',
    )
    runs = plan(_spec(tmp_path, text))
    sev = np.array([r.fault_settings["severity"] for r in runs])
    assert sev.min() >= 0.25 and sev.max() <= 0.4 and abs(np.median(sev) - 0.31) < 0.02
    res = np.array([r.params["motor.resistance_ohm"] for r in runs])
    assert abs(np.median(res) - 1.0) < 0.03 and abs(np.std(np.log(res)) - 0.1) < 0.015
    poles = [r.params["motor.pole_pairs"] for r in runs]
    assert set(poles) == {4, 5} and all(isinstance(p, int) for p in poles)
    assert 0.68 < poles.count(4) / len(poles) < 0.82


def test_onsets_are_on_the_frame_grid():
    assert frame_onset(0.1) == 0.1
    assert frame_onset(0.1001) == 0.102
    runs = plan(load_spec(TINY))
    emse = next(r for r in runs if r.fault == "EMSE")
    k = emse.fault_settings["onset_s"] * 500
    assert abs(k - round(k)) < 1e-9 and 0.05 <= emse.fault_settings["onset_s"] <= 0.152


def test_out_of_range_sample_plans_an_invalid_run(tmp_path):
    text = tiny_text(("EMSE",), runs_per_case="20").replace(
        "severity = 0.4", 'severity = { kind = "normal", mean = 0.85, std = 0.1 }'
    )
    runs = plan(_spec(tmp_path, text))
    bad = [r for r in runs if r.invalid]
    good = [r for r in runs if not r.invalid]
    assert bad and good
    assert all(r.fault_settings["severity"] > 0.9 for r in bad)
    assert all(0 < r.fault_settings["severity"] <= 0.9 for r in good)
    assert "faults.EMSE.severity: sampled value out of range" in bad[0].invalid
    assert "allowed: (0.0, 0.9]" in bad[0].invalid


def test_sampled_parameter_is_checked_like_a_parameter_file(tmp_path):
    text = tiny_text(("healthy",), runs_per_case="12").replace(
        '"thermal.ambient_temperature_k" = { kind = "uniform", low = 273.15, high = 313.15 }',
        '"motor.resistance_ohm" = { kind = "normal", mean = 0.0002, std = 0.0002 }',
    )
    spec = _spec(tmp_path, text)
    outcomes = []
    for r in plan(spec):
        try:
            ps = run_params(spec.params.values, r, spec.source)
            outcomes.append(("ok", ps["motor.resistance_ohm"]))
        except (InputError, InputErrors) as e:
            outcomes.append(("bad", str(e)))
    bad = [o for o in outcomes if o[0] == "bad"]
    assert bad and len(bad) < len(outcomes)
    assert "motor.resistance_ohm: out of range" in bad[0][1]
    assert "allowed: [0.0001, 100.0] ohm" in bad[0][1]


def test_schedule_and_labels_of_a_growing_scale_fault():
    spec = load_spec(TINY)
    run = next(r for r in plan(spec) if r.fault == "EMDMD")  # 0.3 from 0.1 s, +0.5/s
    sc = spec.scenario(run.scenario).scenario
    u = frame_inputs(run, sc)
    assert u.shape == (150, layout.N_INPUTS)
    col = layout.INPUT_NAMES.index("magnet_degradation")
    t = np.arange(150) / 500.0
    expect = np.where(t >= 0.1 - 1e-12, 0.3 + 0.5 * (t - 0.1), 0.0)
    np.testing.assert_allclose(u[:, col], expect, rtol=0, atol=1e-12)
    for other in ("efficiency_loss", "eccentricity", "tts_onset", "switch_open", "backlash_fault"):
        assert not u[:, layout.INPUT_NAMES.index(other)].any()
    # the scenario's own inputs are untouched
    np.testing.assert_array_equal(u[:, 1], sc.inputs_at(t)[:, 1])
    t_rec = ((np.arange(300) + 1) * 12 - 1) / 12000.0
    lab = labels(run, t_rec, u, {}, 0.0)
    k = np.floor(t_rec * 500 + 1e-6).astype(int)
    np.testing.assert_array_equal(lab["label_severity"], u[k, col])
    np.testing.assert_array_equal(lab["label_fault_active"], k >= 50)
    assert set(lab["label_fault"][k < 50]) == {"healthy"} and set(lab["label_fault"][k >= 50]) == {"EMDMD"}
    # the clip at the input range
    late = severity_at(run, np.array([2.0]))
    assert late[0] == pytest.approx(0.95)


def test_input_modifier_out_of_range_fails_the_run(tmp_path):
    text = TINY.read_text() + "[inputs.position_cmd_m]\nscale = 2.0\noffset = 1.9995\n"
    spec = _spec(tmp_path, text)
    run = plan(spec)[0]
    assert run.inputs == {"position_cmd_m": {"scale": 2.0, "offset": 1.9995}}
    with pytest.raises(
        InputError,
        match=r"inputs.position_cmd_m: scale 2.0 and offset 1.9995 "
        r"take the scenario's position_cmd_m out of range at t = 0.1 s",
    ) as info:
        frame_inputs(run, spec.scenario(run.scenario).scenario, spec.source)
    assert info.value.value == pytest.approx(1.9995 + 2 * 0.0005) and info.value.unit == "m"
    assert info.value.allowed == "[-2, 2]"


def test_run_parameter_sets_equal_the_full_validation_and_fail_with_its_message(tmp_path):
    """run_params checks only the run's own values and the cross-parameter rules against the
    validated base set: the same values as ParameterSet's full validation, and for a bad value
    the full validation's message."""
    from ironbird.params import ParameterSet

    spec = load_spec(TINY, output_dir=tmp_path / "out")
    for run in plan(spec):
        values = dict(spec.params.values, **run.params)
        full = ParameterSet(values, "x", ())
        assert run_params(spec.params.values, run, spec.source).values == full.values
    text = tiny_text(("healthy",), runs_per_case="8").replace(
        '"thermal.ambient_temperature_k" = { kind = "uniform", low = 273.15, high = 313.15 }',
        '"motor.resistance_ohm" = { kind = "normal", mean = 0.0004, std = 0.0004 }',
    )
    bad = load_spec(write_spec(tmp_path, text), output_dir=tmp_path / "bad")
    runs = plan(bad)
    low = [r for r in runs if r.params["motor.resistance_ohm"] < 1e-4]
    assert low and len(low) < len(runs)
    for run in runs:
        full = dict(bad.params.values, **run.params)
        if run not in low:
            assert run_params(bad.params.values, run, bad.source).values == ParameterSet(full).values
            continue
        with pytest.raises((InputError, InputErrors)) as fast:
            run_params(bad.params.values, run, bad.source)
        with pytest.raises((InputError, InputErrors)) as slow:
            ParameterSet(full, f"{bad.source} run {run.run_id}", ())
        assert str(fast.value) == str(slow.value) and "motor.resistance_ohm: out of range" in str(fast.value)


def test_memoised_design_steps_give_the_coefficients_of_a_fresh_build():
    """The per-process memo of sim.coefficients (filters, linkage fit, fault maps) returns what
    a fresh computation does, for the reference set and for sets that change what a map reads."""
    import ironbird.sim.coefficients as C
    from ironbird.params import load_params
    from ironbird.sim.levels import get_level

    base = load_params()
    level = get_level("full")
    sets = [base] + [
        base.with_overrides([f"motor.resistance_ohm={base['motor.resistance_ohm'] * f}"]) for f in (0.9, 1.1)
    ]
    sets.append(base.with_overrides(["motor.flux_linkage_wb=" + repr(base["motor.flux_linkage_wb"] * 0.95)]))
    memo = [C.build_coefficients(ps, level) for ps in sets + sets]  # the second round from the memo
    C._MEMO.clear()
    C._READS.clear()
    fresh = []
    for ps in sets:
        fresh.append(C.build_coefficients(ps, level))
        C._MEMO.clear()
    for i, c in enumerate(memo):
        assert c.tobytes() == fresh[i % len(sets)].tobytes(), i
    # the maps differ where the values they read differ (the memo is keyed by them)
    tts = slice(C.L.C_TTS_MAP, C.L.C_ECC_MAP)
    assert not np.array_equal(fresh[0][tts], fresh[1][tts])
    assert np.array_equal(fresh[0][tts], fresh[3][tts])  # the TTS map does not read the flux
