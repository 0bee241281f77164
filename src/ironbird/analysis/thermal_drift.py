"""Thermal feedback study: a long loaded run with the feedback on and off, and the real-time vs
hifi cross-check of the drift (docs/model.md, "Thermal feedback").

``FEEDBACK_ON`` are the parameter overrides that switch the three feedback paths on with the values
whose sources ``docs/reference-actuator.md`` gives (the reference set ships them at 0: the
isothermal model of the paper, bit for bit).  ``long_run`` cycles the built-in ``flight_profile``
(10 s of manoeuvres under a hinge moment of up to 235 N*m) for ``duration_s`` on the lane kernel,
one lane with the feedback and one without, and returns the per-cycle figures; ``hot_vs_cold``
runs a short window of the same profile on the real-time and the hifi model at two uniform
temperatures and returns the change of the current, speed and tracking error each model shows.

    python -m ironbird.analysis.thermal_drift [--minutes 10] [--out docs/figures] [--json]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

#: the three feedback paths on (copper R(T), NdFeB psi(T) with the rotor node, screw lubricant)
FEEDBACK_ON = (
    "thermal.copper_temperature_coefficient_per_k=0.00393",
    "thermal.magnet_temperature_coefficient_per_k=-0.0012",
    "thermal.lubricant_viscosity_coefficient_per_k=0.034",
    "thermal.magnet_to_winding_conductance_w_per_k=1.3",
    "thermal.magnet_to_housing_conductance_w_per_k=0.5",
    "thermal.rotor_loss_share=0.2",
)

SIGNALS = (
    "rod_position_m",
    "position_setpoint_m",
    "rotor_speed_rad_s",
    "i_q_a",
    "winding_temperature_k",
    "housing_temperature_k",
    "magnet_temperature_k",
    "screw_temperature_k",
    "friction_torque_nm",
)
CYCLE_S = 10.0  # the flight_profile scenario
SETTLE_S = 0.5  # left out of the figures: the recording's anti-alias filters settle (the profile holds)


def cycled_frames(duration_s: float, hinge_scale: float = 1.0) -> np.ndarray:
    """Frame inputs (500 Hz) of flight_profile repeated for duration_s, the hinge moment scaled."""
    from ironbird.core.catalog import FRAME_RATE_HZ
    from ironbird.scenarios import load_scenario

    sc = load_scenario("flight_profile")
    n = int(round(duration_s * FRAME_RATE_HZ))
    t = np.arange(n) / FRAME_RATE_HZ
    from ironbird.core import layout as L

    f = sc.inputs_at(np.mod(t, CYCLE_S))
    f[:, L.IN_HINGE_MOMENT] *= hinge_scale
    return f


def _cycle_figures(t, sig) -> dict:
    """Per 10 s cycle: rms q current, peak rotor speed, rms tracking error, end temperatures."""
    k = np.floor(t / CYCLE_S + 1e-9).astype(int)
    k[t < SETTLE_S] = -1  # the recording's anti-alias filters start from zero
    out: dict = {k_: [] for k_ in ("t_s", "iq_rms_a", "speed_peak_rad_s", "err_rms_m", "err_peak_m")}
    for name in ("winding_temperature_k", "magnet_temperature_k", "screw_temperature_k"):
        out[name] = []
    err = sig["position_setpoint_m"] - sig["rod_position_m"]
    for c in range(int(k.max()) + 1):
        m = k == c
        if m.sum() < 10:
            continue
        out["t_s"].append(float(t[m][-1]))
        out["iq_rms_a"].append(float(np.sqrt(np.mean(sig["i_q_a"][m] ** 2))))
        out["speed_peak_rad_s"].append(float(np.max(np.abs(sig["rotor_speed_rad_s"][m]))))
        out["err_rms_m"].append(float(np.sqrt(np.mean(err[m] ** 2))))
        out["err_peak_m"].append(float(np.max(np.abs(err[m]))))
        for name in ("winding_temperature_k", "magnet_temperature_k", "screw_temperature_k"):
            out[name].append(float(sig[name][m][-1]))
    return out


def long_run(
    duration_s: float = 600.0, record_rate_hz: float = 100.0, params=None, hinge_scale: float = 1.0
) -> dict:
    """The cycled flight profile with the feedback on and off (two lanes of one lane-kernel call):
    the recorded signals and the per-cycle figures of each."""
    from ironbird.params import load_params
    from ironbird.sim.batch import Instance, simulate_batch

    base = params if params is not None else load_params()
    frames = cycled_frames(duration_s, hinge_scale)
    insts = [Instance(base.with_overrides(list(FEEDBACK_ON)), "full", frames), Instance(base, "full", frames)]
    on, off = simulate_batch(insts, SIGNALS, record_rate_hz, kernel="batch")
    for r in (on, off):
        if r.status_counts.get("nonfinite_resets", 0):
            raise RuntimeError("thermal drift run: a state turned non-finite (safe-state reset)")
    return {
        "t_s": on.t_s,
        "on": on.signals,
        "off": off.signals,
        "cycles_on": _cycle_figures(on.t_s, on.signals),
        "cycles_off": _cycle_figures(off.t_s, off.signals),
        "energy_balance_on": on.energy_balance,
        "energy_balance_off": off.energy_balance,
        "hinge_scale": hinge_scale,
    }


def _window_figures(res, t0: float, t1: float) -> dict:
    t = np.asarray(res.time_s)
    m = (t >= t0) & (t <= t1)
    err = np.asarray(res["position_setpoint_m"]) - np.asarray(res["rod_position_m"])
    iq = np.asarray(res["i_q_a"])
    w = np.asarray(res["rotor_speed_rad_s"])
    return {
        "iq_rms_a": float(np.sqrt(np.mean(iq[m] ** 2))),
        "speed_rms_rad_s": float(np.sqrt(np.mean(w[m] ** 2))),
        "err_rms_m": float(np.sqrt(np.mean(err[m] ** 2))),
        "friction_rms_nm": float(np.sqrt(np.mean(np.asarray(res["friction_torque_nm"])[m] ** 2))),
    }


def hot_vs_cold(
    hot_k: float = 373.15, duration_s: float = 1.6, t0_s: float = 0.5, scenario: str = "flight_profile"
) -> dict:
    """The change of rms current, speed, tracking error and friction between a cold (T_ref) and a
    hot (``hot_k`` everywhere: ambient and every node) start, on the real-time full level and on
    the hifi model, both with the feedback on: {model: {"cold": ..., "hot": ..., "change": ...}}."""
    from ironbird.hifi import simulate_hifi
    from ironbird.params import load_params
    from ironbird.scenarios import load_scenario
    from ironbird.sim.simulate import simulate

    sc = load_scenario(scenario)
    out: dict = {}
    for model in ("rt", "hifi"):
        figs = {}
        for label, t_k in (("cold", None), ("hot", hot_k)):
            ov = list(FEEDBACK_ON)
            if t_k is not None:
                ov.append(f"thermal.ambient_temperature_k={t_k}")
            ps = load_params(overrides=ov)
            if model == "rt":
                res = simulate(sc, params=ps, level="full")
            else:
                res = simulate_hifi(sc, ps, duration_s=duration_s)
            figs[label] = _window_figures(res, t0_s, duration_s)
        figs["change"] = {k: figs["hot"][k] / figs["cold"][k] - 1.0 for k in figs["cold"]}
        out[model] = figs
    return out


def plot(study: dict, path: Path, params=None) -> None:
    """Temperatures; the feedback factors R/R_ref, psi/psi_ref, nu/nu_ref; the per-cycle rms current
    on and off; the per-cycle change on vs off of current, peak speed and tracking error."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ironbird.params import load_params

    ps = (params if params is not None else load_params()).with_overrides(list(FEEDBACK_ON))
    t_ref = ps["thermal.reference_temperature_k"]
    keep = study["t_s"] >= SETTLE_S
    t = study["t_s"][keep] / 60.0
    on = {k: np.asarray(v)[keep] for k, v in study["on"].items()}
    fig, ax = plt.subplots(2, 2, figsize=(11, 7.5), constrained_layout=True)
    a = ax[0, 0]
    for name, lab in (
        ("winding_temperature_k", "winding"),
        ("housing_temperature_k", "housing"),
        ("magnet_temperature_k", "magnet"),
        ("screw_temperature_k", "screw"),
    ):
        a.plot(t, on[name] - 273.15, label=lab)
    a.set_xlabel("time [min]")
    a.set_ylabel("temperature [degC]")
    a.set_title("thermal network (feedback on)")
    a.legend()
    a = ax[0, 1]
    fr = 1 + ps["thermal.copper_temperature_coefficient_per_k"] * (on["winding_temperature_k"] - t_ref)
    fp = 1 + ps["thermal.magnet_temperature_coefficient_per_k"] * (on["magnet_temperature_k"] - t_ref)
    fn = np.exp(-ps["thermal.lubricant_viscosity_coefficient_per_k"] * (on["screw_temperature_k"] - t_ref))
    a.plot(t, 100 * (fr - 1), label="R(T_w)/R_ref - 1")
    a.plot(t, 100 * (fp - 1), label="psi(T_m)/psi_ref - 1")
    a.plot(t, 100 * (fn - 1), label="nu(T_s)/nu_ref - 1 (screw drags)")
    a.set_xlabel("time [min]")
    a.set_ylabel("[%]")
    a.set_title("feedback factors")
    a.legend()
    con, coff = study["cycles_on"], study["cycles_off"]
    tc = np.asarray(con["t_s"]) / 60.0
    a = ax[1, 0]
    a.plot(tc, con["iq_rms_a"], "o-", ms=3, label="feedback on")
    a.plot(tc, coff["iq_rms_a"], "s-", ms=3, label="feedback off (isothermal)")
    a.set_xlabel("time [min]")
    a.set_ylabel("[A]")
    a.set_title("rms q current per 10 s cycle")
    a.legend()
    a = ax[1, 1]
    for key, lab in (
        ("iq_rms_a", "rms q current"),
        ("speed_peak_rad_s", "peak rotor speed"),
        ("err_rms_m", "rms tracking error"),
    ):
        a.plot(tc, 100 * (np.asarray(con[key]) / np.asarray(coff[key]) - 1), "o-", ms=3, label=lab)
    a.axhline(0.0, color="0.6", lw=0.8)
    a.set_xlabel("time [min]")
    a.set_ylabel("on / off - 1 [%]")
    a.set_title("per-cycle drift: feedback on vs off")
    a.legend()
    fig.suptitle(
        f"flight_profile cycled, hinge moment x{study.get('hinge_scale', 1.0):g}, full level: "
        "thermal feedback on vs off"
    )
    fig.savefig(path, dpi=110)
    plt.close(fig)


def summary(study: dict) -> dict:
    """First vs last cycle, on and off."""
    s: dict = {}
    for mode in ("on", "off"):
        c = study[f"cycles_{mode}"]
        s[mode] = {
            k: {"first": c[k][0], "last": c[k][-1], "change": c[k][-1] / c[k][0] - 1.0}
            for k in ("iq_rms_a", "speed_peak_rad_s", "err_rms_m", "err_peak_m")
        }
        s[mode]["end_temperatures_k"] = {
            k: c[k][-1] for k in ("winding_temperature_k", "magnet_temperature_k", "screw_temperature_k")
        }
    s["energy_balance_on"] = study["energy_balance_on"]
    s["energy_balance_off"] = study["energy_balance_off"]
    return s


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=10.0, help="length of the cycled run (default 10)")
    ap.add_argument("--hinge-scale", type=float, default=1.0, help="hinge moment multiplier (default 1)")
    ap.add_argument("--out", type=Path, default=None, help="directory for thermal_drift.png")
    ap.add_argument("--no-hifi", action="store_true", help="skip the RT vs hifi hot/cold cross-check")
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    a = ap.parse_args(argv)
    print(
        f"cycled flight_profile, {a.minutes:g} min, hinge moment x{a.hinge_scale:g}, feedback on and off ...",
        file=sys.stderr,
        flush=True,
    )
    study = long_run(60.0 * a.minutes, hinge_scale=a.hinge_scale)
    rep = {"long_run": summary(study)}
    if a.out is not None:
        a.out.mkdir(parents=True, exist_ok=True)
        plot(study, a.out / "thermal_drift.png")
        print(f"wrote {a.out / 'thermal_drift.png'}", file=sys.stderr)
    if not a.no_hifi:
        print("hot vs cold, real-time and hifi ...", file=sys.stderr, flush=True)
        rep["hot_vs_cold"] = hot_vs_cold()
    if a.json:
        print(json.dumps(rep, indent=1, default=lambda v: None if not math.isfinite(v) else v))
    else:
        for mode in ("on", "off"):
            r = rep["long_run"][mode]
            print(f"feedback {mode}:")
            for k in ("iq_rms_a", "speed_peak_rad_s", "err_rms_m", "err_peak_m"):
                f = r[k]
                print(f"  {k:18s} first {f['first']:.6g}  last {f['last']:.6g}  ({100 * f['change']:+.2f} %)")
            print("  end temperatures [K]", {k: round(v, 2) for k, v in r["end_temperatures_k"].items()})
        if "hot_vs_cold" in rep:
            for model, f in rep["hot_vs_cold"].items():
                print(model, {k: f"{100 * v:+.2f} %" for k, v in f["change"].items()})
    return 0


if __name__ == "__main__":
    sys.exit(main())
