"""Agreement metrics between a reference signal and a model signal.

* NRMSE: RMS of (model - reference) divided by the range (max - min) of the reference;
* R^2: coefficient of determination 1 - SS_res / SS_tot of the model against the reference;
* max abs error: largest |model - reference|, in the signal's unit.

The two signals are first brought onto a common time grid: the reference's samples inside the
overlap of both time spans, with the model linearly interpolated there (``resample``).
"""

from __future__ import annotations

import math

import numpy as np


def resample(t_ref, y_ref, t_model, y_model):
    """(t, reference, model) on the reference samples inside the common time span."""
    t_ref = np.asarray(t_ref, dtype=np.float64)
    t_model = np.asarray(t_model, dtype=np.float64)
    lo = max(t_ref[0], t_model[0])
    hi = min(t_ref[-1], t_model[-1])
    keep = (t_ref >= lo - 1e-12) & (t_ref <= hi + 1e-12)
    if not np.any(keep):
        raise ValueError("the two records do not overlap in time")
    t = t_ref[keep]
    return t, np.asarray(y_ref, dtype=np.float64)[keep], np.interp(t, t_model, y_model)


def nrmse(reference, model) -> float:
    """RMS error / range of the reference (NaN when the reference is constant)."""
    ref = np.asarray(reference, dtype=np.float64)
    err = np.asarray(model, dtype=np.float64) - ref
    span = float(np.max(ref) - np.min(ref)) if ref.size else 0.0
    if span == 0.0:
        return math.nan
    return float(np.sqrt(np.mean(err * err)) / span)


def r2(reference, model) -> float:
    """Coefficient of determination of the model against the reference."""
    ref = np.asarray(reference, dtype=np.float64)
    res = np.asarray(model, dtype=np.float64) - ref
    ss_tot = float(np.sum((ref - ref.mean()) ** 2))
    if ss_tot == 0.0:
        return math.nan
    return float(1.0 - np.sum(res * res) / ss_tot)


def max_abs_error(reference, model) -> float:
    return float(
        np.max(np.abs(np.asarray(model, dtype=np.float64) - np.asarray(reference, dtype=np.float64)))
    )


def mean_relative_error(reference, model) -> float:
    """Mean absolute error relative to the mean absolute reference (relative L1 error)."""
    ref = np.asarray(reference, dtype=np.float64)
    scale = float(np.mean(np.abs(ref)))
    if scale == 0.0:
        return math.nan
    return float(np.mean(np.abs(np.asarray(model, dtype=np.float64) - ref)) / scale)


def compare_signal(t_ref, y_ref, t_model, y_model) -> dict:
    """{"nrmse", "r2", "max_abs_error"} of one signal after resampling."""
    _, a, b = resample(t_ref, y_ref, t_model, y_model)
    return {"nrmse": nrmse(a, b), "r2": r2(a, b), "max_abs_error": max_abs_error(a, b)}


def compare_results(reference, model, names) -> list[dict]:
    """Metrics of each named signal of two :class:`ironbird.results.Results` (same units)."""
    out = []
    for name in names:
        if reference.unit(name) != model.unit(name):
            raise ValueError(
                f"signal {name!r}: unit {reference.unit(name)!r} in the reference but "
                f"{model.unit(name)!r} in the model"
            )
        m = compare_signal(reference.time_s, reference[name], model.time_s, model[name])
        out.append({"name": name, "unit": reference.unit(name), **m})
    return out
