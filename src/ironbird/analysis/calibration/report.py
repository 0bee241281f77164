"""``calibrate --report DIR``: DIR/calibration.md and DIR/calibration.html with the plots.

Per stage: the data used (records, signals, samples, noise per signal), the identifiability table
(rank, condition number, predicted sigma, strongest correlation, verdict), the parameters before
and after with their 95 % intervals (bootstrap and Jacobian), the residual per signal before and
after, and overlays of reference / start / calibrated model per record; then the held-out
validation (records of scenarios not used in the fit: NRMSE per signal against the validation
goals, before and after).
"""

from __future__ import annotations

import html
import math
from pathlib import Path

import numpy as np

from ironbird.analysis.calibration.stages import scenario_source


def _g(x) -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "-"
    return f"{x:.6g}"


def _pct(x) -> str:
    return "-" if x is None or not math.isfinite(x) else f"{100 * x:.3f} %"


def validate_heldout(records, ps_before, ps_after, progress=None) -> list[dict]:
    """The real-time model before and after calibration against held-out records
    [(scenario, Results)]: NRMSE per validation signal and the goal of ``analysis.validate``."""
    from ironbird.analysis.metrics import compare_results
    from ironbird.analysis.validate import _signals_for, goal_for
    from ironbird.scenarios import load_scenario
    from ironbird.sim.simulate import simulate

    out = []
    for sc, ref in records:
        if progress is not None:
            print(f"[calibrate] held-out validation on {sc} ...", file=progress, flush=True)
        scen = load_scenario(scenario_source(sc))
        before = simulate(scen, ps_before.with_overrides(["sensors.noise_enabled=false"]))
        after = simulate(scen, ps_after.with_overrides(["sensors.noise_enabled=false"]))
        names = _signals_for(sc, ref, after)
        rb = {r["name"]: r for r in compare_results(ref, before, names)}
        rows = []
        for r in compare_results(ref, after, names):
            goal = goal_for(r["name"])
            rows.append(
                {
                    "name": r["name"],
                    "nrmse": r["nrmse"],
                    "nrmse_before": rb[r["name"]]["nrmse"],
                    "goal_nrmse": goal,
                    "pass": bool(r["nrmse"] <= goal),
                }
            )
        out.append({"name": sc, "signals": rows, "ref": ref, "before": before, "after": after})
    return out


def _overlay(path, ref, before, after, signals, title):
    from ironbird.plots import _use_agg

    _use_agg()
    from matplotlib.figure import Figure

    n = len(signals)
    fig = Figure(figsize=(9, 2.2 * n + 0.6))
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    for ax, s in zip(axes, signals):
        ax.plot(ref.time_s, ref[s], color="k", lw=1.4, label="reference")
        ax.plot(before.time_s, before[s], color="C3", lw=1.0, ls=":", label="start")
        ax.plot(after.time_s, after[s], color="C0", lw=1.0, ls="--", label="calibrated")
        ax.set_ylabel(f"{s}\n[{ref.units.get(s, '')}]", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    axes[0].set_title(title, fontsize=10)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    return path


def write_report(rep: dict, records, report_dir, progress=None) -> Path:
    from ironbird.scenarios import load_scenario
    from ironbird.sim.simulate import simulate

    d = Path(report_dir)
    d.mkdir(parents=True, exist_ok=True)
    md = ["# Calibration report", "", f"Start parameter set: `{rep.get('start_params')}`", ""]
    if "out" in rep:
        md += [f"Calibrated parameter set: `{rep['out']}`", ""]
    ps_prev = rep["start"].with_overrides(["sensors.noise_enabled=false"])
    ps_final = rep["params"]
    for st in rep["stages"]:
        idn = st["identifiability"]
        md += [f"## Stage {st['stage']}: {st['title']}", ""]
        md += [
            "### Data",
            "",
            "| record | signal | samples | noise sigma (weight 1/sigma) |",
            "|---|---|---|---|",
        ]
        for key, sig in st["noise_sigma"].items():
            sc, s = key.split(":", 1)
            n = next((r.time_s.size for c, r in records if c == sc), 0)
            md.append(f"| {sc} | {s} | {n} | {_g(sig)} |")
        md += [
            "",
            f"### Identifiability (before the fit): rank {idn['rank']} of {idn['n']}, condition number "
            f"{_g(idn['condition_number'])}",
            "",
            "| unknown | sensitivity | predicted sigma | strongest correlation | verdict |",
            "|---|---|---|---|---|",
        ]
        for r in idn["parameters"]:
            sig = _pct(r["sigma_rel"]) if r["verdict"] != "nuisance" else _g(r["sigma_rel"])
            md.append(
                f"| {r['name']} | {_g(r['sensitivity'])} | {sig} | {r['max_corr']:.3f} "
                f"({r['most_correlated_with']}) | {r['verdict']}"
                + (f" (only with {r['aliased_with']})" if r.get("aliased_with") else "")
                + " |"
            )
        md += [
            "",
            "### Parameters",
            "",
            "| unknown | unit | start | calibrated | 95 % CI (bootstrap) | 95 % CI (Jacobian) | verdict |",
            "|---|---|---|---|---|---|---|",
        ]
        for p in st["parameters"]:
            if not p["fitted"]:
                md.append(
                    f"| {p['name']} | {p['unit']} | {_g(p['initial'])} | kept (not identifiable) | - | - | "
                    f"{p['verdict']} |"
                )
                continue
            cj = p.get("ci95_jacobian") or [None, None]
            md.append(
                f"| {p['name']} | {p['unit']} | {_g(p['initial'])} | {_g(p['value'])} | "
                f"[{_g(p.get('ci95_low'))}, {_g(p.get('ci95_high'))}] | [{_g(cj[0])}, {_g(cj[1])}] | "
                f"{p['verdict']} |"
            )
        md += [
            "",
            f"Cost {st['cost_before']:.4g} -> {st['cost_after']:.4g} ({st['model_runs']} model runs; "
            f"{st['status']})",
            "",
            "### Residual per signal",
            "",
            "| record | signal | NRMSE start | NRMSE calibrated | rms calibrated | rms / noise |",
            "|---|---|---|---|---|---|",
        ]
        for sc, sigs in st["residual_after"].items():
            for s, a in sigs.items():
                b = st["residual_before"][sc][s]
                md.append(
                    f"| {sc} | {s} | {_pct(b['nrmse'])} | {_pct(a['nrmse'])} | {_g(a['rms'])} | "
                    f"{a['rms_over_sigma']:.3g} |"
                )
        md += ["", "### Overlays", ""]
        stage_after = ps_prev.with_overrides(
            [f"{p['name']}={p['value']!r}" for p in st["parameters"] if p["fitted"] and ":" not in p["name"]]
        )
        for sc, ref in [(c, r) for c, r in records if c in st["scenarios"]]:
            sigs = [s for s in st["signals"] if s in ref]
            before = simulate(load_scenario(scenario_source(sc)), ps_prev)
            after = simulate(load_scenario(scenario_source(sc)), stage_after)
            png = _overlay(d / f"{st['stage']}_{sc}.png", ref, before, after, sigs, f"{st['stage']}: {sc}")
            md += [f"![{st['stage']} {sc}]({png.name})", ""]
        ps_prev = stage_after
    if rep.get("validation"):
        md += [
            "## Held-out validation (scenarios not used in the fit)",
            "",
            "| scenario | signal | NRMSE start | NRMSE calibrated | goal | |",
            "|---|---|---|---|---|---|",
        ]
        for v in rep["validation"]:
            for s in v["signals"]:
                md.append(
                    f"| {v['name']} | {s['name']} | {_pct(s['nrmse_before'])} | {_pct(s['nrmse'])} | "
                    f"{_pct(s['goal_nrmse'])} | {'pass' if s['pass'] else 'FAIL'} |"
                )
        md.append("")
        for v in rep["validation"]:
            sigs = [s["name"] for s in v["signals"]]
            if sigs:
                png = _overlay(
                    d / f"heldout_{v['name']}.png",
                    v["ref"],
                    v["before"],
                    v["after"],
                    sigs,
                    f"held out: {v['name']}",
                )
                md += [f"![held out {v['name']}]({png.name})", ""]
    del ps_final
    text = "\n".join(md) + "\n"
    path = d / "calibration.md"
    path.write_text(text, encoding="utf-8")
    (d / "calibration.html").write_text(_html(text), encoding="utf-8")
    if progress is not None:
        print(f"[calibrate] wrote {path} and calibration.html", file=progress, flush=True)
    return path


def _html(md: str) -> str:
    """A plain HTML rendering of the report's Markdown subset (headings, tables, images, text)."""
    out = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'><title>Calibration report</title>",
        "<style>body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse}"
        "td,th{border:1px solid #bbb;padding:2px 6px;font-size:13px}img{max-width:100%}</style></head><body>",
    ]
    in_table = False
    for line in md.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if all(set(c) <= {"-"} for c in cells):
                continue
            if not in_table:
                out.append("<table>")
                in_table = True
                out.append("<tr>" + "".join(f"<th>{html.escape(c)}</th>" for c in cells) + "</tr>")
                continue
            out.append("<tr>" + "".join(f"<td>{html.escape(c)}</td>" for c in cells) + "</tr>")
            continue
        if in_table:
            out.append("</table>")
            in_table = False
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            out.append(f"<h{level}>{html.escape(line.lstrip('#').strip())}</h{level}>")
        elif line.startswith("!["):
            src = line[line.index("(") + 1 : line.rindex(")")]
            out.append(f"<p><img src='{html.escape(src)}'></p>")
        elif line.strip():
            out.append(f"<p>{html.escape(line).replace('`', '')}</p>")
    if in_table:
        out.append("</table>")
    out.append("</body></html>")
    return "\n".join(out)


__all__ = ["validate_heldout", "write_report"]
_ = np
