"""``ironbird phm baseline --benchmark DIR``: physics features + scikit-learn, scored.

1. Features (:mod:`ironbird.phm.features`) on windows of every unit's inputs (plus the manoeuvre,
   which the operator knows: one-hot of the scenario).
2. Two random forests on the windows: a detector (healthy or not) and a diagnoser (the 8
   classes); training windows are those of the train units that lie wholly before the onset
   (healthy) or wholly after it (the fault class).  The detector leaves out the units of the
   classes no feature separates from healthy on the train split (step 6: REBCKL; labelled
   faulty, their healthy-looking windows only teach it to alarm on healthy units) and the
   incipient units (inside the unit-to-unit spread of healthy ones).
3. Unit decisions: a unit is *detected* at the end of the second consecutive window whose
   detector's fault probability exceeds ``tau``; ``tau`` comes from the validation split
   (:func:`detection_threshold`: the middle of the gap between its largest healthy unit score
   and the next above-incipient faulty one).  The class is the argmax of the diagnoser's summed
   fault-class probabilities of the windows from the detection on; an undetected unit is
   ``healthy``.
4. Severity: one gradient-boosting regressor per fault class on the post-onset windows of the
   train units (target: the true severity at the window end); a unit's severity is the mean
   prediction of its last two windows, with the regressor of its predicted class.
5. Prognosis (EMDMD, EMTTS, MTBCKL, REBCKL): from the detection on, a causal least-squares line
   through the window severity estimates gives at each window end ``t`` the RUL to the
   benchmark's threshold (``(thr - s(t)) / slope``) with a +-2 sigma slope interval.

6. Observability: for every fault class, the largest standardised difference of any feature
   between its post-onset training windows and the healthy ones of the same manoeuvre; below
   1 sigma the general detector leaves the class out and a dedicated detector per manoeuvre
   (:func:`dedicated_detectors`) takes it, kept only where it catches the validation units
   (:func:`separates`); where it does not, the class is reported unobservable on that manoeuvre
   (with the physics, and for REBCKL the check of the sensor that would reveal it).  The scorer
   reports the diagnosis with and without the units of ``channels.UNOBSERVABLE``; the baseline
   flags a contradiction between the two.

Needs scikit-learn (``pip install 'ironbird[phm]'``).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from ironbird.errors import InputError
from ironbird.phm.channels import UNOBSERVABLE
from ironbird.phm.features import FEATURES, unit_features
from ironbird.phm.make import load_manifest
from ironbird.phm.score import CLASSES, load_units, score

WINDOW_S = 0.5
HOP_S = 0.125
CONSECUTIVE = 2  # windows over the threshold that make a detection
MIN_EVIDENCE = 2  # validation units of a class a dedicated detector must catch to be kept


def _need_sklearn():
    try:
        import sklearn  # noqa: F401
    except ImportError:
        raise InputError(
            "ironbird phm baseline", "scikit-learn", "not installed", allowed="pip install 'ironbird[phm]'"
        ) from None


def _read(path: Path):
    import pyarrow.parquet as pq

    return pq.read_table(path).to_pandas()


def extract(bench: Path, units: list[dict], scenarios: list[str], stream=None, progress=True) -> dict:
    """unit id -> (window start times, window end times, feature matrix with scenario one-hot)."""
    manifest = load_manifest(bench)
    rate = manifest["record_rate_hz"]
    out = {}
    t0 = time.perf_counter()
    for k, u in enumerate(units):
        df = _read(bench / "inputs" / u["split"] / f"unit-{u['unit']}.parquet")
        ends, feats, starts = unit_features(df, rate, WINDOW_S, HOP_S)
        onehot = np.zeros((feats.shape[0], len(scenarios)))
        onehot[:, scenarios.index(u["scenario"])] = 1.0
        out[u["unit"]] = (starts, ends, np.hstack([feats, onehot]))
        if progress and (k + 1) % max(1, len(units) // 5) == 0:
            print(
                f"phm baseline: features of {k + 1}/{len(units)} units ({time.perf_counter() - t0:.0f} s)",
                file=stream or sys.stderr,
                flush=True,
            )
    return out


def _severity_at(bench: Path, u: dict, t: np.ndarray) -> np.ndarray:
    lab = _read(bench / "labels" / u["split"] / f"unit-{u['unit']}.parquet")
    return np.interp(t, lab["t_s"].to_numpy(), lab["severity"].to_numpy())


def training_set(bench: Path, units: list[dict], feats: dict):
    X, y, sev, _cls = [], [], [], []
    for u in units:
        starts, ends, F = feats[u["unit"]]
        if u["fault"] == "healthy":
            X.append(F)
            y += ["healthy"] * len(ends)
            sev.append(np.zeros(len(ends)))
            continue
        on = u["onset_s"]
        pre = ends < on
        post = starts >= on
        s = _severity_at(bench, u, ends)
        X.append(F[pre])
        y += ["healthy"] * int(pre.sum())
        sev.append(np.zeros(int(pre.sum())))
        X.append(F[post])
        y += [u["fault"]] * int(post.sum())
        sev.append(s[post])
    return np.vstack(X), np.array(y), np.concatenate(sev)


def decide(
    p_fault: np.ndarray,
    proba: np.ndarray,
    classes: list[str],
    ends: np.ndarray,
    tau: float,
    consecutive: int = CONSECUTIVE,
):
    """(detected, detection time, class, first window of the detection) of one unit: the
    detector's fault probability ``p_fault`` over ``tau`` in ``consecutive`` windows in a row;
    the class is the argmax of the diagnoser's summed fault-class probabilities from there on."""
    h = classes.index("healthy")
    run = 0
    for k in range(len(p_fault)):
        run = run + 1 if p_fault[k] > tau else 0
        if run >= consecutive:
            k0 = k - consecutive + 1
            tot = proba[k0:].sum(axis=0)
            tot[h] = -1.0
            return True, float(ends[k]), classes[int(np.argmax(tot))], k0
    return False, None, "healthy", None


def unit_score(p_fault: np.ndarray, consecutive: int = CONSECUTIVE) -> float:
    """The largest fault probability a unit holds over ``consecutive`` windows in a row: it is
    detected by :func:`decide` exactly when this exceeds ``tau``."""
    if len(p_fault) < consecutive:
        return float(np.max(p_fault)) if len(p_fault) else 0.0
    return float(np.max(np.min(np.lib.stride_tricks.sliding_window_view(p_fault, consecutive), axis=1)))


def detection_threshold(healthy: list[float], faulty: list[float]) -> float:
    """The detection threshold from the validation split's unit scores (:func:`unit_score`): the
    midpoint of the gap above the largest healthy score, up to the next score of an
    above-incipient faulty unit of an observable class (the maximum-margin cut: the largest
    healthy score of 18 validation units is a poor bound on the next healthy unit's, so the cut
    keeps as much room above it as the faults leave); the largest healthy score plus 0.05 when
    no faulty score lies above it, and at least 0.5."""
    h = max(healthy) if healthy else 0.5
    above = [f for f in faulty if f > h]
    tau = 0.5 * (h + min(above)) if above else h + 0.05
    return float(max(0.5, min(tau, 0.999)))


def separates(healthy: list[float], faulty: list[float]) -> tuple[bool, float | None]:
    """(whether a detector with these validation unit scores is kept, its threshold): at least
    :data:`MIN_EVIDENCE` faulty units, every one above every healthy one and above the
    :func:`detection_threshold` (which is at least 0.5)."""
    if not healthy or not faulty:
        return False, None
    tau = detection_threshold(healthy, faulty)
    return len(faulty) >= MIN_EVIDENCE and min(faulty) > max(max(healthy), tau), tau


def dedicated_detectors(bench, train, val, feats, unseen, scen, seed) -> dict:
    """(class, manoeuvre) -> a detector of that class alone for each class the general detector
    leaves out: a random forest of the class's post-onset windows against the healthy windows of
    the train units of that manoeuvre.  It is kept when it separates the validation units of the
    manoeuvre -- at least :data:`MIN_EVIDENCE` above-incipient units of the class, each scoring
    (:func:`unit_score`) above every healthy one and above its threshold, the middle of that gap
    (:func:`detection_threshold`); otherwise ``model`` is None and the class is unobservable on
    that manoeuvre."""
    from sklearn.ensemble import RandomForestClassifier

    out: dict = {}
    for c in unseen:
        for sc in scen:
            tr = [
                u
                for u in train
                if u["scenario"] == sc
                and (u["fault"] == "healthy" or (u["fault"] == c and not u["incipient"]))
            ]
            if not any(u["fault"] == c for u in tr):
                continue
            X, y, _ = training_set(bench, tr, feats)
            m = RandomForestClassifier(
                n_estimators=300, min_samples_leaf=2, class_weight="balanced", random_state=seed, n_jobs=2
            )
            m.fit(X, y == c)
            vs = [u for u in val if u["scenario"] == sc]
            sh = [
                unit_score(m.predict_proba(feats[u["unit"]][2])[:, 1]) for u in vs if u["fault"] == "healthy"
            ]
            sf = [
                unit_score(m.predict_proba(feats[u["unit"]][2])[:, 1])
                for u in vs
                if u["fault"] == c and not u["incipient"]
            ]
            ok, tau = separates(sh, sf)
            out[(c, sc)] = {
                "model": m if ok else None,
                "tau": tau if ok else None,
                "validation_healthy_max": max(sh) if sh else None,
                "validation_fault_scores": sorted(sf),
                "separates_validation": ok,
            }
    return out


def rul_predictions(ts: np.ndarray, s: np.ndarray, thr: float, min_points: int = 3) -> list[list[float]]:
    """Causal RUL predictions: at each ``ts[k]`` a least-squares line through ``s[:k+1]``."""
    out = []
    for k in range(min_points - 1, len(ts)):
        t, y = ts[: k + 1], s[: k + 1]
        a = np.column_stack([t - t[-1], np.ones_like(t)])
        coef, _res, *_ = np.linalg.lstsq(a, y, rcond=None)
        slope, now = float(coef[0]), float(coef[1])
        n = len(t)
        resid = y - a @ coef
        sig = float(np.sqrt(np.sum(resid**2) / max(1, n - 2)))
        sxx = float(np.sum((t - t.mean()) ** 2)) or 1e-12
        s_slope = sig / np.sqrt(sxx)
        if slope <= 0:
            continue
        rul = max(0.0, (thr - now) / slope)
        hi_s, lo_s = slope + 2 * s_slope, max(slope - 2 * s_slope, 1e-12)
        out.append([float(ts[k]), rul, max(0.0, (thr - now) / hi_s), max(0.0, (thr - now) / lo_s)])
    return out


def _load_split_dead_zone(x: np.ndarray, ang: np.ndarray, force: np.ndarray) -> float | None:
    """Median of ``ang - fit(x)`` under a positive rod force minus under a negative one: the
    rod-end gap as seen by a surface-angle sensor that knows the load direction (None when the
    load never changes sign: the gap then stays closed on one face)."""
    a = np.column_stack([x, np.ones_like(x)])
    coef, *_ = np.linalg.lstsq(a, ang, rcond=None)
    r = ang - a @ coef
    pos, neg = force > 0, force < 0
    if pos.sum() < 20 or neg.sum() < 20:
        return None
    return float(np.median(r[pos]) - np.median(r[neg]))


def separation(X: np.ndarray, y: np.ndarray) -> dict:
    """Fault class -> (the largest standardised mean difference of any measured feature between
    its post-onset training windows and the healthy ones of the same manoeuvre, the largest over
    the manoeuvres; that feature).  Below 1 sigma the class is unobservable from the measured
    channels."""
    nf = len(FEATURES)
    scen = X[:, nf:]  # the manoeuvre one-hot: the features are compared within a manoeuvre
    out = {}
    for c in CLASSES[1:]:
        if not np.any(y == c):
            continue
        d = np.zeros(nf)
        for j in range(scen.shape[1]):
            inj = scen[:, j] > 0.5
            h, f = X[inj & (y == "healthy"), :nf], X[inj & (y == c), :nf]
            if len(h) < 2 or len(f) < 1:
                continue
            d = np.maximum(d, np.abs(f.mean(axis=0) - h.mean(axis=0)) / (h.std(axis=0) + 1e-12))
        k = int(np.argmax(d))
        out[c] = (float(d[k]), FEATURES[k])
    return out


def observability(bench: Path, units, sep: dict, res, dedicated: dict | None = None) -> dict:
    """For every fault class: its :func:`separation` from healthy on the train windows and its
    test recall; for a class of :data:`ironbird.phm.channels.UNOBSERVABLE` the physics and the
    revealing sensor, and for REBCKL also what the measured LVDT sees of the gap (LVDT minus the
    true rod position) and the check with the sensor that would reveal it, the truth channels
    standing in for it: the surface angle against the rod position, split by the sign of the
    rod force."""
    out = {}
    rec = res["diagnosis"]["above_incipient"]["per_class_recall"]
    for c, (dk, fk) in sep.items():
        entry = {
            "test_recall_above_incipient": rec.get(c),
            "max_standardised_difference": dk,
            "most_different_feature": fk,
        }
        if c in UNOBSERVABLE:
            entry["unobservable_on"], entry["physics"], entry["revealing_sensor"] = UNOBSERVABLE[c]
        if c == "REBCKL":
            per: dict = {}
            lvdt_err = []
            wear_at_rev: dict = {}
            for u in units:
                if u["split"] != "test" or u["fault"] not in ("healthy", c):
                    continue
                lab = _read(bench / "labels" / u["split"] / f"unit-{u['unit']}.parquet")
                inp = _read(bench / "inputs" / u["split"] / f"unit-{u['unit']}.parquet")
                t = lab["t_s"].to_numpy()
                sel = t >= (u["onset_s"] or 0.0) + 0.3
                x = lab["rod_position_m"].to_numpy()[sel]
                if u["fault"] == c:
                    lvdt_err.append(float(np.max(np.abs(inp["lvdt_rod_position_m"].to_numpy()[sel] - x))))
                force = lab["rod_force_n"].to_numpy()[sel]
                if u["fault"] == c:
                    # the wear at every change of sign of the rod force after the onset: the gap
                    # a load reversal could show
                    f_all, b_all = lab["rod_force_n"].to_numpy(), lab["backlash_m"].to_numpy()
                    flip = np.nonzero((np.diff(np.sign(f_all)) != 0) & (t[1:] >= u["onset_s"]))[0]
                    w = wear_at_rev.setdefault(u["scenario"], [])
                    w.append(float(b_all[flip + 1].max()) if flip.size else 0.0)
                dz = _load_split_dead_zone(x, lab["surface_angle_rad"].to_numpy()[sel], force)
                g = per.setdefault(u["scenario"], {"healthy": [], c: [], "one_sided_load_units": 0})
                if dz is None:
                    g["one_sided_load_units"] += 1
                else:
                    g[u["fault"]].append(dz)
            entry["lvdt_minus_true_rod_position_max_m"] = float(max(lvdt_err)) if lvdt_err else None
            entry["wear_at_load_reversals_after_onset_m"] = {
                sc: {"max": max(w), "final_wear_min": None} for sc, w in sorted(wear_at_rev.items())
            }
            for u in units:
                if u["split"] == "test" and u["fault"] == c:
                    g = entry["wear_at_load_reversals_after_onset_m"][u["scenario"]]
                    g["final_wear_min"] = min(g["final_wear_min"] or 1.0, u["severity_final"])
            entry["surface_sensor_dead_zone_rad"] = {
                sc: {
                    "healthy_range": [float(min(g["healthy"])), float(max(g["healthy"]))]
                    if g["healthy"]
                    else None,
                    "fault_range": [float(min(g[c])), float(max(g[c]))] if g[c] else None,
                    "units_with_a_one_sided_load": g["one_sided_load_units"],
                }
                for sc, g in sorted(per.items())
            }
        scen = sorted({u["scenario"] for u in units})
        blind = []
        if dk >= 1.0:
            entry["verdict"] = f"observable (largest feature difference from healthy {dk:.2f} sigma: {fk})"
        else:
            parts = []
            for sc in scen:
                d = (dedicated or {}).get((c, sc))
                if d is None:
                    continue
                entry.setdefault("dedicated_detector", {})[sc] = {k: v for k, v in d.items() if k != "model"}
                if d["separates_validation"]:
                    parts.append(
                        f"observable on {sc} by a dedicated detector (validation: every unit above "
                        f"{d['validation_healthy_max']:.2f}, the largest healthy score; "
                        f"threshold {d['tau']:.3f})"
                    )
                else:
                    blind.append(sc)
                    hm = d["validation_healthy_max"]
                    sf = d["validation_fault_scores"]
                    parts.append(
                        f"unobservable on {sc} (a dedicated detector does not catch its validation units: "
                        f"{len(sf)} unit(s), lowest score {min(sf or [0]):.2f}, largest healthy "
                        f"{hm if hm is not None else float('nan'):.2f}; it must catch at least "
                        f"{MIN_EVIDENCE} above the largest healthy score and above the threshold)"
                    )
            entry["verdict"] = (
                f"no single feature differs from healthy by 1 sigma ({dk:.2f}: {fk}); " + "; ".join(parts)
            )
        claimed = sorted(UNOBSERVABLE[c][0]) if c in UNOBSERVABLE else []
        entry["unobservable_on_by_the_data"] = blind
        if sorted(blind) != claimed:
            entry["verdict"] += (
                f"; CONTRADICTS ironbird.phm.channels.UNOBSERVABLE ({c} unobservable on "
                f"{', '.join(claimed) or 'no manoeuvre'}), which the scorer's observable-unit figures use"
            )
        out[c] = entry
    return out


def run_baseline(
    bench: str | Path, *, seed: int = 0, out: str | Path | None = None, progress=True, stream=None
):
    """Train on train, tune on validation, predict test; returns (predictions, scores)."""
    _need_sklearn()
    from sklearn.ensemble import GradientBoostingRegressor, RandomForestClassifier

    bench = Path(bench)
    manifest = load_manifest(bench)
    units = load_units(bench)
    scen = sorted({u["scenario"] for u in units})
    t0 = time.perf_counter()
    feats = extract(bench, units, scen, stream, progress)
    t_feat = time.perf_counter() - t0
    train = [u for u in units if u["split"] == "train"]
    val = [u for u in units if u["split"] == "validation"]
    test = [u for u in units if u["split"] == "test"]
    X, y, sev = training_set(bench, train, feats)
    clf = RandomForestClassifier(
        n_estimators=300, min_samples_leaf=1, class_weight="balanced", random_state=seed, n_jobs=2
    )
    clf.fit(X, y)
    classes = list(clf.classes_)
    # the detector learns the faults it must find: not the windows of a class that no feature
    # separates from healthy on the train split (they only teach it to alarm on healthy-looking
    # windows), nor those of incipient units (inside the unit-to-unit spread of healthy ones)
    sep = separation(X, y)
    unseen = sorted(c for c, (dk, _f) in sep.items() if dk < 1.0)
    det_units = [
        u for u in train if u["fault"] not in unseen and not (u["fault"] != "healthy" and u["incipient"])
    ]
    Xd, yd, _ = training_set(bench, det_units, feats)
    det = RandomForestClassifier(
        n_estimators=300, min_samples_leaf=2, class_weight="balanced", random_state=seed, n_jobs=2
    )
    det.fit(Xd, yd != "healthy")
    val_scores = {u["unit"]: unit_score(det.predict_proba(feats[u["unit"]][2])[:, 1]) for u in val}
    tau = detection_threshold(
        [val_scores[u["unit"]] for u in val if u["fault"] == "healthy"],
        [val_scores[u["unit"]] for u in val if u["fault"] not in ["healthy", *unseen] and not u["incipient"]],
    )
    dedicated = dedicated_detectors(bench, train, val, feats, unseen, scen, seed)
    regs = {}
    for c in CLASSES[1:]:
        sel = y == c
        if sel.sum() >= 5:
            r = GradientBoostingRegressor(random_state=seed, n_estimators=200, max_depth=3)
            r.fit(X[sel], sev[sel])
            regs[c] = r
    thresholds = json.loads((bench / "labels" / "units.json").read_text())
    thr = {}
    for u in thresholds:
        if "prognosis" in u:
            thr[u["fault"]] = u["prognosis"]["threshold"]
    preds = {}
    for u in test:
        _starts, ends, F = feats[u["unit"]]
        p = clf.predict_proba(F)
        detected, td, c, k0 = decide(det.predict_proba(F)[:, 1], p, classes, ends, tau)
        for (cls, sc), d in dedicated.items():
            if detected or sc != u["scenario"] or d["model"] is None:
                continue
            # the general detector left the unit alone: the dedicated one of this manoeuvre
            got, td_c, _c, k0_c = decide(d["model"].predict_proba(F)[:, 1], p, classes, ends, d["tau"])
            if got:
                detected, td, c, k0 = True, td_c, cls, k0_c
        entry = {"detected": detected, "detection_time_s": td, "fault": c}
        if c in regs:
            s_hat = regs[c].predict(F)
            entry["severity"] = float(np.mean(s_hat[-2:]))
            if c in thr and k0 is not None:
                entry["rul"] = rul_predictions(ends[k0:], s_hat[k0:], thr[c])
        elif c == "MBDO":
            entry["severity"] = 1.0
        else:
            entry["severity"] = 0.0
        preds[u["unit"]] = entry
    pred = {
        "benchmark": manifest["name"],
        "version": manifest["version"],
        "benchmark_digest": manifest["benchmark_digest"],
        "split": "test",
        "method": "ironbird physics-feature baseline (random forest + gradient boosting)",
        "units": preds,
    }
    res = score(pred, bench)
    res["baseline"] = {
        "tau": tau,
        "detector_without": unseen,
        "dedicated_detectors": {
            f"{c} on {sc}": {k: v for k, v in d.items() if k != "model"} for (c, sc), d in dedicated.items()
        },
        "validation_scores": {
            "healthy_max": max(val_scores[u["unit"]] for u in val if u["fault"] == "healthy"),
            "faulty_above_incipient_observable": sorted(
                val_scores[u["unit"]]
                for u in val
                if u["fault"] not in ["healthy", *unseen] and not u["incipient"]
            ),
        },
        "train_windows": int(len(y)),
        "features": list(FEATURES) + [f"scenario={s}" for s in scen],
        "feature_importance": dict(
            sorted(
                zip(list(FEATURES) + [f"scenario={s}" for s in scen], clf.feature_importances_.tolist()),
                key=lambda kv: -kv[1],
            )[:15]
        ),
        "feature_wall_s": round(t_feat, 2),
        "wall_s": round(time.perf_counter() - t0, 2),
    }
    res["observability"] = observability(bench, units, sep, res, dedicated)
    if out is not None:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "predictions.json").write_text(json.dumps(pred, indent=1) + "\n")
        (out / "scores.json").write_text(json.dumps(res, indent=1, default=float) + "\n")
    return pred, res
