"""Calibrate the real-time model from high-fidelity records: the worked example of the README.

1. The high-fidelity model (ironbird.hifi: dead time on, the sensor chain's +-2 LSB PRBS noise on)
   makes the reference records of the first two stages (current_loop and the calibration's own
   electrical_fw, which excites the d axis by field weakening; speed_loop and the calibration's
   own friction_4q, four quadrants of speed and hinge moment at three speeds) and of a held-out
   scenario (position_loop, not used in the fit) -- what
   ``ironbird simulate SCENARIO --model hifi --set sensors.noise_enabled=true --out F.parquet``
   writes.
2. A start parameter set: every electrical and mechanical parameter of the stages 30 % off
   (alternating signs).
3. ``calibrate``: identifiability, fit, intervals, residuals per stage, the held-out validation
   and the report with the before/after overlays (DIR/report/calibration.md and .html).

The same from the command line:

    N="--set sensors.noise_enabled=true --set sensors.noise_seed=1234567891 --set hifi.rtol=1e-5"
    ironbird simulate current_loop --model hifi $N --out ref/current_loop.parquet
    FW=$(python -c "import ironbird.analysis.calibration as c; print(c.scenario_file('electrical_fw'))")
    ironbird simulate "$FW" --model hifi $N --out ref/electrical_fw.parquet
    ironbird simulate speed_loop --model hifi $N --out ref/speed_loop.parquet
    F4=$(python -c "import ironbird.analysis.calibration as c; print(c.scenario_file('friction_4q'))")
    ironbird simulate "$F4" --model hifi $N --out ref/friction_4q.parquet
    ironbird simulate position_loop --model hifi $N --out held/position_loop.parquet
    ironbird calibrate ref --stages electrical,mechanical --params start.toml --validate held \\
        --out calibrated.toml --report report

Argument: the output folder (default ./calibrate_from_hifi).
"""

import sys
from pathlib import Path

from ironbird.analysis.calibration import STAGES, calibrate, format_calibration, scenario_file
from ironbird.hifi import simulate_hifi
from ironbird.params import load_params
from ironbird.scenarios import load_scenario

OUT = Path(sys.argv[1]) if len(sys.argv) > 1 else Path("calibrate_from_hifi")
OUT.mkdir(parents=True, exist_ok=True)

truth = load_params(None, ["sensors.noise_enabled=true", "sensors.noise_seed=1234567891", "hifi.rtol=1e-5"])
records = []
for scenario in ("current_loop", "electrical_fw", "speed_loop", "friction_4q", "position_loop"):
    print(f"hifi {scenario} ...", flush=True)
    own = scenario in ("electrical_fw", "friction_4q")  # the calibration's own scenarios
    source = load_scenario(scenario_file(scenario)) if own else scenario
    records.append((scenario, simulate_hifi(source, truth)))
fit_records, held_out = records[:4], records[4:]

names = [n for st in ("electrical", "mechanical") for n in STAGES[st].parameters(truth)]
start = truth.with_overrides(
    [f"{n}={min(truth[n] * (1.3 if k % 2 == 0 else 0.7), truth.spec(n).max)!r}" for k, n in enumerate(names)]
)
(OUT / "start.toml").write_text(start.to_toml(), encoding="utf-8")

rep = calibrate(
    fit_records,
    stages="electrical,mechanical",
    params=start,
    out=OUT / "calibrated.toml",
    n_noise=10,
    validate=held_out,
    report_dir=OUT / "report",
    progress=sys.stderr,
)
print(format_calibration(rep))
print()
print(f"{'parameter':40s} {'truth':>11s} {'start':>11s} {'calibrated':>11s} {'error':>8s}  verdict")
for st in rep["stages"]:
    for p in st["parameters"]:
        if ":" in p["name"]:
            continue
        t = truth[p["name"]]
        v = p["value"] if p["fitted"] else p["initial"]
        err = f"{100 * (v / t - 1):+7.2f} %" if t else f"{v - t:+.3g} {p['unit']}"
        print(
            f"{p['name']:40s} {t:11.5g} {p['initial']:11.5g} {v:11.5g} {err}  "
            f"{p['verdict']}{'' if p['fitted'] else ' (kept)'}"
        )


def leg_voltage_error(ps):
    """What currents and voltages see of the dead time and the device drop: their sum [V]."""
    v_dt = ps["supply.voltage_v"] * ps["inverter.dead_time_s"] * ps["inverter.pwm_frequency_hz"]
    return v_dt + ps["inverter.device_drop_v"]


t, v = leg_voltage_error(truth), leg_voltage_error(rep["params"])
print(
    f"{'leg voltage error V_dc t_dead f_pwm + V_f':40s} {t:11.5g} {leg_voltage_error(start):11.5g} "
    f"{v:11.5g} {100 * (v / t - 1):+7.2f} %  (the identifiable combination)"
)


for st in rep["stages"]:
    for a, w in st["identifiability"].get("combinations", {}).get("surface.pivot_coulomb_nm", {}).items():
        t = truth[a] + w * truth["surface.pivot_coulomb_nm"]
        s = start[a] + w * start["surface.pivot_coulomb_nm"]
        v = rep["params"][a] + w * rep["params"]["surface.pivot_coulomb_nm"]
        label = f"{a.split('.')[-1]} + {w:.4g} T_c"
        err = f"{100 * (v / t - 1):+7.2f} %"
        print(f"{label:40s} {t:11.5g} {s:11.5g} {v:11.5g} {err}  (the identifiable combination)")
