"""``ironbird calibrate``: the paper's three-stage tuning (section 6.2) against reference records.

A reference record is a hifi run (``ironbird simulate SCENARIO --model hifi --out F.parquet``), a
real-time run, or a test-bench log brought in with ``ironbird import-measured``.  The stages
(:mod:`.stages`) run in the paper's order, each on the records of its scenarios, each fixing what
the earlier ones found.  Per stage (:mod:`.fit`): the identifiability table before the fit, a
two-pass weighted least-squares fit of the identifiable parameters (and the nuisance offsets and
delays asked for), intervals (moving-block residual bootstrap; the Jacobian ones beside them),
and the residual per signal before and after.  :mod:`.report` writes the Markdown/HTML report.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from ironbird.analysis.calibration.fit import Problem, fit, identifiability, sensitivity
from ironbird.analysis.calibration.stages import (
    ALIASES,
    CALIBRATION_SCENARIOS,
    ORDER,
    SCENARIO_STAGE,
    SMOOTH,
    STAGES,
    Stage,
    scenario_file,
)
from ironbird.errors import InputError, close_match

if TYPE_CHECKING:
    from ironbird.params.paramset import ParameterSet

__all__ = [
    "ORDER",
    "SMOOTH",
    "STAGES",
    "Stage",
    "calibrate",
    "fit_stage",
    "format_calibration",
    "load_data",
    "scenario_file",
    "stage_names",
]


def _say(progress, text):
    if progress is not None:
        print(text, file=progress, flush=True)


def stage_names(stages) -> list[str]:
    """Stage names in the paper's order (aliases current/speed/position accepted)."""
    if isinstance(stages, str):
        stages = [s.strip() for s in stages.split(",") if s.strip()]
    out = []
    for s in stages:
        name = ALIASES.get(s, s)
        if name not in STAGES:
            raise InputError(
                "--stages",
                s,
                "unknown calibration stage",
                allowed=", ".join(ORDER),
                suggestion=close_match(s, list(STAGES) + list(ALIASES)),
            )
        out.append(name)
    if not out:
        raise InputError("--stages", "stages", "no stage given", allowed=", ".join(ORDER))
    return [s for s in ORDER if s in out]


def _scenario_of(path, rec, scenario):
    from ironbird.scenarios import builtin_names

    name = scenario or rec.metadata.get("scenario_name")
    known = set(builtin_names()) | set(CALIBRATION_SCENARIOS)
    if name in known:
        return name
    stem = Path(path).stem
    for key in sorted(known, key=len, reverse=True):
        if key in stem:
            return key
    for alias, st in list(ALIASES.items()) + [(k, k) for k in STAGES]:
        if alias in stem:
            return STAGES[st].scenarios[0]
    raise InputError(
        str(path),
        "scenario",
        "cannot tell which scenario this record is a run of",
        value=name,
        allowed="metadata scenario_name (import-measured: [record] scenario), --scenario, or a file name "
        "containing the scenario's name",
    )


def load_data(data, scenario=None) -> list[tuple[str, object]]:
    """[(scenario, Results)] from a file, a comma-separated list of files, a directory, a dict
    {scenario or stage: Results} or a list of (scenario, Results)."""
    from ironbird.analysis.validate import load_measured

    if isinstance(data, dict):
        out = []
        for k, rec in data.items():
            k = ALIASES.get(k, k)
            out.append((STAGES[k].scenarios[0] if k in STAGES else k, rec))
        return out
    if isinstance(data, (list, tuple)) and data and isinstance(data[0], tuple):
        return list(data)
    text = str(data)
    p = Path(text)
    if p.is_dir():
        paths = [f for f in sorted(p.iterdir()) if f.suffix.lower() in (".parquet", ".csv")]
        if not paths:
            raise InputError(text, "(directory)", "holds no .parquet or .csv record")
    else:
        paths = [Path(s.strip()) for s in text.split(",") if s.strip()]
    out = []
    for f in paths:
        rec = load_measured(f)
        try:
            out.append((_scenario_of(f, rec, scenario), rec))
        except InputError:
            if p.is_dir():
                continue
            raise
    return out


def _check_parameters(parameters, ps, stages):
    """{stage: [names]} of a user's parameter choice (each must be a candidate of a chosen stage)."""
    chosen = {st: [] for st in stages}
    for n in parameters:
        for st in stages:
            if n in STAGES[st].candidates(ps):
                chosen[st].append(n)
                break
        else:
            allowed = [c for st in stages for c in STAGES[st].candidates(ps)]
            raise InputError(
                "--parameters",
                n,
                "not a parameter of the chosen stages",
                allowed=", ".join(allowed),
                suggestion=close_match(n, allowed),
            )
    return chosen


def fit_stage(
    stage,
    records,
    ps,
    parameters=None,
    offsets=(),
    delays=(),
    n_boot=400,
    fit_unidentifiable=False,
    progress=None,
    seed=0,
    rel_floor=1e-3,
    n_noise=100,
    refine=False,
    windows=None,
) -> tuple[dict, object]:
    """Fit one stage on ``records`` [(scenario, Results)]; returns (report, fitted ParameterSet)."""
    st = STAGES[ALIASES.get(stage, stage)]
    names = list(parameters) if parameters else list(st.parameters(ps))
    # a start on a bound has no room on one side: nudge it 1e-6 inside
    prob = Problem(records, ps, names, st.signals, offsets, delays, rel_floor=rel_floor, windows=windows)
    x0 = prob.x0()
    _say(
        progress,
        f"[calibrate] {st.name}: {len(records)} record(s) ({', '.join(sc for sc, _ in records)}), "
        f"{len(prob.series)} signal series, {prob.size} samples; identifiability ...",
    )
    J0 = sensitivity(prob, x0)
    ident = identifiability(prob, J0)
    verdict = {r["name"]: r["verdict"] for r in ident["parameters"]}
    mask = np.array([fit_unidentifiable or verdict[lab] != "not" for lab in prob.labels])
    skipped = [lab for lab, m in zip(prob.labels, mask) if not m]
    if skipped:
        _say(
            progress,
            f"[calibrate] {st.name}: not identifiable, kept at the start value: {', '.join(skipped)}",
        )
    _say(
        progress,
        f"[calibrate] {st.name}: fitting {', '.join(lab for lab, m in zip(prob.labels, mask) if m)} ...",
    )
    nfev0 = prob.nfev
    out = fit(prob, mask, n_boot=n_boot, seed=seed, progress=progress, n_noise=n_noise, refine=refine)
    x = out["x"]
    blo, bhi = prob.bounds()
    free = list(out["free"])
    values = prob.values(x)
    rows = []
    for i, name in enumerate(prob.labels):
        row = {"name": name, "verdict": verdict[name], "fitted": bool(mask[i])}
        if i < prob.n_p:
            row.update(unit=ps.unit(name), initial=float(prob.p0[i]), value=float(values[i]))

            # an interval end beyond the schema range is the range's end
            def conv(z, i=i):
                zz = np.zeros(prob.n_p)
                zz[i] = min(max(z, blo[i]), bhi[i])
                return float(prob.values(zz)[i])

        else:
            nu = prob.nuisance(x)
            kind, sig = name.split(":", 1)
            unit = "s" if kind == "delay" else _unit_of(records, sig)
            val = nu["delays" if kind == "delay" else "offsets"][sig]
            row.update(unit=unit, initial=0.0, value=val)
            scale = 1e-3 if kind == "delay" else float(prob.offset_scale[prob.offsets.index(sig)])
            conv = lambda z, scale=scale: float(z * scale)  # noqa: E731
        if mask[i] and i in free:
            j = free.index(i)
            sj = float(out["sigma_jacobian"][j])
            row["ci95_jacobian"] = [conv(x[i] - 1.96 * sj), conv(x[i] + 1.96 * sj)]
            lows, highs = [], []
            if out.get("noise_boot") is not None:
                # the basic (pivotal) bootstrap interval: the replicate estimates deviate from the
                # estimate as the estimate deviates from the truth, quantisation bias included;
                # percentiles, not +-1.96 sd: the PRBS noise has heavy tails (a seed whose
                # register runs long acts as an offset), which inflate a standard deviation
                d_lo, d_hi = np.percentile(out["noise_boot"][:, j], [2.5, 97.5])
                row["ci95_noise"] = [conv(x[i] - d_hi), conv(x[i] - d_lo)]
                lows.append(x[i] - d_hi)
                highs.append(x[i] - d_lo)
            if out.get("boot") is not None:
                lo, hi = np.percentile(x[i] + out["boot"][:, j], [2.5, 97.5])
                row["ci95_block"] = [conv(lo), conv(hi)]
                lows.append(lo)
                highs.append(hi)
            if lows:
                row["ci95_low"], row["ci95_high"] = conv(min(lows)), conv(max(highs))
        rows.append(row)
    before = prob.per_signal(x0)
    after = prob.per_signal(x)
    fitted = ps.with_overrides([f"{n}={float(v)!r}" for n, v, m in zip(names, values, mask) if m])
    rep = {
        "stage": st.name,
        "title": st.title,
        "scenarios": [sc for sc, _ in records],
        "signals": sorted({se.name for se in prob.series}),
        "noise_sigma": {f"{records[se.record][0]}:{se.name}": se.sigma for se in prob.series},
        "identifiability": ident,
        "parameters": rows,
        "residual_before": {records[k][0]: v for k, v in before.items()},
        "residual_after": {records[k][0]: v for k, v in after.items()},
        "cost_before": out["cost0"],
        "cost_after": out["cost"],
        "model_runs": prob.nfev,
        "model_runs_fit": prob.nfev - nfev0,
        "status": out["status"],
        "bootstrap": n_boot,
        "noise_replicates": n_noise,
        "windows": {sc: list(w) for sc, w in (windows or {}).items() if sc in [c for c, _ in records]},
    }
    _say(
        progress,
        f"[calibrate] {st.name}: cost {out['cost0']:.4g} -> {out['cost']:.4g} ({prob.nfev} model runs)",
    )
    return rep, fitted


def _unit_of(records, sig):
    for _sc, rec in records:
        if sig in rec:
            return rec.units[sig]
    return "1"


def _one_pass(
    records,
    stages,
    data,
    parameters,
    chosen,
    ps,
    rep,
    offsets,
    delays,
    n_boot,
    fit_unidentifiable,
    progress,
    n_noise,
    refine,
    windows,
):
    for st in stages:
        mine = [(sc, r) for sc, r in records if SCENARIO_STAGE.get(sc) == st]
        if not mine:
            raise InputError(
                str(data) if not isinstance(data, (dict, list, tuple)) else "calibration data",
                st,
                "no reference record for this stage",
                allowed="a record of " + " or ".join(STAGES[st].scenarios),
            )
        if parameters and not chosen.get(st):
            continue
        sig = {s for _, r in mine for s in r.names}
        r, ps = fit_stage(
            st,
            mine,
            ps,
            parameters=chosen.get(st) or None,
            offsets=[o for o in offsets if o in sig and o in STAGES[st].signals],
            delays=[d for d in delays if d in sig and d in STAGES[st].signals],
            n_boot=n_boot,
            fit_unidentifiable=fit_unidentifiable,
            progress=progress,
            n_noise=n_noise,
            refine=refine,
            windows=windows,
        )
        rep["stages"].append(r)
    return ps


def calibrate(
    data: Any,
    stages: Iterable[str] = ORDER,
    params: str | os.PathLike[str] | ParameterSet | None = None,
    out: str | os.PathLike[str] | None = None,
    scenario: str | None = None,
    parameters: Iterable[str] | None = None,
    offsets: Iterable[str] = (),
    delays: Iterable[str] = (),
    n_boot: int = 400,
    fit_unidentifiable: bool = False,
    report_dir: str | os.PathLike[str] | None = None,
    validate: Iterable[Any] = (),
    progress: TextIO | None = None,
    n_noise: int = 100,
    refine: bool = False,
    windows: Mapping[str, tuple[float, float]] | None = None,
    passes: int = 1,
) -> dict:
    """Run the requested stages in the paper's order on the records in ``data`` (see
    :func:`load_data`); write the calibrated parameter file to ``out`` and the report to
    ``report_dir`` (if given); ``validate``: held-out scenarios to validate the result on
    against the hifi model (in the report)."""
    from ironbird.params import load_params

    ps0 = load_params(params) if params is None or isinstance(params, (str, Path)) else params
    stages = stage_names(stages)
    records = load_data(data, scenario)
    chosen = _check_parameters(parameters, ps0, stages) if parameters else {}
    ps = ps0
    rep: dict = {"stages": [], "start_params": str(ps0.source), "passes": passes}
    # the stages are coupled (the speed loop drives the surface, so it sees the load parameters of
    # the structural stage): a second pass starts every stage from the first pass's result
    for k in range(passes):
        if k:
            _say(progress, f"[calibrate] pass {k + 1} of {passes}")
            rep["stages"] = []
        ps = _one_pass(
            records,
            stages,
            data,
            parameters,
            chosen,
            ps,
            rep,
            offsets,
            delays,
            n_boot,
            fit_unidentifiable,
            progress,
            n_noise,
            refine,
            windows,
        )
    rep["params"] = ps
    rep["start"] = ps0
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(ps.to_toml(), encoding="utf-8")
        rep["out"] = str(out)
    if validate:
        from ironbird.analysis.calibration.report import validate_heldout

        rep["validation"] = validate_heldout(validate, ps0, ps, progress)
    if report_dir is not None:
        from ironbird.analysis.calibration.report import write_report

        rep["report"] = str(write_report(rep, records, report_dir, progress))
    return rep


def _g(x) -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.6g}"


def _combo_text(name: str, combo: dict) -> str:
    """' ' + 'a + w x b, ...' of the combinations {partner a: w} that stand for ``name`` (b)."""
    parts = [f"{a} + {w:.4g} x {name}" for a, w in combo.items() if math.isfinite(w)]
    return (": " if len(combo) == 1 else " ") + ", ".join(parts) if parts else ""


def format_calibration(rep: dict) -> str:
    lines = []
    for st in rep["stages"]:
        idn = st["identifiability"]
        lines.append(
            f"stage {st['stage']} ({', '.join(st['scenarios'])}): {st['model_runs']} model runs, cost "
            f"{st['cost_before']:.4g} -> {st['cost_after']:.4g}; sensitivity rank {idn['rank']} of "
            f"{idn['n']}, condition number {idn['condition_number']:.3g}"
        )
        ident = {r["name"]: r for r in idn["parameters"]}
        for p in st["parameters"]:
            i = ident[p["name"]]
            head = f"  {p['name']:38s} {p['verdict']:12s}"
            if not p["fitted"] and i.get("aliased_with"):
                combo = i.get("combination") or {i["aliased_with"]: math.nan}
                if len(combo) == 1:
                    lines.append(
                        f"{head} {_g(p['initial'])} {p['unit']} kept (acts on the data only together with "
                        f"{i['aliased_with']}, which stands for both: only their combination is identifiable"
                        f"{_combo_text(p['name'], combo)})"
                    )
                else:
                    lines.append(
                        f"{head} {_g(p['initial'])} {p['unit']} kept (acts on the data only together with "
                        f"{', '.join(combo)}, which stand for it: only the combinations"
                        f"{_combo_text(p['name'], combo)} are identifiable)"
                    )
                continue
            if not p["fitted"]:
                lines.append(
                    f"{head} {_g(p['initial'])} {p['unit']} kept (predicted sigma "
                    f"{100 * i['sigma_rel']:.3g} %: not identifiable from this data)"
                )
                continue
            ci = f"95 % CI [{_g(p.get('ci95_low'))}, {_g(p.get('ci95_high'))}]"
            lines.append(f"{head} {_g(p['initial'])} -> {_g(p['value'])} {p['unit']}  {ci}")
        for sc, sigs in st["residual_after"].items():
            for s, a in sigs.items():
                b = st["residual_before"][sc][s]
                lines.append(
                    f"  residual {sc}:{s:24s} NRMSE {100 * b['nrmse']:7.3f} % -> {100 * a['nrmse']:7.3f} %"
                    f"  (rms {a['rms']:.3g} = {a['rms_over_sigma']:.3g} x noise)"
                )
    for v in rep.get("validation", []):
        for s in v["signals"]:
            lines.append(
                f"  held-out {v['name']}:{s['name']:22s} NRMSE {100 * s['nrmse_before']:7.3f} % -> "
                f"{100 * s['nrmse']:7.3f} %  goal {100 * s['goal_nrmse']:.0f} %  "
                f"{'pass' if s['pass'] else 'FAIL'}"
            )
    if "out" in rep:
        lines.append(f"wrote {rep['out']}")
    if "report" in rep:
        lines.append(f"wrote {rep['report']}")
    return "\n".join(lines)
