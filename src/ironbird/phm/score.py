"""``ironbird phm score PREDICTIONS --benchmark DIR``: the benchmark's metrics.

Predictions (JSON) name the benchmark they are for and give one entry per unit of the scored
split (``test`` by default)::

    {"benchmark": "small", "version": "1", "benchmark_digest": "<manifest benchmark_digest>",
     "split": "test",
     "units": {"000123": {"detected": true, "detection_time_s": 0.62, "fault": "EMTTS",
                          "severity": 0.07,
                          "rul": [[t_s, rul_s, lower_s, upper_s], ...]}, ...}}

``fault`` is one of the eight classes (``healthy`` and the seven failure modes); ``severity`` the
estimated severity at the end of the unit's record (label_severity unit of its class); ``rul``
(optional, the growing faults) remaining-useful-life predictions at record times ``t_s`` with an
optional uncertainty interval.  Metrics (``docs/phm.md``):

* detection: false-alarm rate (healthy units with ``detected``; with the Clopper-Pearson 95 %
  upper bound), detection rate per fault and grid severity, time to detection after the onset
  (a detection before the onset of a faulty unit counts as ``early``, not as a detection);
* diagnosis: accuracy, macro-F1, per-class F1 and the 8 x 8 confusion matrix (rows: truth), on
  all units, on the units above the incipient level (healthy units always count), and on those
  without the units the inputs cannot observe (``channels.UNOBSERVABLE``: REBCKL on the flight
  profile), named so;
* severity: MAE per fault between ``severity`` and the true severity at the end of the record;
* prognosis (units with a finite end of life ``t_eol_s``, predictions at ``onset <= t < t_eol``):
  RUL RMSE, alpha-lambda accuracy (alpha = 0.2, lambda = 0.5: the prediction nearest
  ``t_lambda = onset + lambda (t_eol - onset)`` lies within ``(1 +- alpha)`` of the true RUL;
  only units whose record reaches ``t_lambda``), and the prognostic horizon
  ``PH = t_eol - t_first`` where ``t_first`` starts the last unbroken run of predictions within
  ``+- alpha (t_eol - onset)`` of the true RUL (Saxena et al., 2010).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from ironbird.campaign.spec import FAULT_TYPES
from ironbird.errors import InputError
from ironbird.phm.channels import UNOBSERVABLE, unobservable
from ironbird.phm.make import load_manifest

CLASSES = FAULT_TYPES
ALPHA = 0.2
LAMBDA = 0.5


def load_units(bench: str | Path) -> list[dict]:
    return json.loads((Path(bench) / "labels" / "units.json").read_text())


def clopper_pearson_upper(k: int, n: int, conf: float = 0.95) -> float:
    """One-sided upper bound of a binomial proportion (k of n)."""
    if n == 0:
        return 1.0
    if k >= n:
        return 1.0
    from scipy.stats import beta

    return float(beta.ppf(conf, k + 1, n - k))


def confusion(truth: list[str], pred: list[str]) -> np.ndarray:
    idx = {c: i for i, c in enumerate(CLASSES)}
    m = np.zeros((len(CLASSES), len(CLASSES)), dtype=int)
    for t, p in zip(truth, pred):
        m[idx[t], idx[p]] += 1
    return m


def macro_f1(m: np.ndarray) -> float:
    """Mean F1 over the classes present in the truth (rows with units)."""
    f1 = []
    for i in range(m.shape[0]):
        tp = m[i, i]
        n_true = m[i].sum()
        n_pred = m[:, i].sum()
        if n_true == 0:
            continue
        p = tp / n_pred if n_pred else 0.0
        r = tp / n_true
        f1.append(0.0 if p + r == 0 else 2 * p * r / (p + r))
    return float(np.mean(f1)) if f1 else float("nan")


def f1_per_class(m: np.ndarray) -> dict:
    """Class -> F1 of the classes present in the truth of confusion matrix ``m``."""
    out = {}
    for i, c in enumerate(CLASSES):
        tp, n_true, n_pred = m[i, i], m[i].sum(), m[:, i].sum()
        if n_true == 0:
            continue
        p, r = (tp / n_pred if n_pred else 0.0), tp / n_true
        out[c] = float(0.0 if p + r == 0 else 2 * p * r / (p + r))
    return out


def diagnosis(us: list[dict], got: dict) -> dict:
    """Accuracy, macro-F1, per-class F1 and recall and the confusion matrix of the predicted
    classes ``got`` (unit id -> prediction) of the units ``us``: on ``all`` units, on those
    ``above_incipient`` (healthy units always count) and on those above incipient of the classes
    the inputs can observe (``above_incipient_observable``: the units of a class on a manoeuvre of
    :data:`ironbird.phm.channels.UNOBSERVABLE` are removed, predictions of that class elsewhere
    still count -- a healthy unit called REBCKL is an error -- and ``without`` names them)."""
    diag: dict = {}
    for name, sel in (
        ("all", us),
        ("above_incipient", [u for u in us if not u.get("incipient")]),
        (
            "above_incipient_observable",
            [u for u in us if not u.get("incipient") and not unobservable(u["fault"], u.get("scenario", ""))],
        ),
    ):
        m = confusion([u["fault"] for u in sel], [got[u["unit"]]["fault"] for u in sel])
        diag[name] = {
            "units": len(sel),
            "accuracy": float(np.trace(m) / max(1, m.sum())),
            "macro_f1": macro_f1(m),
            "confusion": m.tolist(),
            "f1": f1_per_class(m),
            "per_class_recall": {
                c: (float(m[i, i] / m[i].sum()) if m[i].sum() else None) for i, c in enumerate(CLASSES)
            },
        }
    diag["above_incipient_observable"]["without"] = [
        f"{c} on {', '.join(v[0])}" for c, v in sorted(UNOBSERVABLE.items())
    ]
    diag["classes"] = list(CLASSES)
    return diag


def check_predictions(pred: dict, manifest: dict, units: list[dict], source: str) -> tuple[str, dict]:
    """(split, per-unit predictions) after checking the benchmark identity and completeness."""
    for key in ("benchmark", "version", "units"):
        if key not in pred:
            raise InputError(
                source, key, "missing", allowed="benchmark, version, benchmark_digest, split, units"
            )
    if pred["benchmark"] != manifest["name"] or str(pred["version"]) != str(manifest["version"]):
        raise InputError(
            source,
            "benchmark/version",
            "predictions are for another benchmark",
            value=f"{pred['benchmark']} version {pred['version']}",
            allowed=f"{manifest['name']} version {manifest['version']}",
        )
    dg = pred.get("benchmark_digest")
    if dg is not None and dg != manifest["benchmark_digest"]:
        raise InputError(
            source,
            "benchmark_digest",
            "predictions are for another build of this benchmark (its spec changed)",
            value=dg,
            allowed=manifest["benchmark_digest"],
        )
    split = pred.get("split", "test")
    ids = sorted(u["unit"] for u in units if u["split"] == split)
    if not ids:
        raise InputError(
            source, "split", "no units in this split", value=split, allowed="train, validation, test"
        )
    got = pred["units"]
    if not isinstance(got, dict):
        raise InputError(source, "units", "must be a table unit id -> prediction", value=type(got).__name__)
    missing = [u for u in ids if u not in got]
    if missing:
        raise InputError(
            source,
            "units",
            f"{len(missing)} of the {len(ids)} {split} units have no prediction",
            value=", ".join(missing[:8]) + (" ..." if len(missing) > 8 else ""),
            allowed="one entry per unit of the split (splits.json)",
        )
    extra = [u for u in got if u not in ids]
    if extra:
        raise InputError(
            source, "units", f"{len(extra)} units are not in the {split} split", value=", ".join(extra[:8])
        )
    for uid in ids:
        p = got[uid]
        if not isinstance(p, dict) or p.get("fault") not in CLASSES:
            raise InputError(
                source,
                f"units.{uid}.fault",
                "missing or unknown class",
                value=p.get("fault") if isinstance(p, dict) else p,
                allowed=", ".join(CLASSES),
            )
    return split, got


def _grid_level(u: dict) -> str:
    vals = [v for k, v in sorted(u.get("case", {}).items()) if k.startswith("faults.")]
    return ", ".join(f"{k.split('.')[-1]}={v:g}" for k, v in sorted(u["case"].items())) if vals else "-"


def score(pred: dict, bench: str | Path, source: str = "predictions") -> dict:
    """Every metric of ``pred`` against the benchmark at ``bench`` (see the module docstring)."""
    manifest = load_manifest(bench)
    units = load_units(bench)
    split, got = check_predictions(pred, manifest, units, source)
    us = [u for u in units if u["split"] == split]
    res: dict = {
        "benchmark": manifest["name"],
        "version": manifest["version"],
        "split": split,
        "units": len(us),
    }
    # ---- detection
    healthy = [u for u in us if u["fault"] == "healthy"]
    fa = sum(1 for u in healthy if got[u["unit"]].get("detected"))
    det: dict = {
        "healthy_units": len(healthy),
        "false_alarms": fa,
        "false_alarm_rate": fa / len(healthy) if healthy else float("nan"),
        "false_alarm_rate_upper95": clopper_pearson_upper(fa, len(healthy)),
    }
    by_level: dict = {}
    delays = []
    early = 0
    for u in us:
        if u["fault"] == "healthy":
            continue
        p = got[u["unit"]]
        td = p.get("detection_time_s")
        ok = bool(p.get("detected")) and td is not None and td >= u["onset_s"]
        if p.get("detected") and td is not None and td < u["onset_s"]:
            early += 1
        key = f"{u['fault']} {_grid_level(u)}"
        c = by_level.setdefault(key, {"units": 0, "detected": 0, "severity_final_mean": 0.0})
        c["units"] += 1
        c["detected"] += int(ok)
        c["severity_final_mean"] += u["severity_final"]
        if ok:
            delays.append(td - u["onset_s"])
    for c in by_level.values():
        c["severity_final_mean"] /= c["units"]
        c["rate"] = c["detected"] / c["units"]
    faulty = [u for u in us if u["fault"] != "healthy"]
    det["detection_rate"] = sum(c["detected"] for c in by_level.values()) / max(1, len(faulty))
    det["early_detections"] = early
    det["by_severity"] = dict(sorted(by_level.items()))
    det["delay_s"] = {
        "mean": float(np.mean(delays)) if delays else float("nan"),
        "median": float(np.median(delays)) if delays else float("nan"),
        "p90": float(np.percentile(delays, 90)) if delays else float("nan"),
    }
    res["detection"] = det
    res["diagnosis"] = diagnosis(us, got)
    # ---- severity
    sev = {}
    for c in CLASSES[1:]:
        errs = [
            abs(float(got[u["unit"]]["severity"]) - u["severity_final"])
            for u in us
            if u["fault"] == c and got[u["unit"]].get("severity") is not None
        ]
        if errs:
            unit = next(u["severity_unit"] for u in us if u["fault"] == c)
            sev[c] = {"units": len(errs), "mae": float(np.mean(errs)), "unit": unit}
    res["severity"] = sev
    res["prognosis"] = prognosis_metrics(us, got)
    return res


def prognosis_metrics(us: list[dict], got: dict, alpha: float = ALPHA, lam: float = LAMBDA) -> dict:
    out: dict = {}
    for code in ("EMDMD", "EMTTS", "MTBCKL", "REBCKL"):
        sq, al_ok, al_n, ph, ph_rel, n_units, n_pred = [], 0, 0, [], [], 0, 0
        for u in us:
            pg = u.get("prognosis")
            if u["fault"] != code or not pg or pg.get("t_eol_s") is None:
                continue
            rul = got[u["unit"]].get("rul") or []
            onset, t_eol = u["onset_s"], pg["t_eol_s"]
            pts = [(float(r[0]), float(r[1])) for r in rul if onset <= float(r[0]) < t_eol]
            if not pts:
                continue
            n_units += 1
            n_pred += len(pts)
            ts = np.array([p[0] for p in pts])
            pr = np.array([p[1] for p in pts])
            true = t_eol - ts
            sq += list((pr - true) ** 2)
            t_lam = onset + lam * (t_eol - onset)
            end = u["duration_s"]
            if t_lam <= end:
                k = int(np.argmin(np.abs(ts - t_lam)))
                al_n += 1
                al_ok += int(abs(pr[k] - true[k]) <= alpha * true[k])
            life = t_eol - onset
            inside = np.abs(pr - true) <= alpha * life
            if inside[-1]:
                k = len(inside) - 1
                while k > 0 and inside[k - 1]:
                    k -= 1
                ph.append(t_eol - ts[k])
                ph_rel.append((t_eol - ts[k]) / life)
            else:
                ph.append(0.0)
                ph_rel.append(0.0)
        if n_units:
            out[code] = {
                "units": n_units,
                "predictions": n_pred,
                "rmse_s": float(math.sqrt(np.mean(sq))),
                "alpha_lambda": {
                    "alpha": alpha,
                    "lambda": lam,
                    "evaluable_units": al_n,
                    "accuracy": al_ok / al_n if al_n else None,
                },
                "prognostic_horizon_s_mean": float(np.mean(ph)),
                "prognostic_horizon_rel_mean": float(np.mean(ph_rel)),
            }
    return out


def read_predictions(path: str | Path) -> dict:
    p = Path(path)
    try:
        return json.loads(p.read_text())
    except FileNotFoundError:
        raise InputError(str(p), "PREDICTIONS", "no such file") from None
    except json.JSONDecodeError as e:
        raise InputError(str(p), f"line {e.lineno}", f"not JSON: {e.msg}") from None


def report_text(r: dict) -> str:
    """The scores as plain text (the CLI's output)."""
    d = r["detection"]
    lines = [
        f"benchmark {r['benchmark']} v{r['version']}, split {r['split']}: {r['units']} units",
        f"detection: false alarms {d['false_alarms']}/{d['healthy_units']} healthy units "
        f"(rate {d['false_alarm_rate']:.3f}, 95 % upper bound {d['false_alarm_rate_upper95']:.3f}); "
        f"detection rate {d['detection_rate']:.3f}; early {d['early_detections']}; "
        f"delay mean {d['delay_s']['mean']:.3f} s, median {d['delay_s']['median']:.3f} s",
    ]
    for k, c in d["by_severity"].items():
        lines.append(f"  {k:40s} detected {c['detected']}/{c['units']}")
    for name in ("all", "above_incipient", "above_incipient_observable"):
        g = r["diagnosis"].get(name)
        if g is None:
            continue
        what = name
        if name == "above_incipient_observable":
            what = f"above_incipient, without {', '.join(g['without'])}: unobservable from the inputs"
        lines.append(
            f"diagnosis ({what}, {g['units']} units): accuracy {g['accuracy']:.3f}, "
            f"macro-F1 {g['macro_f1']:.3f}"
        )
        lines.append("  F1 " + ", ".join(f"{c} {v:.2f}" for c, v in g["f1"].items()))
    g = r["diagnosis"]["all"]
    lines.append("  confusion (rows truth, columns predicted): " + " ".join(f"{c:>7s}" for c in CLASSES))
    for c, row in zip(CLASSES, g["confusion"]):
        lines.append(f"  {c:>7s} " + " ".join(f"{v:7d}" for v in row))
    for c, s in r["severity"].items():
        lines.append(f"severity {c}: MAE {s['mae']:.4g} {s['unit']} ({s['units']} units)")
    for c, p in r["prognosis"].items():
        al = p["alpha_lambda"]
        acc = "n/a" if al["accuracy"] is None else f"{al['accuracy']:.2f}"
        lines.append(
            f"prognosis {c}: {p['units']} units, RUL RMSE {p['rmse_s']:.3g} s, alpha-lambda "
            f"(a={al['alpha']}, l={al['lambda']}) {acc} of {al['evaluable_units']}, PH mean "
            f"{p['prognostic_horizon_s_mean']:.3g} s ({p['prognostic_horizon_rel_mean']:.2f} of life)"
        )
    return "\n".join(lines)
