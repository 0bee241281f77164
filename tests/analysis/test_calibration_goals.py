"""The issue's goals on hifi records: from every parameter 30 % off, on high-fidelity records with
the PRBS sensor noise and the inverter dead time on, R, L_d, L_q, psi within 3 %, J_e within 5 %,
the friction parameters within 10 % where identifiable, and the calibrated real-time model
meeting the validation goals on a scenario not used in the fit (position_loop).

NOT MET YET (strict xfail, so that this fails once it passes and the marker must go): every
identifiable parameter outside the table below must come within 10 %, and two stages miss that.
The electrical stage's leg voltage error (the dead time standing for the sum with the device drop)
is 16.8 % low (model error where the phase currents pass through zero: docs/calibration.md), and
the friction below; R, L_d, L_q, psi are met (test_calibration_electrical.py: on current_loop and
the calibration's own electrical_fw, R +2.43 %, L_d -0.03 %, L_q -0.39 %, psi -0.01 %), J_e -1.8 %
and the held-out position_loop passes, but on speed_loop the friction parameters do not come
within 10 %: measured (examples/calibrate_from_hifi.py, reference set, seed 1234567891, hifi rtol
1e-5) eta_d -9.1 %, eta_i +16.7 % (both "identifiable"), T_NLD -53 % and pivot viscous +53 %
("weakly"), T_NDB -61 % ("identifiable"), pivot Coulomb "not" identifiable (kept); the mechanical
residuals are at the noise (rotor speed 0.34, i_q 1.08, torque 1.02 x noise) with a condition
number of 130: speed_loop does not separate the Table 3 friction terms from each other and from
the pivot friction.
"""

import pytest

from ironbird.analysis.calibration import STAGES, calibrate, scenario_file
from ironbird.params import load_params
from ironbird.scenarios import load_scenario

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
    reason="dead-time voltage -17 %, friction: eta_i +17 %, T_NDB -61 % (measured, see the docstring)",
)
def test_goals_on_hifi_records_from_30_percent_off():
    from ironbird.hifi import simulate_hifi

    fw = load_scenario(scenario_file("electrical_fw"))
    records = [(sc, simulate_hifi(sc, TRUE)) for sc in ("current_loop", "speed_loop")]
    records.append(("electrical_fw", simulate_hifi(fw, TRUE)))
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
