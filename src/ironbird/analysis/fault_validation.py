"""``ironbird validate --faults``: every failure mode on the real-time and high-fidelity models.

The seven faults of ``core.catalog.FAULTS`` (Table 5, V15-V21) each run at two severities, and
all at once (V22), on the high-fidelity model (``ironbird.hifi``: each fault in its own
continuous-time form, ``hifi/faults.py``) and on the real-time model (level ``full``: the offline
maps and averaged corrections of ``core/physics/faults.py``), from the same scenario with the same
fault inputs.  Two test scenarios, built here:

* ``fault_electrical``: speed mode, 150 rad/s (f_e = 71.6 Hz) against a 3 N*m shaft load, 0.12 s,
  from -17 mm (the rod travels ~15 mm); the electrical faults (EMDMD, EMSE, EMTTS, MBDO);
* ``fault_mechanical``: position mode, 1 mm / 4 Hz rod sine against an in-phase 300 N*m hinge
  moment (the rod force reverses twice a cycle: opposing and aiding quadrants), 0.3 s; the
  mechanical faults (MTEL, MTBCKL, REBCKL) and all at once.

Per run: the NRMSE (``analysis.metrics``, hifi as the reference) of the signals in which the
fault shows, against the scenario goals of ``analysis.validate`` (positions, angles, speeds and
the backlash <= 2 %, currents, torques, forces, power <= 5 %), and the relative error of the
fault's signature feature, measured on the steady part of each run (goal <= 10 %):

==========  =====================================================================================
EMDMD       extra mean i_q over the healthy run (the current the lost flux costs)
EMSE        2nd-electrical-harmonic phasor of i_q minus the healthy one's, |C2_f - C2_h|,
            C_n = 2 mean(x e^(-j n theta_e)) over whole electrical periods
EMTTS       fundamental amplitude of the common-node (zero-sequence) current |C1(i_0)|
MBDO        lost half-wave of the open switch's phase: 1 - (mean of the half-wave the switch
            carried) / (the same in the healthy run), on the phase current
MTEL        extra mean DC power over the healthy run
V22         RMS of the common-node current (all faults at once on ``fault_mechanical``: the rotor
            reverses within about one electrical period, so C_1 over the window is no fundamental:
            for the hifi run it is 0.05 A, the near-cancellation of a 0.30 A leak of the current's
            mean through mean(e^(-j theta_e)) = 0.35 and a 0.35 A projection of the rest, of a
            0.97 A RMS current), and the lost half-wave
MTBCKL /    dead zone: median of (x_r - x_s(beta) - F_rod / k_t) with the rod force pushing,
REBCKL      minus the median with it pulling (x_s through the exact linkage, k_t the
            rod/surface stiffness): the free play between the contacts
==========  =====================================================================================

A missed goal is reported as missed with its figure; nothing here loosens a goal.
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path

import numpy as np

from ironbird.analysis.metrics import compare_results
from ironbird.analysis.validate import GOALS, TIGHT

SIGNATURE_GOAL = 0.10
ELEC, MECH = "fault_electrical", "fault_mechanical"
ELEC_WINDOW_S = 0.06  # steady from here to the end
MECH_WINDOW_S = 0.05

SCENARIOS = {
    ELEC: {
        "scenario": {
            "name": ELEC,
            "description": "fault validation: 150 rad/s against 3 N*m, speed mode",
            "duration_s": 0.12,
            "key_signals": ["i_q_a", "i_a_a", "motor_torque_nm"],
        },
        "initial": {"rod_position_m": -0.017},
        "inputs": {
            "mode": "speed",
            "speed_cmd_rad_s": {"kind": "step", "time_s": 0.005, "final": 150.0},
            "motor_load_torque_nm": 3.0,
        },
    },
    MECH: {
        "scenario": {
            "name": MECH,
            "description": "fault validation: 1 mm / 4 Hz rod sine against a 300 N*m hinge moment",
            "duration_s": 0.3,
            "key_signals": ["rod_position_m", "rod_force_n", "i_q_a"],
        },
        "initial": {"rod_position_m": 0.0},
        "inputs": {
            "mode": "position",
            "position_cmd_m": {"kind": "sine", "amplitude": 0.001, "frequency_hz": 4.0},
            "hinge_moment_nm": {"kind": "sine", "amplitude": 300.0, "frequency_hz": 4.0},
        },
    },
}

# (code, scenario, signals, signature, [(label, inputs, parameter overrides), ...])
_BK2 = ("kinematics.rod_end_backlash_m=3e-4", "faults.backlash_wear_rate_m_per_j=2e-6")
CASES = (
    (
        "EMDMD",
        ELEC,
        ("i_q_a", "i_a_a", "motor_torque_nm", "rotor_speed_rad_s", "dc_power_w"),
        "extra_mean_iq",
        (("s = 0.1", {"magnet_degradation": 0.1}, ()), ("s = 0.2", {"magnet_degradation": 0.2}, ())),
    ),
    (
        "EMSE",
        ELEC,
        ("i_d_a", "i_q_a", "i_a_a", "motor_torque_nm", "rotor_speed_rad_s"),
        "iq_second_harmonic",
        (("e = 0.15", {"eccentricity": 0.15}, ()), ("e = 0.3", {"eccentricity": 0.3}, ())),
    ),
    (
        "EMTTS",
        ELEC,
        ("common_node_current_a", "i_a_a", "i_b_a", "i_q_a", "motor_torque_nm", "dc_power_w"),
        "zero_sequence_fundamental",
        (
            ("W = 0.02", {"tts_onset": 1.0}, ("faults.tts_initial_fraction=0.02",)),
            ("W = 0.05", {"tts_onset": 1.0}, ("faults.tts_initial_fraction=0.05",)),
        ),
    ),
    (
        "MBDO",
        ELEC,
        ("i_a_a", "i_b_a", "i_c_a", "i_q_a", "motor_torque_nm", "dc_power_w"),
        "lost_half_wave",
        (("a upper (1)", {"switch_open": 1.0}, ()), ("b lower (4)", {"switch_open": 4.0}, ())),
    ),
    (
        "MTEL",
        MECH,
        ("i_q_a", "dc_power_w", "rod_position_m", "rod_force_n", "friction_torque_nm"),
        "extra_mean_dc_power",
        (("s = 0.1", {"efficiency_loss": 0.1}, ()), ("s = 0.2", {"efficiency_loss": 0.2}, ())),
    ),
    (
        "MTBCKL",
        MECH,
        ("rod_position_m", "surface_angle_rad", "rod_force_n", "backlash_m", "i_q_a"),
        "dead_zone",
        (
            ("b0 = 0.1 mm", {"backlash_fault": 1.0}, ("kinematics.rod_end_backlash_m=1e-4",)),
            ("b0 = 0.3 mm, fast wear", {"backlash_fault": 1.0}, _BK2),
        ),
    ),
    (
        "REBCKL",
        MECH,
        ("rod_position_m", "surface_angle_rad", "rod_force_n", "backlash_m", "i_q_a"),
        "dead_zone",
        (
            ("b0 = 0.1 mm", {"backlash_fault": 2.0}, ("kinematics.rod_end_backlash_m=1e-4",)),
            ("b0 = 0.3 mm, fast wear", {"backlash_fault": 2.0}, _BK2),
        ),
    ),
)
ALL_SIGNALS = (
    "i_q_a",
    "i_a_a",
    "common_node_current_a",
    "motor_torque_nm",
    "rod_position_m",
    "surface_angle_rad",
    "rod_force_n",
    "dc_power_w",
)
# (V22 holds the healthy rod-end backlash, 0 in the reference set: no dead zone to measure)
ALL_SIGNATURES = ("zero_sequence_rms", "lost_half_wave")
SIGNATURE_UNITS = {
    "extra_mean_iq": "A",
    "iq_second_harmonic": "A",
    "zero_sequence_fundamental": "A",
    "zero_sequence_rms": "A",
    "lost_half_wave": "1",
    "extra_mean_dc_power": "W",
    "dead_zone": "m",
}
SIGNAL_TIGHT = (*TIGHT, "backlash_m")
#: the signatures measured against the same model's healthy run
NEEDS_HEALTHY = ("extra_mean_iq", "iq_second_harmonic", "lost_half_wave", "extra_mean_dc_power")


def signal_goal(name: str) -> float:
    return GOALS["tight_nrmse"] if name in SIGNAL_TIGHT else GOALS["loose_nrmse"]


def fault_scenario(kind: str, fault_inputs: dict):
    """The test scenario ``kind`` with the fault inputs held from t = 0 (a Scenario)."""
    from ironbird.scenarios.scenario import parse_scenario

    doc = json.loads(json.dumps(SCENARIOS[kind]))
    doc["inputs"].update({k: float(v) for k, v in fault_inputs.items()})
    return parse_scenario(doc, f"fault validation scenario {kind}")


# ---- signature features -------------------------------------------------------------------------


def _window(res, t0):
    return res.time_s >= t0


def harmonic(res, name, n, t0):
    """C_n = 2 mean(x e^(-j n theta_e)) over whole electrical periods after t0."""
    p = res.metadata["parameters"]["motor"]["pole_pairs"]
    k = _window(res, t0)
    th = p * res["rotor_angle_rad"][k]
    x = res[name][k]
    turns = np.floor((th - th[0]) / (2 * math.pi))
    whole = turns < turns[-1] if turns[-1] >= 1 else np.ones_like(turns, dtype=bool)
    return 2.0 * np.mean(x[whole] * np.exp(-1j * n * th[whole]))


def half_wave_area(res, switch: int, t0):
    """Mean over the window of the phase current's half-wave that switch 1..6 carries [A]."""
    phase = "abc"[(switch - 1) // 2]
    i = res[f"i_{phase}_a"][_window(res, t0)]
    return float(np.mean(np.clip(i if switch % 2 == 1 else -i, 0.0, None)))


def lost_half_wave(res, healthy, switch: int, t0):
    """1 - the half-wave the open switch carried / the same half-wave of the healthy run."""
    ref = half_wave_area(healthy, switch, t0)
    return 1.0 - half_wave_area(res, switch, t0) / ref if ref > 0.0 else math.nan


def dead_zone(res, ps, t0, share=0.2):
    """Free play [m] between the rod and the surface side, from the contact branches."""
    es, rs, b0 = (
        ps["kinematics.hinge_to_airframe_m"],
        ps["kinematics.hinge_to_rod_end_m"],
        ps["kinematics.neutral_angle_rad"],
    )
    k = _window(res, t0)
    beta = res["surface_angle_rad"][k]
    x_s = np.sqrt(es * es + rs * rs - 2 * es * rs * np.cos(beta + b0)) - math.sqrt(
        es * es + rs * rs - 2 * es * rs * math.cos(b0)
    )
    f = res["rod_force_n"][k]
    lost = res["rod_position_m"][k] - x_s - f / ps["kinematics.stiffness_n_per_m"]
    thr = share * float(np.max(np.abs(f)))
    push, pull = f > thr, f < -thr
    if not (np.any(push) and np.any(pull)):
        return math.nan
    return float(np.median(lost[push]) - np.median(lost[pull]))


def signature(kind, res, healthy, ps, inputs) -> float:
    """The signature feature ``kind`` of run ``res`` (``healthy``: the same model's healthy run)."""
    if kind == "extra_mean_iq":
        k = _window(res, ELEC_WINDOW_S)
        return float(np.mean(res["i_q_a"][k]) - np.mean(healthy["i_q_a"][_window(healthy, ELEC_WINDOW_S)]))
    if kind == "iq_second_harmonic":
        return float(
            abs(harmonic(res, "i_q_a", 2, ELEC_WINDOW_S) - harmonic(healthy, "i_q_a", 2, ELEC_WINDOW_S))
        )
    t0 = ELEC_WINDOW_S if res.metadata["scenario_name"] == ELEC else MECH_WINDOW_S
    if kind == "zero_sequence_fundamental":
        return float(abs(harmonic(res, "common_node_current_a", 1, t0)))
    if kind == "zero_sequence_rms":
        return float(np.sqrt(np.mean(res["common_node_current_a"][_window(res, t0)] ** 2)))
    if kind == "lost_half_wave":
        return lost_half_wave(res, healthy, int(inputs.get("switch_open", 1)), t0)
    if kind == "extra_mean_dc_power":
        k = _window(res, t0)
        return float(np.mean(res["dc_power_w"][k]) - np.mean(healthy["dc_power_w"][_window(healthy, t0)]))
    if kind == "dead_zone":
        return dead_zone(res, ps, t0)
    raise ValueError(f"unknown signature {kind!r}")


# ---- runs -----------------------------------------------------------------------------------------


def _say(progress, text):
    if progress is not None:
        print(text, file=progress, flush=True)


def _run_pair(scenario, ps, progress, label):
    from ironbird.hifi import simulate_hifi
    from ironbird.sim.simulate import simulate

    _say(progress, f"[validate --faults] {label}: high-fidelity run ...")
    t0 = time.perf_counter()
    hifi = simulate_hifi(scenario, ps, progress=progress)
    t_h = time.perf_counter() - t0
    rt = simulate(scenario, ps, level="full")
    _say(progress, f"[validate --faults] {label}: done ({t_h:.1f} s hifi wall)")
    return hifi, rt


def _signal_rows(hifi, rt, names):
    keep = [s for s in names if s in hifi and s in rt and np.ptp(hifi[s]) > 0.0]
    rows = compare_results(hifi, rt, keep)
    for r in rows:
        r["goal_nrmse"] = signal_goal(r["name"])
        r["pass"] = bool(r["nrmse"] <= r["goal_nrmse"])
    return rows


def _sig_row(kind, hifi, rt, healthy, ps, inputs):
    a = signature(kind, hifi, healthy.get("hifi"), ps, inputs)
    b = signature(kind, rt, healthy.get("rt"), ps, inputs)
    err = abs(b - a) / abs(a) if a != 0.0 and math.isfinite(a) and math.isfinite(b) else math.nan
    return {
        "name": kind,
        "unit": SIGNATURE_UNITS[kind],
        "hifi": a,
        "rt": b,
        "error": err,
        "goal": SIGNATURE_GOAL,
        "pass": bool(math.isfinite(err) and err <= SIGNATURE_GOAL),
    }


def run_fault_validation(params=None, faults=None, report_dir=None, progress=None, severities=(0, 1)) -> dict:
    """Run every fault (or the codes in ``faults``; "V22" for all at once) on both models, at
    the severities of ``CASES`` numbered in ``severities``."""
    from ironbird.errors import InputError
    from ironbird.params import load_params
    from ironbird.sim.levels import get_level

    ps = load_params(params) if params is None or isinstance(params, (str, Path)) else params
    codes = [c[0] for c in CASES] + ["V22"]
    wanted = codes if not faults else list(faults)
    for w in wanted:
        if w not in codes:
            from ironbird.errors import close_match

            raise InputError(
                "validate",
                "--fault",
                "unknown fault code",
                value=w,
                allowed=", ".join(codes),
                suggestion=close_match(w, codes),
            )
    t_start = time.perf_counter()
    healthy = {}

    def base(kind):
        if kind not in healthy:
            h, r = _run_pair(fault_scenario(kind, {}), ps, progress, f"{kind} healthy")
            healthy[kind] = {"hifi": h, "rt": r}
        return healthy[kind]

    runs = []
    for code, kind, names, sig, cases in CASES:
        if code not in wanted:
            continue
        for label, inputs, overrides in (sv for i, sv in enumerate(cases) if i in severities):
            hb = base(kind) if sig in NEEDS_HEALTHY else {}
            pf = ps.with_overrides(list(overrides)) if overrides else ps
            hb_use = hb
            if overrides and sig in ("extra_mean_iq", "extra_mean_dc_power", "iq_second_harmonic"):
                pair = _run_pair(fault_scenario(kind, {}), pf, progress, label)
                hb_use = {"hifi": pair[0], "rt": pair[1]}
            hifi, rt = _run_pair(fault_scenario(kind, inputs), pf, progress, f"{code} {label}")
            runs.append(
                {
                    "fault": code,
                    "severity": label,
                    "scenario": kind,
                    "inputs": inputs,
                    "overrides": list(overrides),
                    "signals": _signal_rows(hifi, rt, names),
                    "signatures": [_sig_row(sig, hifi, rt, hb_use, pf, inputs)],
                    "hifi": hifi,
                    "rt": rt,
                    "energy_balance_hifi": float(hifi.metadata["energy_balance_relative_error"]),
                }
            )
    if "V22" in wanted:
        inputs = dict(get_level("V22").fault_inputs)
        hb = base(MECH)
        hifi, rt = _run_pair(fault_scenario(MECH, inputs), ps, progress, "V22 all faults")
        runs.append(
            {
                "fault": "V22",
                "severity": "all at once",
                "scenario": MECH,
                "inputs": inputs,
                "overrides": [],
                "signals": _signal_rows(hifi, rt, ALL_SIGNALS),
                "signatures": [_sig_row(s, hifi, rt, hb, ps, inputs) for s in ALL_SIGNATURES],
                "hifi": hifi,
                "rt": rt,
                "energy_balance_hifi": float(hifi.metadata["energy_balance_relative_error"]),
            }
        )
    rep = {
        "params": str(ps.source),
        "goals": {
            "signature_relative_error": SIGNATURE_GOAL,
            "tight_nrmse": GOALS["tight_nrmse"],
            "loose_nrmse": GOALS["loose_nrmse"],
        },
        "runs": runs,
        "wall_s": time.perf_counter() - t_start,
    }
    rep["all_pass"] = all(r["pass"] for run in runs for r in run["signals"] + run["signatures"])
    if report_dir is not None:
        rep["report"] = str(write_fault_report(rep, report_dir))
    return rep


# ---- output ---------------------------------------------------------------------------------------


def to_json(rep: dict) -> dict:
    def f(x):
        return None if isinstance(x, float) and not math.isfinite(x) else x

    out = {k: v for k, v in rep.items() if k != "runs"}
    out["runs"] = [
        {
            **{k: v for k, v in run.items() if k not in ("hifi", "rt", "signals", "signatures")},
            "signals": [{k: f(v) for k, v in r.items()} for r in run["signals"]],
            "signatures": [{k: f(v) for k, v in r.items()} for r in run["signatures"]],
        }
        for run in rep["runs"]
    ]
    return out


def dumps_json(rep: dict) -> str:
    return json.dumps(to_json(rep), indent=2)


def _pct(x):
    return "n/a" if x is None or not math.isfinite(x) else f"{100 * x:.2f} %"


def format_text(rep: dict) -> str:
    lines = ["Fault validation: real-time model vs high-fidelity model (hifi the reference)", ""]
    for run in rep["runs"]:
        head = f"{run['fault']} {run['severity']} ({run['scenario']})"
        lines.append(head)
        for s in run["signatures"]:
            lines.append(
                f"  signature {s['name']:<26} hifi {s['hifi']:.5g} {s['unit']}, rt {s['rt']:.5g} "
                f"{s['unit']}: error {_pct(s['error'])} (goal <= {100 * s['goal']:.0f} %) "
                f"{'pass' if s['pass'] else 'MISSED'}"
            )
        for r in run["signals"]:
            lines.append(
                f"  NRMSE {r['name']:<28} {_pct(r['nrmse']):>10} (goal <= {100 * r['goal_nrmse']:.0f} %) "
                f"{'pass' if r['pass'] else 'MISSED'}"
            )
    n = sum(len(r["signals"]) + len(r["signatures"]) for r in rep["runs"])
    ok = sum(x["pass"] for r in rep["runs"] for x in r["signals"] + r["signatures"])
    lines.append("")
    lines.append(f"{ok} / {n} figures within their goals; {rep['wall_s']:.0f} s")
    if "report" in rep:
        lines.append(f"report: {rep['report']}")
    return "\n".join(lines)


def write_fault_report(rep: dict, report_dir) -> Path:
    """``report_dir/fault_validation.md`` with one overlay plot per fault and severity."""
    from ironbird.plots import plot_overlay

    d = Path(report_dir)
    d.mkdir(parents=True, exist_ok=True)
    w = ["# ironbird fault validation: real-time model vs high-fidelity model", ""]
    w.append(
        f"Parameter set `{rep['params']}`; reference: the high-fidelity model.  Goals: signature "
        "features within 10 %; NRMSE <= 2 % on positions, angles, speeds and the backlash, <= 5 % "
        "on currents, torques, forces and power."
    )
    w.append("")
    w.append("| fault | severity | signature | hifi | real-time | error | worst signal NRMSE | result |")
    w.append("|---|---|---|---:|---:|---:|---|---|")
    for run in rep["runs"]:
        worst = max(run["signals"], key=lambda r: r["nrmse"] / r["goal_nrmse"], default=None)
        ok = all(x["pass"] for x in run["signals"] + run["signatures"])
        for s in run["signatures"]:
            w.append(
                f"| {run['fault']} | {run['severity']} | {s['name']} | {s['hifi']:.4g} {s['unit']} | "
                f"{s['rt']:.4g} {s['unit']} | {_pct(s['error'])} | "
                + (f"`{worst['name']}` {_pct(worst['nrmse'])}" if worst else "-")
                + f" | {'pass' if ok else 'MISSED'} |"
            )
    w.append("")
    for i, run in enumerate(rep["runs"]):
        w.append(f"## {run['fault']} {run['severity']}")
        w.append("")
        w.append(
            f"Scenario `{run['scenario']}`, inputs {run['inputs']}"
            + (f", overrides {run['overrides']}" if run["overrides"] else "")
            + f"; hifi energy balance closing error {run['energy_balance_hifi']:.2e}."
        )
        w.append("")
        w.append("| signal | NRMSE | goal | R^2 | max abs error | result |")
        w.append("|---|---:|---:|---:|---:|---|")
        for r in run["signals"]:
            w.append(
                f"| `{r['name']}` | {_pct(r['nrmse'])} | {100 * r['goal_nrmse']:.0f} % | {r['r2']:.5f} | "
                f"{r['max_abs_error']:.4g} | {'pass' if r['pass'] else 'MISSED'} |"
            )
        w.append("")
        img = f"fault_{i:02d}_{run['fault']}.png"
        plot_overlay(
            run["hifi"],
            run["rt"],
            d / img,
            [r["name"] for r in run["signals"]],
            labels=("hifi", "real-time"),
            title=f"{run['fault']} {run['severity']}: hifi (solid) vs real-time (dashed)",
        )
        w.append(f"![{run['fault']} {run['severity']}]({img})")
        w.append("")
    path = d / "fault_validation.md"
    path.write_text("\n".join(w) + "\n", encoding="utf-8")
    return path
