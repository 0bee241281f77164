"""The command line: every command runs, prints what it promises and fails cleanly on bad input."""

import json

import numpy as np
import pytest

from ironbird.cli import main
from ironbird.scenarios import builtin_names


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize("scenario", builtin_names())
def test_simulate_json_for_every_builtin_scenario(capsys, scenario):
    code, out, _ = run(capsys, "simulate", scenario, "--json")
    assert code == 0
    d = json.loads(out)
    assert set(d) == {
        "ironbird_version",
        "scenario",
        "level",
        "level_requested",
        "version",
        "steps",
        "states",
        "record_rate_hz",
        "energy_balance_relative_error",
        "status_counts",
        "wall_s",
        "outputs",
    }
    assert d["scenario"] == scenario and d["level"] == "full" and d["states"] >= 23
    assert d["energy_balance_relative_error"] <= 0.005


def test_simulate_writes_parquet_with_units_and_a_plot(capsys, tmp_path):
    import pandas as pd
    import pyarrow.parquet as pq

    out_file, png = tmp_path / "x.parquet", tmp_path / "p.png"
    code, text, _ = run(capsys, "simulate", "position_loop", "--out", str(out_file), "--plot", str(png))
    assert code == 0 and "energy" in text
    df = pd.read_parquet(out_file)
    assert df["rod_position_m"].iloc[-1] == pytest.approx(0.0005, abs=2e-6)
    meta = pq.read_schema(out_file).metadata
    units = json.loads(meta[b"ironbird.units"])
    assert units["rod_position_m"] == "m" and units["dc_power_w"] == "W"
    md = json.loads(meta[b"ironbird.metadata"])
    assert md["scenario_name"] == "position_loop" and "motor" in md["parameters"]
    assert png.stat().st_size > 10000


def test_simulate_level_and_override(capsys):
    code, out, _ = run(
        capsys, "simulate", "speed_loop", "--level", "V1", "--json", "--set", "motor.resistance_ohm=1.2"
    )
    d = json.loads(out)
    assert code == 0 and (d["level"], d["level_requested"], d["version"]) == ("reference", "V1", "V1")


def _loop_resistance(path):
    """(R + R_conduction) from the blocked-rotor part of current_loop (t < 4.9 ms, no back-EMF):
    integral of v_q dt = (R + R_cond) integral of i_q dt + L_q (i_q(end) - i_q(0))."""
    import pandas as pd

    from ironbird.params import load_params

    df = pd.read_parquet(path)
    s = df[df["time_s"] < 0.0049]
    dt = float(s["time_s"].iloc[1] - s["time_s"].iloc[0])
    i, v = s["i_q_a"].to_numpy(), s["v_q_v"].to_numpy()
    lq = load_params()["motor.q_inductance_h"]
    return (v.sum() * dt - lq * (i[-1] - i[0])) / (i.sum() * dt)


def test_set_changes_the_simulated_physics_and_the_recorded_parameters(capsys, tmp_path):
    import pyarrow.parquet as pq

    from ironbird.params import load_params

    ps = load_params()
    r0, r_cond = ps["motor.resistance_ohm"], ps["inverter.conduction_resistance_ohm"]
    a, b = tmp_path / "a.parquet", tmp_path / "b.parquet"
    assert run(capsys, "simulate", "current_loop", "--out", str(a))[0] == 0
    assert (
        run(
            capsys, "simulate", "current_loop", "--out", str(b), "--set", f"motor.resistance_ohm={1.2 * r0!r}"
        )[0]
        == 0
    )
    # the winding resistance the loop sees is the one set (the inverter's adds to it)
    assert _loop_resistance(a) == pytest.approx(r0 + r_cond, rel=0.01)
    assert _loop_resistance(b) == pytest.approx(1.2 * r0 + r_cond, rel=0.01)
    md = json.loads(pq.read_schema(b).metadata[b"ironbird.metadata"])
    assert md["parameters"]["motor"]["resistance_ohm"] == pytest.approx(1.2 * r0)
    md0 = json.loads(pq.read_schema(a).metadata[b"ironbird.metadata"])
    assert md0["parameters"]["motor"]["resistance_ohm"] == r0


def test_bad_override_is_reported_with_key_value_and_range(capsys):
    code, _, err = run(capsys, "simulate", "position_loop", "--set", "motor.resistance_ohm=-1")
    assert code == 2
    assert "motor.resistance_ohm" in err and "-1" in err and "ohm" in err


def test_unknown_scenario_and_level_suggest(capsys):
    code, _, err = run(capsys, "simulate", "positon_loop")
    assert code == 2 and "position_loop" in err
    code, _, err = run(capsys, "simulate", "position_loop", "--level", "V23")
    assert code == 2 and "level" in err


def test_params_show_and_check(capsys, tmp_path):
    code, out, _ = run(capsys, "params", "show")
    assert code == 0 and "resistance_ohm" in out and "ohm" in out
    from ironbird.params import REFERENCE_PATH

    code, out, _ = run(capsys, "params", "check", str(REFERENCE_PATH))
    assert code == 0 and out.startswith("OK")
    bad = tmp_path / "bad.toml"
    bad.write_text(REFERENCE_PATH.read_text().replace("resistance_ohm = 1.0", "resistanse_ohm = 1.0"))
    code, _, err = run(capsys, "params", "check", str(bad))
    assert code == 2 and "bad.toml" in err and "resistance_ohm" in err


def test_scenarios_and_levels_lists(capsys):
    code, out, _ = run(capsys, "scenarios")
    assert code == 0 and all(n in out for n in builtin_names())
    code, out, _ = run(capsys, "levels")
    assert code == 0 and "V14" in out and "V1 " in out


def test_dynamics_json_has_sixteen_rows_within_ten_percent(capsys):
    code, out, _ = run(capsys, "dynamics", "--json")
    assert code == 0
    d = json.loads(out)
    assert len(d["rows"]) == 16
    assert set(d["rows"][0]) == {"effect", "seconds", "ratio", "paper_ratio"}
    for row in d["rows"]:
        assert abs(row["ratio"] / row["paper_ratio"] - 1.0) <= 0.10, row["effect"]
    assert d["tau_position_s"] == pytest.approx(0.02283, rel=0.10)


@pytest.mark.slow
def test_bench_json_reports_every_level(capsys):
    from ironbird.sim.levels import LEVELS

    code, out, _ = run(capsys, "bench", "--quick", "--runs", "1", "--json")
    assert code == 0
    d = json.loads(out)
    assert [r["level"] for r in d["levels"]] == [lev.version for lev in LEVELS.values()] or [
        r["level"] for r in d["levels"]
    ] == list(LEVELS)
    assert all(np.isfinite(r["tet_mean_us"]) and r["tet_mean_us"] > 0 for r in d["levels"])


# ---- conventions: --version, JSON, messages, output checks --------------------------------------------
def test_version_everywhere(capsys, tmp_path):
    from ironbird._version import __version__

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0 and capsys.readouterr().out.strip() == f"ironbird {__version__}"
    for argv in (["scenarios", "--json"], ["dynamics", "--json"], ["simulate", "position_loop", "--json"]):
        code, out, _ = run(capsys, *argv)
        assert code == 0 and json.loads(out)["ironbird_version"] == __version__, argv
    code, out, _ = run(capsys, "scenarios", "--json")
    assert {s["name"] for s in json.loads(out)["scenarios"]} == set(builtin_names())


def test_results_on_stdout_messages_on_stderr_and_quiet(capsys, tmp_path):
    path = tmp_path / "r.csv"
    code, out, err = run(capsys, "simulate", "position_loop", "--out", str(path))
    assert code == 0 and out.startswith("position_loop: 0.6 s simulated") and "wrote" not in out
    assert err.strip() == f"ironbird: wrote {path}"
    code, out2, err = run(capsys, "-q", "simulate", "position_loop", "--out", str(path))
    assert code == 0 and err == "" and out2.splitlines()[1:] == out.splitlines()[1:]


@pytest.mark.parametrize(
    ("argv", "says"),
    [
        (["--out", "x.xlsx"], "--out: file: unsupported file type '.xlsx'"),
        (["--plot", "x.jpg"], "--plot: file: unsupported file type '.jpg'"),
        (["--out", "no/such/folder/x.parquet"], "--out: folder: the folder does not exist"),
        (["--signals", "rod_positon_m"], "did you mean 'rod_position_m'"),
    ],
)
def test_bad_outputs_fail_before_running(capsys, tmp_path, monkeypatch, argv, says):
    import ironbird.sim.simulate as S

    monkeypatch.chdir(tmp_path)

    def must_not_run(*a, **k):
        raise AssertionError("simulated before the output check")

    monkeypatch.setattr(S, "simulate_stream", must_not_run)
    code, out, err = run(capsys, "simulate", "position_loop", *argv)
    assert code == 2 and out == "" and says in err
    assert list(tmp_path.iterdir()) == []  # no folder made, no file


def test_a_record_rate_that_does_not_divide_the_step_rate(capsys, tmp_path):
    out = tmp_path / "x.parquet"
    code, text, err = run(capsys, "simulate", "position_loop", "--record-rate", "700", "--out", str(out))
    assert code == 2 and text == "" and not out.exists()
    assert "--record-rate: record_rate_hz: must divide the step rate 12000 Hz; got 700.0 Hz" in err


def test_plot_format_follows_the_suffix(capsys, tmp_path):
    svg, pdf = tmp_path / "p.svg", tmp_path / "p.pdf"
    assert run(capsys, "simulate", "position_loop", "--plot", str(svg))[0] == 0
    assert run(capsys, "simulate", "position_loop", "--plot", str(pdf))[0] == 0
    assert b"<svg" in svg.read_bytes()[:400] and pdf.read_bytes()[:5] == b"%PDF-"


def test_record_rate_and_signals(capsys, tmp_path):
    from ironbird.io import read_parquet

    path = tmp_path / "d.parquet"
    code, out, _ = run(
        capsys, "simulate", "position_loop", "--record-rate", "1000",
        "--signals", "rod_position_m,input_mode", "--out", str(path),
    )  # fmt: skip
    assert code == 0 and "recorded 2 signals at 1000 Hz (every 12th step" in out
    rec = read_parquet(path)
    assert rec.names == ("rod_position_m", "input_mode") and len(rec) == 600
    assert rec["rod_position_m"][-1] == pytest.approx(0.0005, abs=5e-6)
    from ironbird.core.layout import MODE_POSITION

    assert set(rec["input_mode"]) == {float(MODE_POSITION)}  # sampled, never filtered


def test_plots_of_long_records_keep_the_envelope_not_every_record():
    from ironbird.cli import PLOT_POINTS, _envelope, _plot_bucket

    assert _plot_bucket(PLOT_POINTS, 1000) == 1  # short records: every sample
    b = _plot_bucket(3_600_000, 1000)  # 1 h at 1 kHz in chunks of 1000 records
    assert 1000 % b == 0 and 2 * 3_600_000 / b <= PLOT_POINTS
    rng = np.random.default_rng(3)
    t = np.arange(1001) * 1e-3
    v = rng.normal(size=t.size)
    tt, out = _envelope(t, {"v": v}, 10)
    assert tt.size == out["v"].size == 2 * 100 + 1 and np.all(np.diff(tt) > 0)
    np.testing.assert_array_equal(out["v"][0:2], [v[:10].min(), v[:10].max()])
    assert out["v"].min() == v.min() and out["v"].max() == v.max()  # no peak is lost
    assert out["v"][-1] == v[-1]  # a last bucket of one record: one point
