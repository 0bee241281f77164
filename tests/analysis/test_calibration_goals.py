"""The issue's goals on hifi records: from every parameter 30 % off, on high-fidelity records with
the PRBS sensor noise and the inverter dead time on, R, L_d, L_q, psi within 3 %, J_e within 5 %,
the friction parameters within 10 % where identifiable, and the calibrated real-time model
meeting the validation goals on a scenario not used in the fit (position_loop).

NOT MET YET (strict xfail, so that this fails once it passes and the marker must go): measured on
main after the stator-frame hold of the phase voltages (reference set, seed 1234567891, hifi rtol
1e-5), the electrical stage alone on the hifi current_loop from a 30 % start (`calibrate([
("current_loop", simulate_hifi("current_loop", TRUE))], stages="electrical", params=start,
n_noise=0, n_boot=50)`): R -7.3 %, L_d -24 %, L_q +5.0 %, psi +0.08 %, dead time -20 % with the
device drop at 0.21 V for a true 0 (both act as -V sign(i): only their sum is identifiable from
currents and voltages).  Two model differences remain: the real-time motor_torque_nm is the
torque of the step's mean current (energy-consistent) where the hifi samples it at the instant
(0.11 N*m rms on current_loop, half a step of a 22 kA/s current slope; as a sampled output the fit
then gets R -0.5 %, L_q -0.2 %, L_d -19 %, but the energy accounting of an imposed rotor needs the
mean), and forward Euler's cross-coupling w L_q i_q from the start-of-step i_q on the d axis
(i_d 0.025 A rms off the hifi).  Before the hold: R -5.4 %, L_q +4.9 %, L_d -39 %; before the
inverter merge: R -49 %, L_q +22 %.  On speed_loop the Table 3 friction parameters do not come
within 10 % (T_NLD and T_NDB end near 0).
"""

import pytest

from ironbird.analysis.calibration import STAGES, calibrate
from ironbird.params import load_params

TRUE = load_params(None, ["sensors.noise_enabled=true", "sensors.noise_seed=1234567891", "hifi.rtol=1e-5"])
TOL = {
    "motor.resistance_ohm": 0.03,
    "motor.d_inductance_h": 0.03,
    "motor.q_inductance_h": 0.03,
    "motor.flux_linkage_wb": 0.03,
    "motor.ema_inertia_kg_m2": 0.05,
}
FRICTION_TOL = 0.10


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    raises=AssertionError,
    reason="hifi/real-time mismatch: R -7 %, L_d -24 %, friction far off (measured, see docstring)",
)
def test_goals_on_hifi_records_from_30_percent_off():
    from ironbird.hifi import simulate_hifi

    records = [(sc, simulate_hifi(sc, TRUE)) for sc in ("current_loop", "speed_loop")]
    held_out = [("position_loop", simulate_hifi("position_loop", TRUE))]
    names = [n for st in ("electrical", "mechanical") for n in STAGES[st].parameters(TRUE)]
    start = TRUE.with_overrides(
        [
            f"{n}={min(TRUE[n] * (1.3 if k % 2 == 0 else 0.7), TRUE.spec(n).max)!r}"
            for k, n in enumerate(names)
        ]
    )
    rep = calibrate(records, stages="electrical,mechanical", params=start, n_noise=0, validate=held_out)
    got = rep["params"]
    errors = {n: got[n] / TRUE[n] - 1.0 if TRUE[n] else got[n] for n in names}  # 0 V drop: absolute
    for n, tol in TOL.items():
        assert abs(errors[n]) <= tol, errors
    for st in rep["stages"]:
        for p in st["parameters"]:
            if p["name"] not in TOL and p["verdict"] == "identifiable":
                assert abs(errors[p["name"]]) <= FRICTION_TOL, errors
    for v in rep["validation"]:
        assert all(s["pass"] for s in v["signals"]), v["signals"]
