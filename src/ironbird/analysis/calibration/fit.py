"""One calibration stage: the weighted residual, identifiability, the fit and its intervals.

The residual
------------
For every record r of the stage and every compared signal s, on the record's own samples (any
rate; samples that are NaN are missing and left out)::

    e_rs(t) = (model_s(t - d_s) + o_s - reference_s(t)) / sigma_s

``sigma_s`` is the signal's noise, estimated from the record (robust second difference:
1.4826 MAD(diff2 y) / sqrt(6), exact for white noise on a smooth signal), floored at
``rel_floor`` x its range so that a noise-free signal (a hifi record) does not take all the
weight.  ``o_s`` (sensor offset) and ``d_s`` (time offset of the channel: the reference lags the
model by d_s) are nuisance parameters, fitted when asked, else zero.  The model runs without
sensor noise (it cannot know the bench's noise); the first pass runs it without quantisation too
(``SMOOTH``: a smooth objective; quantisation makes the objective piecewise constant at the LSB
scale), the second refines on the model as configured.  Parameters move in log space inside the
schema's ranges, ``x = 1 + log(p / p_start)``, except those the schema lets be 0 (a dead time, a
device drop, a Coulomb friction), which move linearly, ``p = p_start (1 + (x - 1))``.

The comparison instant: the model's outputs are samples at the start of each step, except
``STEP_MEAN_OUTPUTS`` (the motor torque, the torque of the step's mean current), which a record
the real-time model did not make (a hifi run, a bench log: its metadata name no real-time level)
gives as instants; those are compared through the record's mean over the model's step after each
sample (``step_mean``), with the noise floor scaled by the mean's noise gain.

Identifiability (before the fit)
--------------------------------
The sensitivity matrix J = d e / d log p at the start (smooth model, central differences) gives
per parameter the predicted relative standard deviation sigma_rel = sqrt(diag((J'J)^-1)) (the
residual is in noise units, so this is the Cramér-Rao bound), the correlation matrix, the
singular values and the condition number of the column-normalised J.  A parameter is
``not`` identifiable when sigma_rel > 0.3 (the data cannot tell it within +-30 %) or its column
is zero, ``weakly`` when sigma_rel > 0.03 or it is correlated with another by |rho| > 0.99, else
``identifiable``.  Parameters that are ``not`` identifiable are kept at their start value and not
fitted (unless ``fit_unidentifiable``), and the report says so instead of returning a number.
Collinear columns (|rho| > 0.999: the dead time and the device drop, which act only through their
sum) are taken out first: the later one is ``not`` identifiable "only with" the earlier, which
is fitted for both.  At a schema bound the difference is one-sided.

Intervals (after the fit)
-------------------------
``jacobian``: cov = s^2 (J'J)^-1, s^2 = SSR/(m - n) -- too narrow when the residual is correlated
(quantisation, closed-loop noise, model error).  ``bootstrap`` (the default, what the report
calls the 95 % interval): a moving-block residual bootstrap: B resamples of the residual in blocks
of the residual's correlation length (per signal and record), each refitted by one Gauss-Newton
step from the solution with the solution's Jacobian, the 2.5 and 97.5 percentiles of the B
parameter sets.  It keeps the residual's autocorrelation and amplitude, so the interval widens
with them.  ``noise``: the parametric sensor-noise bootstrap (the model at the solution with the
sensor chain's PRBS noise on, one replicate per seed, each refitted by one Gauss-Newton step),
as the basic bootstrap interval [x - q97.5, x - q2.5] of the replicates' deviations (percentiles,
not +-1.96 sd: the PRBS noise has heavy tails).  The 95 % interval the report gives is the hull
of the two.  Over 100 noisy current_loop records of known truth it covers R, L_d, L_q, psi in 98,
91, 97, 97 (tests/analysis/test_calibration_coverage.py).  Model error that is not random (hifi
vs real-time model) biases the estimate and no interval covers that: the residual per signal says
how large it is.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ironbird.analysis.calibration.stages import NOISE_OFF, SMOOTH, scenario_source
from ironbird.analysis.metrics import nrmse
from ironbird.errors import InputError, InputErrors

SIGMA_NOT = 0.3
SIGMA_WEAK = 0.03
CORR_WEAK = 0.99
CORR_ALIAS = 0.999
DELAY_SCALE_S = 1e-3  # x units of a delay
MAX_DELAY_S = 5e-3


def noise_sigma(y: np.ndarray) -> float:
    """Robust white-noise estimate of a sampled signal (NaN samples left out)."""
    y = np.asarray(y, dtype=np.float64)
    y = y[np.isfinite(y)]
    if y.size < 5:
        return 0.0
    d2 = np.diff(y, 2)
    return float(1.4826 * np.median(np.abs(d2 - np.median(d2))) / math.sqrt(6.0))


#: outputs of the real-time step that are means over the step, not samples at its start:
#: ``motor_torque_nm`` is the torque of the step's mean current (core/step.py: the electrical
#: energy converted equals the mechanical work).  A record the real-time model did not make (a
#: hifi run, a bench log) samples the torque at an instant; it is compared through its mean over
#: the model's step after each sample (``step_mean``), not at the instant: on the hifi
#: current_loop the instant comparison leaves 0.115 N*m rms (half a step of the current's slope),
#: the mean 0.012 N*m.
STEP_MEAN_OUTPUTS = frozenset({"motor_torque_nm"})


def made_by_realtime(rec) -> bool:
    """Whether a record is a run of the real-time model (its metadata name a real-time level):
    its step-mean outputs are then compared as they are."""
    from ironbird.sim.levels import LEVELS

    md = getattr(rec, "metadata", None) or {}
    level = md.get("level")
    return "model" not in md and isinstance(level, str) and (level in LEVELS or level.startswith("V"))


def step_mean(t: np.ndarray, y: np.ndarray, h: float, n: int = 8) -> tuple[np.ndarray, np.ndarray, float]:
    """The mean of the piecewise-linear interpolant of the samples (t, y) over [t_k, t_k + h], at
    every sample whose interval lies inside the record (midpoint rule on n points: exact on each
    linear piece when the samples are h apart).  Returns (times, means, noise gain): the gain is
    the standard deviation of the mean of unit white noise on the samples (1/sqrt 2 at one sample
    per step)."""
    keep = t + h <= t[-1] + 1e-9 * h
    tk = t[keep]
    offs = (np.arange(n) + 0.5) / n * h
    pts = (tk[:, None] + offs[None, :]).ravel()
    m = np.interp(pts, t, y).reshape(tk.size, n).mean(axis=1)
    # the weights of each mean on the samples (two per point), summed per sample of its row
    idx = np.clip(np.searchsorted(t, pts, side="right") - 1, 0, t.size - 2)
    f = np.clip((pts - t[idx]) / (t[idx + 1] - t[idx]), 0.0, 1.0)
    idx = idx.reshape(tk.size, n)
    f = f.reshape(tk.size, n)
    rel = idx - idx[:, :1]
    width = int(rel.max()) + 2
    wts = np.zeros((tk.size, width))
    rows = np.repeat(np.arange(tk.size), n)
    np.add.at(wts, (rows, rel.ravel()), (1.0 - f).ravel() / n)
    np.add.at(wts, (rows, rel.ravel() + 1), f.ravel() / n)
    gain = float(np.sqrt(np.mean(np.sum(wts * wts, axis=1))))
    return tk, m, gain


class ModelRun:
    """The outputs of one real-time run: ``time_s`` and ``run[name]`` (a light Results)."""

    def __init__(self, time_s: np.ndarray, out: np.ndarray):
        from ironbird.core import layout as L

        self.time_s = time_s
        self._out = out
        self._index = {n: i for i, n in enumerate(L.OUTPUT_NAMES)}

    def __getitem__(self, name: str) -> np.ndarray:
        return self._out[:, self._index[name]]


def run_model(scenario, ps, level="full", _inputs={}) -> ModelRun:  # noqa: B006 (a cache)
    """``sim.simulate`` without its bookkeeping, and without the fault maps a level without a
    fault does not use (the EMTTS map alone takes 0.12 s to build): the same outputs."""
    from ironbird.sim.coefficients import FAULT_MAPS
    from ironbird.sim.levels import get_level
    from ironbird.sim.model import Model

    scenario.check_params(ps)
    lvl = get_level(level)
    maps = FAULT_MAPS if lvl.fault_inputs else ()
    model = Model(
        ps, level, rod_position_m=float(scenario.initial.get("rod_position_m", 0.0)), fault_maps=maps
    )
    key = (id(scenario), model.step_rate_hz)
    if key not in _inputs:
        from ironbird.core import layout as L

        inputs = scenario.inputs(model.step_rate_hz)
        for name, value in model.level.fault_inputs:
            inputs[:, L.INPUT_NAMES.index(name)] = value
        if len(_inputs) >= 16:  # a small cache: the oldest goes
            _inputs.pop(next(iter(_inputs)))
        _inputs[key] = (scenario, inputs)  # the scenario is kept alive, so its id stays unique
    inputs = _inputs[key][1]
    out = model.run(inputs)
    return ModelRun(np.arange(inputs.shape[0]) * (1.0 / model.step_rate_hz), out)


@dataclass
class Series:
    """One compared signal of one record."""

    record: int
    name: str
    t: np.ndarray  # reference times of the valid samples
    y: np.ndarray  # reference values there
    sigma: float
    span: float


class Problem:
    """The weighted residual of one stage on its records (see the module docstring)."""

    def __init__(
        self,
        records,
        base_ps,
        names,
        signals,
        offsets=(),
        delays=(),
        rel_floor=1e-3,
        level="full",
        sigmas=None,
        windows=None,
    ):
        from ironbird.scenarios import load_scenario

        self.records = list(records)  # [(scenario name, Results)]
        self.base = base_ps.with_overrides(NOISE_OFF)
        self.smooth = base_ps.with_overrides(SMOOTH)
        self.noisy = base_ps.with_overrides(["sensors.noise_enabled=true"])
        self.names = list(names)
        self.level = level
        self.p0 = np.array([float(base_ps[n]) for n in self.names])
        specs = [base_ps.spec(n) for n in self.names]
        lo = np.array([max(float(s.min) if s.min is not None else 0.0, 1e-300) for s in specs])
        hi = np.array([float(s.max) if s.max is not None else np.inf for s in specs])
        # keep the start strictly inside (a start on a bound has no room on one side)
        self.lo_p, self.hi_p = lo, hi
        # a parameter that may be 0 (the schema's minimum is 0: a dead time, a device drop, a
        # Coulomb friction) moves linearly, p = p_start + (x - 1) scale with scale = p_start (the
        # same relative units as log space at the start) or, starting at 0, 1 % of its range: in
        # log space such a parameter can run off towards 0 (1e-51 s) where its gradient vanishes
        # and the fit cannot bring it back
        raw_lo = np.array([float(s.min) if s.min is not None else -np.inf for s in specs])
        self.linear = (self.p0 <= 0.0) | (raw_lo == 0.0)
        span = np.where(np.isfinite(hi) & np.isfinite(raw_lo), hi - raw_lo, 100.0)
        self.lin_scale = np.where(self.linear, np.where(self.p0 > 0.0, self.p0, 0.01 * span), 1.0)
        self.lin_lo = raw_lo
        self.scenarios = [load_scenario(scenario_source(sc)) for sc, _ in self.records]
        self.step_s = 1.0 / float(base_ps["controller.step_rate_hz"])
        self.step_mean_series: set[tuple[int, str]] = set()
        self.series: list[Series] = []
        for k, (_sc, rec) in enumerate(self.records):
            for s in signals:
                if s not in rec:
                    continue
                y = np.asarray(rec[s], dtype=np.float64)
                ok = np.isfinite(y)
                win = (windows or {}).get(_sc)
                if win is not None:  # the part of the record where the stage's parameters show
                    t = np.asarray(rec.time_s)
                    ok &= (t >= win[0]) & (t <= win[1])
                if ok.sum() < 3 or np.ptp(y[ok]) <= 0.0:
                    continue
                span = float(np.ptp(y[ok]))
                sig = sigmas.get(s) if sigmas else None
                if sig is None:
                    sig = max(noise_sigma(y), rel_floor * span)
                tt, yy = np.asarray(rec.time_s, dtype=np.float64)[ok], y[ok]
                if s in STEP_MEAN_OUTPUTS and not made_by_realtime(rec):
                    # the model's value is the mean over its step: compare the reference's mean
                    # over the same interval (the instant of the model's sample plus one step)
                    tt, yy, gain = step_mean(tt, yy, self.step_s)
                    if sigmas is None or s not in sigmas:
                        sig = max(sig * gain, rel_floor * span)
                    self.step_mean_series.add((k, s))
                self.series.append(Series(k, s, tt, yy, float(sig), span))
        if not self.series:
            raise InputError(
                "calibration records",
                "(columns)",
                "none of the stage's signals is in the records (or all are constant)",
                allowed=", ".join(signals),
            )
        present = {s.name for s in self.series}
        for what, lst in (("--offsets", offsets), ("--delays", delays)):
            for s in lst:
                if s not in present:
                    from ironbird.errors import close_match

                    raise InputError(
                        what,
                        s,
                        "not a compared signal of this stage",
                        allowed=", ".join(sorted(present)),
                        suggestion=close_match(s, present),
                    )
        self.offsets = list(dict.fromkeys(offsets))
        self.delays = list(dict.fromkeys(delays))
        self.n_p = len(self.names)
        span_of = {}
        for se in self.series:
            span_of[se.name] = max(span_of.get(se.name, 0.0), se.span)
        self.offset_scale = np.array([span_of[s] for s in self.offsets])
        self.nfev = 0

    # ---- the vector of unknowns ------------------------------------------------------------------
    @property
    def labels(self) -> list[str]:
        return self.names + [f"offset:{s}" for s in self.offsets] + [f"delay:{s}" for s in self.delays]

    def x0(self) -> np.ndarray:
        return np.concatenate([np.ones(self.n_p), np.zeros(len(self.offsets) + len(self.delays))])

    def bounds(self, names_mask=None):
        with np.errstate(divide="ignore", invalid="ignore"):
            lin0 = np.where(self.linear, self.p0, 0.0)
            lo = np.where(
                self.linear, 1.0 + (self.lin_lo - lin0) / self.lin_scale, 1.0 + np.log(self.lo_p / self.p0)
            )
            hi = np.where(
                self.linear, 1.0 + (self.hi_p - lin0) / self.lin_scale, 1.0 + np.log(self.hi_p / self.p0)
            )
        no, nd = len(self.offsets), len(self.delays)
        lo = np.concatenate([lo, np.full(no, -0.5), np.full(nd, -MAX_DELAY_S / DELAY_SCALE_S)])
        hi = np.concatenate([hi, np.full(no, 0.5), np.full(nd, MAX_DELAY_S / DELAY_SCALE_S)])
        return lo, hi

    def values(self, x) -> np.ndarray:
        z = np.asarray(x[: self.n_p], dtype=np.float64)
        with np.errstate(over="ignore"):
            lin = np.where(self.linear, self.p0, 0.0) + (z - 1.0) * self.lin_scale
            return np.where(self.linear, lin, self.p0 * np.exp(z - 1.0))

    def nuisance(self, x) -> dict:
        no = len(self.offsets)
        off = {s: float(x[self.n_p + i] * self.offset_scale[i]) for i, s in enumerate(self.offsets)}
        dl = {s: float(x[self.n_p + no + i] * DELAY_SCALE_S) for i, s in enumerate(self.delays)}
        return {"offsets": off, "delays": dl}

    def params_at(self, x, base=None):
        base = self.base if base is None else base
        sets = [f"{n}={float(v)!r}" for n, v in zip(self.names, self.values(x))]
        return base.with_overrides(sets)

    # ---- model runs and residual -----------------------------------------------------------------
    def run(self, ps) -> list:
        self.nfev += 1
        return [run_model(sc, ps, self.level) for sc in self.scenarios]

    def predictions(self, runs, x) -> list[np.ndarray]:
        nu = self.nuisance(x)
        out = []
        for se in self.series:
            res = runs[se.record]
            d = nu["delays"].get(se.name, 0.0)
            m = np.interp(se.t - d, res.time_s, res[se.name]) + nu["offsets"].get(se.name, 0.0)
            out.append(m)
        return out

    def residual(self, x, smooth=False) -> np.ndarray:
        try:
            ps = self.params_at(x, self.smooth if smooth else self.base)
        except (InputError, InputErrors):  # a combination the parameter checks refuse
            return np.full(self.size, 1e6)
        runs = self.run(ps)
        preds = self.predictions(runs, x)
        parts = [(m - se.y) / se.sigma for m, se in zip(preds, self.series)]
        r = np.concatenate(parts)
        return np.where(np.isfinite(r), r, 1e6)

    def noise_replicate(self, x, seed: int, model: list, base=None) -> np.ndarray:
        """The weighted residual of the prediction ``model`` (noise-free, at x) against a record
        made by the model at x with the sensor noise on (PRBS seed ``seed``): one draw of what the
        sensor noise does to the residual, through the closed loop."""
        ps = self.params_at(x, self.noisy if base is None else base).with_overrides(
            [f"sensors.noise_seed={seed}"]
        )
        runs = self.run(ps)
        nu = self.nuisance(x)
        parts = []
        for m, se in zip(model, self.series):
            res = runs[se.record]
            d = nu["delays"].get(se.name, 0.0)
            y = np.interp(se.t - d, res.time_s, res[se.name]) + nu["offsets"].get(se.name, 0.0)
            parts.append((m - y) / se.sigma)
        return np.concatenate(parts)

    @property
    def size(self) -> int:
        return int(sum(se.t.size for se in self.series))

    def slices(self) -> list[slice]:
        out, i = [], 0
        for se in self.series:
            out.append(slice(i, i + se.t.size))
            i += se.t.size
        return out

    def per_signal(self, x) -> dict:
        """{record index: {signal: {nrmse, rms, rms_over_sigma}}} of the model as configured."""
        runs = self.run(self.params_at(x))
        preds = self.predictions(runs, x)
        out: dict = {}
        for m, se in zip(preds, self.series):
            e = m - se.y
            out.setdefault(se.record, {})[se.name] = {
                "nrmse": nrmse(se.y, m),
                "rms": float(np.sqrt(np.mean(e * e))),
                "sigma": se.sigma,
                "rms_over_sigma": float(np.sqrt(np.mean(e * e)) / se.sigma),
            }
        return out


# ---- identifiability -------------------------------------------------------------------------------
def sensitivity(problem: Problem, x, step=1e-3, smooth=True) -> np.ndarray:
    """d residual / d x by central differences (x = 1 + log p: relative sensitivities); one-sided
    at a bound of the schema's range (a device drop that starts at its 0 V minimum: the
    parameter checks refuse the other side, and a central difference through that refusal would
    make the column, and with it the whole table, meaningless)."""
    lo, hi = problem.bounds()
    cols = []
    r0 = None
    for i in range(x.size):
        h = np.zeros_like(x)
        h[i] = step
        up, down = x[i] + step <= hi[i], x[i] - step >= lo[i]
        if up and down:
            cols.append((problem.residual(x + h, smooth) - problem.residual(x - h, smooth)) / (2 * step))
            continue
        if r0 is None:
            r0 = problem.residual(x, smooth)
        if up:
            cols.append((problem.residual(x + h, smooth) - r0) / step)
        else:
            cols.append((r0 - problem.residual(x - h, smooth)) / step)
    return np.column_stack(cols)


def classify(sigma_rel: float, max_corr: float, col_norm: float) -> str:
    if col_norm == 0.0 or not math.isfinite(sigma_rel) or sigma_rel > SIGMA_NOT:
        return "not"
    if sigma_rel > SIGMA_WEAK or max_corr > CORR_WEAK:
        return "weakly"
    return "identifiable"


def identifiability(problem: Problem, J: np.ndarray) -> dict:
    """The table of the module docstring from the sensitivity matrix ``J``, with aliased
    parameters taken out first.

    Two parameters whose sensitivity columns are collinear (|correlation| > ``CORR_ALIAS``) act on
    the data as one: only a combination of them is identifiable (the inverter's dead time and
    device drop both enter as the leg voltage error V_dc t_dead f_pwm + V_f, so currents and
    voltages see their sum alone).  The later one of such a pair is ``not`` identifiable ("only
    with" the earlier, which stands for the combination and is fitted), and the table of the
    others is computed without its column: a pseudo-inverse over collinear columns would give
    every parameter a meaningless sigma."""
    labels = problem.labels
    keep = list(range(len(labels)))
    aliased: dict[int, int] = {}
    while True:
        tab = _table(problem, J, keep)
        corr = np.asarray(tab["correlation"])
        pairs = [
            (a, b)
            for a in range(len(keep))
            for b in range(a + 1, len(keep))
            if keep[a] < problem.n_p and keep[b] < problem.n_p and abs(corr[a, b]) > CORR_ALIAS
        ]
        if not pairs:
            break
        a, b = pairs[0]
        aliased[keep[b]] = keep[a]
        keep.pop(b)
    rows = {keep[k]: r for k, r in enumerate(tab["parameters"])}
    full = _table(problem, J, list(range(len(labels))))
    for i, j in aliased.items():
        r = dict(full["parameters"][i])
        r.update(verdict="not", aliased_with=labels[j], most_correlated_with=labels[j])
        rows[i] = r
    tab["parameters"] = [rows[i] for i in range(len(labels))]
    tab["aliased"] = {labels[i]: labels[j] for i, j in aliased.items()}
    tab["n"] = len(labels)
    tab["labels"] = labels
    tab["correlation"] = full["correlation"]
    return tab


def _table(problem: Problem, J: np.ndarray, keep: list[int]) -> dict:
    labels = [problem.labels[i] for i in keep]
    J = J[:, keep]
    norms = np.linalg.norm(J, axis=0)
    safe = np.where(norms > 0, norms, 1.0)
    Jn = J / safe
    sv = np.linalg.svd(Jn, compute_uv=False)
    cond = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    rank = int(np.sum(sv > sv[0] * 1e-8)) if sv.size else 0
    JtJ = J.T @ J
    try:
        cov = np.linalg.pinv(JtJ, rcond=1e-12)
        sig = np.sqrt(np.clip(np.diag(cov), 0.0, None))
        d = np.where(sig > 0, sig, 1.0)
        corr = cov / np.outer(d, d)
    except np.linalg.LinAlgError:
        sig = np.full(len(labels), np.inf)
        corr = np.full((len(labels), len(labels)), np.nan)
    rows = []
    for i, name in enumerate(labels):
        others = [abs(corr[i, j]) for j in range(len(labels)) if j != i and np.isfinite(corr[i, j])]
        mc = float(max(others)) if others else 0.0
        partner = (
            labels[int(np.argmax([abs(c) if j != i else -1 for j, c in enumerate(corr[i])]))]
            if others
            else ""
        )
        is_param = keep[i] < problem.n_p
        s_rel = float(sig[i]) if norms[i] > 0 else math.inf
        if not is_param:  # nuisance: report sigma in its own unit
            k = keep[i] - problem.n_p
            scale = problem.offset_scale[k] if name.startswith("offset:") else DELAY_SCALE_S
            s_rel = float(sig[i] * scale)
        rows.append(
            {
                "name": name,
                "sensitivity": float(norms[i]),
                "sigma_rel": s_rel,
                "max_corr": mc,
                "most_correlated_with": partner,
                "verdict": classify(float(sig[i]) if is_param else 0.0, mc, float(norms[i]))
                if is_param
                else "nuisance",
            }
        )
    return {
        "rank": rank,
        "n": len(labels),
        "condition_number": cond,
        "singular_values": [float(v) for v in sv],
        "correlation": [[float(c) for c in row] for row in corr],
        "labels": labels,
        "parameters": rows,
    }


# ---- intervals -------------------------------------------------------------------------------------
def correlation_length(r: np.ndarray) -> int:
    """Lag at which the autocorrelation of ``r`` first falls below 1/e (at least 1)."""
    r = r - r.mean()
    n = r.size
    if n < 4 or not np.any(r):
        return 1
    f = np.fft.rfft(r, 2 * n)
    ac = np.fft.irfft(f * np.conj(f))[:n]
    ac = ac / ac[0]
    below = np.flatnonzero(ac < math.exp(-1.0))
    return int(below[0]) if below.size else n


def block_bootstrap(
    problem: Problem, r: np.ndarray, J: np.ndarray, n_boot=400, seed=0, free=None
) -> np.ndarray:
    """B x n parameter sets (in x) of the linearised moving-block residual bootstrap."""
    rng = np.random.default_rng(seed)
    free = np.arange(J.shape[1]) if free is None else np.asarray(free)
    Jf = J[:, free]
    try:
        G = np.linalg.pinv(Jf.T @ Jf) @ Jf.T
    except np.linalg.LinAlgError:
        return np.full((n_boot, free.size), np.nan)
    sl = problem.slices()
    lengths = []
    for s in sl:
        L = 2 * correlation_length(r[s]) + 1
        lengths.append(max(1, min(L, max(1, (s.stop - s.start) // 4))))
    out = np.empty((n_boot, free.size))
    for b in range(n_boot):
        e = np.empty_like(r)
        for s, L in zip(sl, lengths):
            n = s.stop - s.start
            seg = r[s]
            nb = -(-n // L)
            starts = rng.integers(0, n - L + 1, nb)
            e[s] = np.concatenate([seg[k : k + L] for k in starts])[:n]
        # residual r = model - data; data y* = yhat - e* has the residual e* at the solution:
        # one Gauss-Newton step from there
        out[b] = -G @ e
    return out


def noise_seeds(n: int, seed: int = 0) -> list[int]:
    """``n`` well-mixed 31-bit PRBS seeds (a small seed starts the LFSR with a long run of equal
    bits: a constant offset, not noise)."""
    rng = np.random.default_rng(1_000_003 + seed)
    return [int(v) for v in rng.integers(2**24, 2**31 - 1, n)]


def noise_bootstrap(problem: Problem, x, J, n_boot=100, seed=0, smooth=False) -> np.ndarray:
    """B x n_free deviations (in x) of the parametric sensor-noise bootstrap: the model at x with
    the sensor chain's PRBS noise on (B seeds) is the data, one Gauss-Newton step from x with the
    solution's Jacobian refits it (the data keep their quantisation also when the model is the
    smooth one)."""
    G = np.linalg.pinv(J.T @ J) @ J.T
    base = problem.smooth if smooth else problem.base
    model = problem.predictions(problem.run(problem.params_at(x, base)), x)
    out = np.empty((n_boot, J.shape[1]))
    for b, s in enumerate(noise_seeds(n_boot, seed)):
        out[b] = -G @ problem.noise_replicate(x, s, model, problem.noisy)
    return out


def fit(
    problem: Problem,
    fit_mask=None,
    n_boot=400,
    seed=0,
    progress=None,
    max_nfev=60,
    refine=False,
    n_noise=100,
) -> dict:
    """Fit the free unknowns (``fit_mask``: bool per label); returns the raw numbers."""
    x0 = problem.x0()
    lo, hi = problem.bounds()
    free = np.arange(x0.size) if fit_mask is None else np.flatnonzero(fit_mask)
    if free.size == 0:
        r = problem.residual(x0)
        return {
            "x": x0,
            "free": free,
            "cost0": 0.5 * float(r @ r),
            "cost": 0.5 * float(r @ r),
            "status": "nothing to fit",
        }

    def full(z):
        x = x0.copy()
        x[free] = z
        return x

    opts = {
        "bounds": (lo[free], hi[free]),
        "x_scale": 1.0,
        "xtol": 1e-7,
        "ftol": 1e-9,
        "gtol": 1e-9,
        "max_nfev": max_nfev,
    }
    r0 = problem.residual(x0)
    first = least_squares(lambda z: problem.residual(full(z), True), x0[free], diff_step=2e-2, **opts)
    z1 = np.clip(first.x, lo[free], hi[free])
    if refine:
        sol = least_squares(lambda z: problem.residual(full(z)), z1, diff_step=5e-3, **opts)
    else:
        sol = first
    x = full(sol.x)
    r = sol.fun
    J = sol.jac
    m, n = r.size, free.size
    s2 = float(r @ r) / max(m - n, 1)
    try:
        cov_j = s2 * np.linalg.inv(J.T @ J)
        sig_j = np.sqrt(np.clip(np.diag(cov_j), 0.0, None))
    except np.linalg.LinAlgError:
        sig_j = np.full(n, np.inf)
    boot = block_bootstrap(problem, r, J, n_boot=n_boot, seed=seed) if n_boot else None
    noise = noise_bootstrap(problem, x, J, n_noise, seed, smooth=not refine) if n_noise else None
    return {
        "noise_boot": noise,
        "x": x,
        "free": free,
        "cost0": 0.5 * float(r0 @ r0),
        "cost": float(sol.cost),
        "status": sol.message,
        "sigma_jacobian": sig_j,
        "boot": boot,
        "residual": r,
        "jac": J,
    }
