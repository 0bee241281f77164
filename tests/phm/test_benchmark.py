"""The PHM benchmark: generation (inputs hold only measured channels, labels the truths, splits by
unit, manifest hashes), the scorer's refusals and its metrics on hand-computed cases."""

import json
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from ironbird.core.physics.sensors import prbs_next
from ironbird.errors import InputError
from ironbird.phm import channels as CH
from ironbird.phm.make import end_of_life, make_benchmark, verify
from ironbird.phm.score import confusion, macro_f1, prognosis_metrics, score
from ironbird.phm.spec import load_benchmark_spec
from ironbird.sim.batch import RECORDABLE

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "examples" / "benchmarks" / "tiny.toml"


def _mini_spec(tmp: Path) -> Path:
    """The tiny benchmark cut to 1 s runs and 3 units per class (12 units)."""
    text = (
        TINY.read_text()
        .replace("duration_s = 2.0", "duration_s = 1.0")
        .replace("runs_per_case = 4", "runs_per_case = 3")
    )
    p = tmp / "mini.toml"
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("phm")
    out = tmp / "bench"
    make_benchmark(_mini_spec(tmp), out, workers=0, progress=False)
    return out


def test_prbs_is_the_models_lfsr():
    reg = 12345
    ref = []
    for _ in range(200):
        reg, v = prbs_next(reg)
        ref.append(v)
    assert np.array_equal(CH.prbs_signs(12345, 200), ref)


def test_inputs_hold_only_measured_channels_and_labels_the_truths(bench):
    truth_names = set(CH.TRUTHS) | {
        "label_fault",
        "label_fault_active",
        "label_severity",
        "fault",
        "fault_active",
        "severity",
    }
    units = json.loads((bench / "labels" / "units.json").read_text())
    for u in units[:6]:
        inp = pq.read_table(bench / "inputs" / u["split"] / f"unit-{u['unit']}.parquet")
        lab = pq.read_table(bench / "labels" / u["split"] / f"unit-{u['unit']}.parquet")
        cols = set(inp.column_names)
        assert cols == set(CH.INPUT_COLUMNS)
        assert not cols & truth_names
        assert not (cols - {"t_s"}) & set(RECORDABLE)  # no model output under its own name
        assert set(CH.TRUTHS) <= set(lab.column_names)
        # no input column is a copy of a truth (the sensors quantise and add noise)
        for c in cols - {"t_s", "position_command_m", "q_current_demand_a"}:
            x = inp.column(c).to_numpy()
            for t in CH.TRUTHS:
                assert not np.array_equal(x, lab.column(t).to_numpy()), (c, t)
        # the current sensors: quantised to their LSB, within +-(prbs + 1/2) LSB of the truth
        lsb = 2 * 50.0 / 2**12
        ia = inp.column("phase_current_a_a").to_numpy()
        assert np.allclose(ia / lsb, np.round(ia / lsb), atol=1e-6)


def test_splits_are_by_unit_and_every_file_is_hashed(bench):
    splits = json.loads((bench / "splits.json").read_text())
    ids = [u for s in splits.values() for u in s]
    assert len(ids) == len(set(ids)) == 12
    man = json.loads((bench / "manifest.json").read_text())
    assert man["units"] == 12 and man["version"] == "1" and len(man["benchmark_digest"]) == 64
    assert len([f for f in man["files"] if f.startswith("inputs/")]) == 12
    assert verify(bench) == []
    units = json.loads((bench / "labels" / "units.json").read_text())
    for u in units:
        assert u["unit"] in splits[u["split"]]
        if u["fault"] != "healthy":
            assert u["growth_law"]["onset_s"] == u["onset_s"]


def test_a_changed_file_fails_verification(bench, tmp_path):
    copy = tmp_path / "b"
    shutil.copytree(bench, copy)
    f = next((copy / "inputs").rglob("*.parquet"))
    f.write_bytes(f.read_bytes()[:-10] + b"0123456789")
    assert verify(copy) == [str(f.relative_to(copy))]


def test_labels_carry_the_severity_and_the_exact_emdmd_end_of_life(bench):
    units = json.loads((bench / "labels" / "units.json").read_text())
    u = next(u for u in units if u["fault"] == "EMDMD")
    lab = pq.read_table(bench / "labels" / u["split"] / f"unit-{u['unit']}.parquet").to_pandas()
    law = u["growth_law"]
    t = lab["t_s"].to_numpy()
    on = t >= u["onset_s"]
    # severity = s0 + rate (t_frame - onset): within one 2 ms frame of growth of the law
    expect = law["s0"] + law["rate_per_s"] * (t[on] - u["onset_s"])
    assert np.max(np.abs(lab["severity"].to_numpy()[on] - expect)) <= law["rate_per_s"] * 2e-3 + 1e-12
    assert np.all(lab["severity"].to_numpy()[~on] == 0.0)
    # s0 0.08 + 0.05/s: the 0.2 threshold after 2.4 s (past the 1 s record: from the law)
    assert u["prognosis"]["source"] == "law"
    assert u["prognosis"]["t_eol_s"] == pytest.approx(u["onset_s"] + (0.2 - 0.08) / 0.05)


def test_end_of_life_inside_the_record_is_interpolated():
    t = np.arange(10) * 0.1
    sev = np.clip(t - 0.2, 0, None)  # reaches 0.35 at t = 0.55
    law = {"onset_s": 0.2, "b_max_m": 1.0}
    assert end_of_life(law, "MTBCKL", 0.35, t, sev, {})[0] == pytest.approx(0.55)
    # beyond the record: the mean wear rate since the onset (1 per s) continues
    t_eol, src = end_of_life(law, "MTBCKL", 1.0, t, sev, {})
    assert src == "law" and t_eol == pytest.approx(0.9 + (1.0 - 0.7) / 1.0)
    assert end_of_life(law, "MTBCKL", 2.0, t, sev, {}) == (None, "never")  # above b_max


def _perfect(bench, **over):
    man = json.loads((bench / "manifest.json").read_text())
    units = json.loads((bench / "labels" / "units.json").read_text())
    preds = {}
    for u in units:
        if u["split"] != "test":
            continue
        p = {"fault": u["fault"], "detected": u["fault"] != "healthy", "severity": u["severity_final"]}
        if u["fault"] != "healthy":
            p["detection_time_s"] = u["onset_s"] + 0.1
        pg = u.get("prognosis")
        if pg and pg["t_eol_s"] is not None:
            p["rul"] = [[t, pg["t_eol_s"] - t, 0, 0] for t in np.arange(u["onset_s"], u["duration_s"], 0.1)]
        preds[u["unit"]] = p
    doc = {
        "benchmark": man["name"],
        "version": man["version"],
        "benchmark_digest": man["benchmark_digest"],
        "split": "test",
        "units": preds,
    }
    doc.update(over)
    return doc


def test_perfect_predictions_score_perfectly(bench):
    r = score(_perfect(bench), bench)
    assert r["detection"]["false_alarms"] == 0 and r["detection"]["detection_rate"] == 1.0
    assert r["detection"]["delay_s"]["mean"] == pytest.approx(0.1)
    assert r["diagnosis"]["all"]["accuracy"] == 1.0 and r["diagnosis"]["all"]["macro_f1"] == 1.0
    assert all(s["mae"] == 0.0 for s in r["severity"].values())
    for p in r["prognosis"].values():
        assert p["rmse_s"] == pytest.approx(0.0, abs=1e-9)
        assert p["prognostic_horizon_rel_mean"] > 0.99


def test_the_scorer_refuses_another_version_digest_or_missing_units(bench):
    with pytest.raises(InputError, match="another benchmark"):
        score(_perfect(bench, version="2"), bench)
    with pytest.raises(InputError, match="another build"):
        score(_perfect(bench, benchmark_digest="0" * 64), bench)
    doc = _perfect(bench)
    gone = sorted(doc["units"])[0]
    del doc["units"][gone]
    with pytest.raises(InputError, match=f"have no prediction.*{gone}"):
        score(doc, bench)
    doc = _perfect(bench)
    doc["units"][gone]["fault"] = "BROKEN"
    with pytest.raises(InputError, match="unknown class"):
        score(doc, bench)


def test_macro_f1_and_confusion_by_hand():
    truth = ["healthy", "healthy", "EMDMD", "EMDMD"]
    pred = ["healthy", "EMDMD", "EMDMD", "EMDMD"]
    m = confusion(truth, pred)
    assert m[0, 0] == 1 and m[0, 1] == 1 and m[1, 1] == 2
    # healthy: p = 1, r = 1/2 -> 2/3; EMDMD: p = 2/3, r = 1 -> 4/5
    assert macro_f1(m) == pytest.approx((2 / 3 + 4 / 5) / 2)


def test_alpha_lambda_and_prognostic_horizon_by_hand():
    u = {
        "unit": "x",
        "fault": "EMDMD",
        "onset_s": 0.0,
        "duration_s": 10.0,
        "prognosis": {"t_eol_s": 10.0, "threshold": 0.2},
    }
    ts = np.arange(0.0, 10.0, 1.0)
    true = 10.0 - ts
    # wrong by 3 s until t = 4, then exact: PH = 10 - 4 = 6 s (alpha 0.2 x life 10 s = 2 s bound)
    rul = [[t, r + (3.0 if t < 4 else 0.0)] for t, r in zip(ts, true)]
    r = prognosis_metrics([u], {"x": {"rul": rul}})["EMDMD"]
    assert r["prognostic_horizon_s_mean"] == pytest.approx(6.0)
    assert r["alpha_lambda"]["accuracy"] == 1.0  # at t_lambda = 5 s: exact
    assert r["rmse_s"] == pytest.approx(np.sqrt(4 * 9 / 10))


def test_bad_benchmark_specs_name_the_key(tmp_path):
    text = TINY.read_text()
    cases = {
        'version = "1"': ('version = ""', "benchmark.version"),
        "split_seed = 3": ("split_sed = 3", "did you mean"),
        "test = 0.25 }": ("test = 0.5 }", "add up to 1"),
        "EMDMD = 0.2\n": ("EMSE = 0.2\n", "benchmark.prognosis.EMSE"),
    }
    for old, (new, msg) in cases.items():
        p = tmp_path / "bad.toml"
        p.write_text(text.replace(old, new, 1))
        with pytest.raises(InputError, match=msg):
            load_benchmark_spec(p, tmp_path / "out")


def test_the_score_command_refuses_another_version_clearly(bench, tmp_path, capsys):
    from ironbird.cli import main

    p = tmp_path / "pred.json"
    p.write_text(json.dumps(_perfect(bench, version="0")))
    assert main(["phm", "score", str(p), "--benchmark", str(bench)]) == 2
    err = capsys.readouterr().err
    assert "predictions are for another benchmark; got 'tiny version 0'; allowed: tiny version 1" in err
    p.write_text(json.dumps(_perfect(bench)))
    assert main(["phm", "score", str(p), "--benchmark", str(bench)]) == 0
    assert "macro-F1 1.000" in capsys.readouterr().out
    assert main(["phm", "verify", "--benchmark", str(bench)]) == 0


def test_the_progpy_model_grows_by_ironbirds_laws():
    pytest.importorskip("progpy")
    from ironbird.core.physics.faults import tts_growth_rate
    from ironbird.phm.progpy_model import EMAWear

    m = EMAWear(T_ref_k=298.15, Ea_ev=0.9)
    x = m.StateContainer(
        {
            "backlash_m": 1e-4,
            "backlash_rate_m_s": 2e-5,
            "shorted_fraction": 0.05,
            "tts_k_ref_per_s": 0.03,
            "magnet": 0.1,
            "magnet_rate_per_s": 0.05,
        }
    )
    for tw in (280.0, 298.15, 330.0):
        d = m.dx(x, m.InputContainer({"winding_temperature_k": tw}))
        assert d["shorted_fraction"] == pytest.approx(tts_growth_rate(tw, 0.03, 0.9, 298.15), rel=1e-12)
        assert d["backlash_m"] == 2e-5 and d["magnet"] == 0.05 and d["backlash_rate_m_s"] == 0.0
    full = m.StateContainer({**dict(x), "shorted_fraction": 0.3, "backlash_m": 0.002})
    d = m.dx(full, m.InputContainer({"winding_temperature_k": 300.0}))
    assert d["shorted_fraction"] == 0.0 and d["backlash_m"] == 0.0  # W_max, b_max: growth stops
    assert m.threshold_met(m.StateContainer({**dict(x), "backlash_m": 3e-4}))["backlash_eol"]
    assert m.event_state(x)["backlash_eol"] == pytest.approx(0.5)


def test_the_detection_threshold_is_the_middle_of_the_validation_gap():
    from ironbird.phm.baseline import detection_threshold, unit_score

    # healthy up to 0.6, the faults from 0.8 (0.55 lies below the healthy maximum): the middle
    assert detection_threshold([0.2, 0.6, 0.4], [0.55, 0.9, 0.8]) == pytest.approx(0.7)
    assert detection_threshold([0.2, 0.7], [0.3]) == pytest.approx(0.75)  # no fault above: +0.05
    assert detection_threshold([0.1], [0.2]) == 0.5  # never below 0.5
    # a dedicated detector is kept only when it catches >= 2 validation units above the threshold
    from ironbird.phm.baseline import separates

    assert separates([0.2, 0.46], [0.64, 0.66, 0.79]) == (True, pytest.approx(0.55))
    assert separates([0.41], [0.48])[0] is False  # one unit, and below the 0.5 floor
    assert separates([0.2, 0.3], [0.45, 0.9])[0] is False  # 0.45 < 0.5
    assert separates([0.2, 0.7], [0.6, 0.9])[0] is False  # a healthy unit above a faulty one
    assert separates([], [0.9, 0.9]) == (False, None)
    # the score is the largest probability held over 2 windows in a row: one spike does not count
    assert unit_score(np.array([0.1, 0.9, 0.2, 0.6, 0.7, 0.3])) == pytest.approx(0.6)
    assert unit_score(np.array([0.4])) == pytest.approx(0.4)


def test_the_diagnosis_is_also_scored_without_the_unobservable_classes_named_so():
    from ironbird.phm.channels import UNOBSERVABLE
    from ironbird.phm.score import diagnosis, report_text

    assert set(UNOBSERVABLE) == {"REBCKL"} and UNOBSERVABLE["REBCKL"][0] == ("flight_profile",)
    assert all(len(t) > 80 for t in UNOBSERVABLE["REBCKL"][1:])  # the physics and the sensor
    fp, bit = "flight_profile", "tet_sequence"
    units = [
        {"unit": "h1", "fault": "healthy", "incipient": False, "scenario": fp},
        {"unit": "h2", "fault": "healthy", "incipient": False, "scenario": bit},
        {"unit": "e1", "fault": "EMDMD", "incipient": False, "scenario": fp},
        {"unit": "e2", "fault": "EMDMD", "incipient": True, "scenario": fp},
        {"unit": "r1", "fault": "REBCKL", "incipient": False, "scenario": fp},
        {"unit": "r2", "fault": "REBCKL", "incipient": False, "scenario": bit},
    ]
    pred = {"h1": "healthy", "h2": "REBCKL", "e1": "EMDMD", "e2": "healthy", "r1": "healthy", "r2": "REBCKL"}
    d = diagnosis(units, {k: {"fault": v} for k, v in pred.items()})
    g = d["above_incipient_observable"]
    assert g["without"] == ["REBCKL on flight_profile"] and g["units"] == 4
    # without the flight-profile REBCKL unit: healthy 1 of 2 right, nothing else called healthy
    # -> F1 2/3; EMDMD 1; REBCKL p 1/2 r 1 -> 2/3 (the healthy unit called REBCKL still counts)
    assert g["f1"] == {"healthy": pytest.approx(2 / 3), "EMDMD": 1.0, "REBCKL": pytest.approx(2 / 3)}
    assert g["macro_f1"] == pytest.approx((2 / 3 + 1 + 2 / 3) / 3)
    # over every unit above incipient the flight-profile REBCKL unit (called healthy) counts:
    # healthy p 1/2 r 1/2, REBCKL p 1/2 r 1/2
    assert d["above_incipient"]["f1"] == {"healthy": 0.5, "EMDMD": 1.0, "REBCKL": 0.5}
    res = {
        "benchmark": "b",
        "version": "1",
        "split": "test",
        "units": 6,
        "detection": {
            "false_alarms": 0,
            "healthy_units": 2,
            "false_alarm_rate": 0.0,
            "false_alarm_rate_upper95": 0.78,
            "detection_rate": 1.0,
            "early_detections": 0,
            "delay_s": {"mean": 0.1, "median": 0.1},
            "by_severity": {},
        },
        "diagnosis": d,
        "severity": {},
        "prognosis": {},
    }
    text = report_text(res)
    assert "diagnosis (above_incipient, 5 units): accuracy 0.600, macro-F1 0.667" in text
    assert (
        "diagnosis (above_incipient, without REBCKL on flight_profile: unobservable from the inputs, "
        "4 units): accuracy 0.750, macro-F1 0.778"
    ) in text
