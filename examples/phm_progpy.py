"""ProgPy on ironbird: an unscented Kalman filter estimates the wear of EMAs from measured health
features, and ProgPy's unscented-transform predictor gives the remaining useful life.

    python examples/phm_progpy.py [OUT_DIR] [BENCHMARK_DIR]

Makes the tiny benchmark (examples/benchmarks/tiny.toml, ~30 s) unless BENCHMARK_DIR is given,
calibrates the EMAWear model's feature gains on its train split (true wear vs feature), tracks
every test unit of a growing fault (MTBCKL, EMTTS, EMDMD) with ProgPy's UKF and predicts its RUL
to the benchmark's threshold with ProgPy's predictor, then scores the predictions with the
benchmark's prognosis metrics (RMSE, alpha-lambda, prognostic horizon).  Needs ironbird[phm].
"""

import json
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from ironbird.phm.features import FEATURES, unit_features
from ironbird.phm.make import load_manifest, make_benchmark
from ironbird.phm.progpy_model import FEATURE_OF, STATE_OF, EMAWear, calibrate, track_unit
from ironbird.phm.score import load_units, prognosis_metrics

ROOT = Path(__file__).resolve().parent
#: the growing faults the measured features observe (REBCKL is not: docs/phm.md, "Unobservable")
TRACKED = ("MTBCKL", "EMTTS", "EMDMD")


def main():
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("phm_progpy_out")
    bench = Path(sys.argv[2]) if len(sys.argv) > 2 else out / "tiny_benchmark"
    if not (bench / "manifest.json").exists():
        make_benchmark(ROOT / "benchmarks" / "tiny.toml", bench, workers=2, progress=False)
    rate = load_manifest(bench)["record_rate_hz"]
    units = load_units(bench)

    def read(kind, u):
        return pq.read_table(bench / kind / u["split"] / f"unit-{u['unit']}.parquet").to_pandas()

    def windows_of(u):
        inp = read("inputs", u)
        ends, F, _starts = unit_features(inp, rate, 0.5, 0.125)
        temp = np.interp(ends, inp["t_s"], inp["winding_temp_sensor_k"])
        return ends, {f: F[:, FEATURES.index(f)] for f in FEATURE_OF.values()}, temp

    # calibration on the train split: each health feature against its true wear state
    samples = {f: ([], []) for f in FEATURE_OF.values()}
    for u in units:
        if u["split"] != "train" or u["fault"] not in ("healthy", *TRACKED):
            continue
        ends, feats, _ = windows_of(u)
        sev = np.interp(ends, *read("labels", u)[["t_s", "severity"]].to_numpy().T)
        for state, feat in FEATURE_OF.items():
            own = u["fault"] != "healthy" and STATE_OF[u["fault"]] == state
            samples[feat][0].extend(sev if own else np.zeros_like(sev))
            samples[feat][1].extend(feats[feat])
    gains, offsets, sd = calibrate({f: (np.array(s), np.array(v)) for f, (s, v) in samples.items()})
    law = next(u["growth_law"] for u in units if u["fault"] == "EMTTS")
    thr = {STATE_OF[u["fault"]]: u["prognosis"]["threshold"] for u in units if "prognosis" in u}
    model = EMAWear(
        gains=gains,
        offsets=offsets,
        thresholds=thr,
        T_ref_k=law["T_ref_k"],
        Ea_ev=law["Ea_ev"],
        W_max=law["W_max"],
    )
    print("calibrated gains:", {k: f"{v:.4g}" for k, v in gains.items()})

    # track and predict every test unit of a growing fault (from its onset: diagnosis is given)
    preds, test = {}, []
    for u in units:
        if u["split"] != "test" or u["fault"] not in TRACKED or u.get("prognosis", {}).get("t_eol_s") is None:
            continue
        state = STATE_OF[u["fault"]]
        ends, feats, temp = windows_of(u)
        rul, means = track_unit(
            model, ends, temp, feats, state, u["onset_s"] + 0.25, sd, horizon_s=60.0, predict_every=2
        )
        truth = u["prognosis"]["t_eol_s"]
        print(
            f"unit {u['unit']} {u['fault']}: true end of life {truth:.2f} s; estimated {state} at the end "
            f"{means[-1][state]:.4g} (true {u['severity_final']:.4g}); RUL predictions "
            + ", ".join(
                f"t={t:.2f}: {r:.2f} [{lo:.2f}, {hi:.2f}] s (true {truth - t:.2f})"
                for t, r, lo, hi in rul[-3:]
            )
        )
        preds[u["unit"]] = {
            "fault": u["fault"],
            "detected": True,
            "detection_time_s": u["onset_s"],
            "rul": rul,
        }
        test.append(u)
    metrics = prognosis_metrics(test, preds)
    print(json.dumps(metrics, indent=1))
    out.mkdir(parents=True, exist_ok=True)
    (out / "progpy_prognosis.json").write_text(
        json.dumps({"metrics": metrics, "predictions": preds}, indent=1)
    )
    assert metrics, "no growing-fault test unit was scored"


if __name__ == "__main__":  # the campaign runs on worker processes (spawn)
    main()
