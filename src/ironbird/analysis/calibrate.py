"""``ironbird calibrate``: three-stage least-squares tuning of the real-time model (paper 6.2).

Stages, in this order (each starts from the result of the previous one):

==========  ==============  ==============================================  ==========================
stage       test scenario   parameters fitted                               signals compared
==========  ==============  ==============================================  ==========================
current     current_loop    motor.resistance_ohm, motor inductance (L_d =   i_q_a, v_q_v,
                                                                            motor_torque_nm
                            L_q), motor.flux_linkage_wb
speed       speed_loop      motor.ema_inertia_kg_m2,                         rotor_speed_rad_s, i_q_a
                            screw.no_load_driving_torque_nm
position    position_loop   kinematics.stiffness_n_per_m,                    rod_position_m,
                            kinematics.damping_n_s_per_m,                    rod_force_n,
                            surface.inertia_kg_m2                            surface_angle_rad
==========  ==============  ==============================================  ==========================

The reference record of a stage is a Results file (ironbird Parquet/CSV of a hifi or real-time
run, or a measured CSV with ``name [unit]`` headers and a time column); only the columns it has
are used.  The residual is (model - reference) / range(reference) / sqrt(N) per signal on the
reference time grid, so every signal weighs the same; ``scipy.optimize.least_squares`` (trust
region reflective) works on log(parameter), inside the schema ranges.  Confidence intervals
(95 %) come from the Jacobian at the solution: cov = s^2 (J^T J)^-1 with s^2 = SSR / (m - n), in
log space, so the interval is value * exp(+-1.96 sigma).

Two passes per stage: the ADC quantisation makes the objective piecewise constant at the LSB
scale (a 12-bit current ADC is 2.4 % of the 1 A test step), where a gradient method stalls; the
first pass fits a copy of the model without quantisation and noise (``SMOOTH``: a smooth
objective), the second refines from there on the model as configured, and its Jacobian gives the
intervals.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

from ironbird.analysis.metrics import nrmse, resample
from ironbird.errors import InputError

STAGES = {
    "current": {
        "scenario": "current_loop",
        "params": ("motor.resistance_ohm", "motor.q_inductance_h", "motor.flux_linkage_wb"),
        "tied": {"motor.q_inductance_h": ("motor.d_inductance_h",)},
        "signals": ("i_q_a", "v_q_v", "motor_torque_nm"),
    },
    "speed": {
        "scenario": "speed_loop",
        "params": ("motor.ema_inertia_kg_m2", "screw.no_load_driving_torque_nm"),
        "tied": {},
        "signals": ("rotor_speed_rad_s", "i_q_a"),
    },
    "position": {
        "scenario": "position_loop",
        "params": ("kinematics.stiffness_n_per_m", "kinematics.damping_n_s_per_m", "surface.inertia_kg_m2"),
        "tied": {},
        "signals": ("rod_position_m", "rod_force_n", "surface_angle_rad"),
    },
}
ORDER = ("current", "speed", "position")
SMOOTH = (
    "sensors.current_bits=32",
    "sensors.lvdt_bits=32",
    "sensors.resolver_bits=32",
    "sensors.speed_lsb_rad_s=1e-06",
    "sensors.noise_enabled=false",
)
SCENARIO_STAGE = {v["scenario"]: k for k, v in STAGES.items()}


def _say(progress, text):
    if progress is not None:
        print(text, file=progress, flush=True)


def _read_record(path):
    from ironbird.analysis.validate import load_measured

    return load_measured(path)


def _stage_of(path, rec, scenario):
    name = scenario or rec.metadata.get("scenario_name")
    if name in SCENARIO_STAGE:
        return SCENARIO_STAGE[name]
    if name in STAGES:
        return name
    stem = Path(path).stem
    for key, st in list(SCENARIO_STAGE.items()) + [(k, k) for k in STAGES]:
        if key in stem:
            return st
    raise InputError(
        str(path),
        "scenario",
        "cannot tell which calibration stage this record is for",
        value=name,
        allowed="metadata scenario_name, --scenario, or a file name "
        "containing current_loop / speed_loop / position_loop",
    )


def load_data(data, scenario=None) -> dict:
    """{stage: Results} from a file, a comma-separated list of files or a directory."""
    paths = []
    text = str(data)
    p = Path(text)
    if p.is_dir():
        for f in sorted(p.iterdir()):
            if f.suffix.lower() in (".parquet", ".csv"):
                paths.append(f)
        if not paths:
            raise InputError(text, "(directory)", "holds no .parquet or .csv record")
    else:
        paths = [Path(s.strip()) for s in text.split(",") if s.strip()]
    out = {}
    for f in paths:
        rec = _read_record(f)
        try:
            out[_stage_of(f, rec, scenario)] = rec
        except InputError:
            if p.is_dir():
                continue
            raise
    return out


def _with(ps, names, values, tied):
    sets = []
    for n, v in zip(names, values):
        v = float(v)
        sets.append(f"{n}={v!r}")
        for t in tied.get(n, ()):
            sets.append(f"{t}={v!r}")
    return ps.with_overrides(sets)


def _residuals(ps, scenario, ref, signals):
    from ironbird.sim.simulate import simulate

    res = simulate(scenario, ps, level="full")
    parts = []
    for s in signals:
        _t, a, b = resample(ref.time_s, ref[s], res.time_s, res[s])
        span = float(np.ptp(a)) or 1.0
        parts.append((b - a) / span / math.sqrt(a.size))
    return np.concatenate(parts)


def fit_stage(stage, ref, ps, progress=None) -> dict:
    """Least-squares fit of one stage; returns the report and the updated ParameterSet."""
    from ironbird.scenarios import load_scenario

    spec = STAGES[stage]
    scenario = load_scenario(spec["scenario"])
    signals = [s for s in spec["signals"] if s in ref and np.ptp(ref[s]) > 0.0]
    if not signals:
        raise InputError(
            f"{stage} record",
            "(columns)",
            "has none of the stage's signals",
            allowed=", ".join(spec["signals"]),
        )
    names = list(spec["params"])
    p0 = np.array([float(ps[n]) for n in names])
    specs = [ps.spec(n) for n in names]
    # x = 1 + log(p / p0): x0 = 1, so that least_squares' relative diff_step is a 2 % step in p
    # (a relative step at x0 = 0 would fall back to sqrt(eps), far below the quantisation noise)
    lo = 1.0 + np.log(np.array([max(s.min, 1e-300) for s in specs]) / p0)
    hi = 1.0 + np.log(np.array([s.max for s in specs]) / p0)
    tied = spec["tied"]
    nfev = [0]
    smooth = ps.with_overrides(SMOOTH)

    def make(base):
        def fun(z):
            nfev[0] += 1
            return _residuals(_with(base, names, p0 * np.exp(z - 1.0), tied), scenario, ref, signals)

        return fun

    fun = make(ps)
    x0 = np.ones(len(names))
    r0 = fun(x0)
    _say(progress, f"[calibrate] {stage}: fitting {', '.join(names)} on {', '.join(signals)} ...")
    opts = {
        "bounds": (lo, hi),
        "x_scale": 1.0,
        "diff_step": 2e-2,
        "xtol": 1e-8,
        "ftol": 1e-10,
        "gtol": 1e-10,
        "max_nfev": 200,
    }
    first = least_squares(make(smooth), x0, **opts)
    sol = least_squares(fun, np.clip(first.x, lo, hi), **{**opts, "diff_step": 5e-3})
    values = p0 * np.exp(sol.x - 1.0)
    m, n = sol.fun.size, len(names)
    ssr = float(sol.fun @ sol.fun)
    s2 = ssr / max(m - n, 1)
    try:
        cov = s2 * np.linalg.inv(sol.jac.T @ sol.jac)
        sig = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        sig = np.full(n, np.inf)
    fitted = _with(ps, names, values, tied)
    rows = []
    for i, nme in enumerate(names):
        rows.append(
            {
                "name": nme,
                "unit": ps.unit(nme),
                "initial": float(p0[i]),
                "value": float(values[i]),
                "ci95_low": float(values[i] * math.exp(-1.96 * sig[i])),
                "ci95_high": float(values[i] * math.exp(1.96 * sig[i])),
                "relative_sigma": float(sig[i]),
            }
        )

    def per_signal(pset):
        from ironbird.sim.simulate import simulate

        res = simulate(scenario, pset, level="full")
        return {s: nrmse(*resample(ref.time_s, ref[s], res.time_s, res[s])[1:]) for s in signals}

    before, after = per_signal(ps), per_signal(fitted)
    _say(
        progress,
        f"[calibrate] {stage}: cost {0.5 * float(r0 @ r0):.3e} -> {sol.cost:.3e} ({nfev[0]} model runs)",
    )
    return {
        "stage": stage,
        "scenario": spec["scenario"],
        "signals": signals,
        "parameters": rows,
        "nrmse_before": before,
        "nrmse_after": after,
        "cost_before": 0.5 * float(r0 @ r0),
        "cost_after": float(sol.cost),
        "model_runs": nfev[0],
        "status": sol.message,
    }, fitted


def calibrate(data, stages=ORDER, params=None, out=None, scenario=None, progress=None) -> dict:
    """Run the requested stages in the paper's order on the records in ``data``; write the
    calibrated parameter file to ``out`` (if given)."""
    from ironbird.params import load_params

    ps = load_params(params) if params is None or isinstance(params, (str, Path)) else params
    bad = [s for s in stages if s not in STAGES]
    if bad or not stages:
        from ironbird.errors import close_match

        raise InputError(
            "--stages",
            "stages",
            "unknown calibration stage",
            value=",".join(bad) or "",
            allowed="current,speed,position",
            suggestion=close_match(bad[0], STAGES) if bad else None,
        )
    records = data if isinstance(data, dict) else load_data(data, scenario)
    rep = {"stages": []}
    for st in [s for s in ORDER if s in stages]:
        if st not in records:
            raise InputError(
                str(data),
                st,
                "no reference record for this stage",
                allowed=f"a record of {STAGES[st]['scenario']}",
            )
        r, ps = fit_stage(st, records[st], ps, progress)
        rep["stages"].append(r)
    rep["params"] = ps
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(ps.to_toml(), encoding="utf-8")
        rep["out"] = str(out)
    return rep


def format_calibration(rep: dict) -> str:
    lines = []
    for st in rep["stages"]:
        lines.append(
            f"stage {st['stage']} ({st['scenario']}), {st['model_runs']} model runs, cost "
            f"{st['cost_before']:.3e} -> {st['cost_after']:.3e}"
        )
        for p in st["parameters"]:
            lines.append(
                f"  {p['name']:36s} {p['initial']:.6g} -> {p['value']:.6g} {p['unit']}  "
                f"95 % CI [{p['ci95_low']:.6g}, {p['ci95_high']:.6g}]"
            )
        for s in st["signals"]:
            lines.append(
                f"  NRMSE {s:22s} {100 * st['nrmse_before'][s]:8.3f} % -> {100 * st['nrmse_after'][s]:8.3f} %"
            )
    if "out" in rep:
        lines.append(f"wrote {rep['out']}")
    return "\n".join(lines)
