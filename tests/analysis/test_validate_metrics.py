"""Metrics on synthetic signals with known answers; the validation pieces and the CLI handler."""

import argparse
import json
import math

import numpy as np
import pytest

from ironbird.analysis.metrics import compare_signal, max_abs_error, mean_relative_error, nrmse, r2, resample
from ironbird.errors import InputError
from ironbird.params import load_params


def test_nrmse_r2_and_max_error_of_a_known_offset():
    t = np.linspace(0.0, 1.0, 10001)
    ref = np.sin(2 * np.pi * t)  # range 2, variance 1/2
    model = ref + 0.02
    assert nrmse(ref, model) == pytest.approx(0.01, rel=1e-9)
    assert r2(ref, model) == pytest.approx(1.0 - 0.0004 / 0.5, rel=1e-3)
    assert max_abs_error(ref, model) == pytest.approx(0.02)
    assert mean_relative_error(np.full(5, 2.0), np.full(5, 2.006)) == pytest.approx(0.003)
    assert math.isnan(nrmse(np.ones(4), np.ones(4)))


def test_resampling_puts_both_on_the_reference_grid_over_the_common_span():
    t_ref = np.linspace(0.0, 2.0, 201)
    t_mod = np.linspace(0.5, 3.0, 1001)
    t, a, b = resample(t_ref, 3 * t_ref, t_mod, 3 * t_mod)
    assert t[0] == pytest.approx(0.5) and t[-1] == pytest.approx(2.0)
    assert np.allclose(a, b)
    m = compare_signal(t_ref, t_ref**2, t_mod, t_mod**2)
    assert m["nrmse"] < 1e-5 and m["r2"] > 0.99999


def test_euler_and_lever_arm_figures_meet_the_paper():
    from ironbird.analysis.validate import euler_vs_continuous, lever_arm_error

    ps = load_params()
    e = euler_vs_continuous(ps, "speed_loop")
    assert e["reference_rate_hz"] == 120000.0
    assert e["mean_relative_error"] < 0.003 and e["r2"] > 0.9999
    assert lever_arm_error(ps) < 0.002


def _cli(argv):
    from ironbird.analysis.cli_validation import register

    p = argparse.ArgumentParser(prog="ironbird")
    register(p.add_subparsers(dest="command", required=True))
    args = p.parse_args(argv)
    return args.func(args)


@pytest.mark.slow
def test_measured_comparison_json_has_exactly_the_documented_keys(tmp_path, capsys, monkeypatch):
    from ironbird.analysis import validate as V
    from ironbird.io import write_csv
    from ironbird.results import Results
    from ironbird.sim.simulate import simulate

    rt = simulate("full_stroke")
    t = rt.time_s[::24]
    meas = Results(
        t,
        {"surface_angle_rad": rt["surface_angle_rad"][::24] + 1e-4},
        {"surface_angle_rad": "rad"},
        {"synthetic": True},
    )
    path = write_csv(meas, tmp_path / "m.csv")
    orig = V.run_validation
    monkeypatch.setattr(V, "run_validation", lambda *a, **k: orig(*a, **{**k, "saving_slice_s": 0.02}))
    assert _cli(["validate", "--measured", str(path), "--json", "--report", str(tmp_path / "rep")]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc) == {
        "ironbird_version",
        "scenarios",
        "compute_saving_percent",
        "euler_vs_continuous",
        "lever_arm_max_relative_error",
    }
    (sig,) = doc["scenarios"][0]["signals"]
    assert set(sig) == {"name", "unit", "nrmse", "r2", "max_abs_error"}
    assert sig["name"] == "surface_angle_rad" and sig["max_abs_error"] == pytest.approx(1e-4, rel=1e-6)
    assert set(doc["euler_vs_continuous"]) == {"mean_relative_error", "r2"}
    assert doc["compute_saving_percent"] > 90.0
    text = (tmp_path / "rep" / "validation.md").read_text()
    assert "synthetic" in text and (tmp_path / "rep" / "full_stroke_measured.png").exists()


def test_bad_measured_file_and_scenario_are_input_errors(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time,angle\n0,1\n")
    with pytest.raises(InputError):
        _cli(["validate", "--measured", str(bad)])
    with pytest.raises(InputError):
        _cli(["validate", "--scenario", "nosuch"])
