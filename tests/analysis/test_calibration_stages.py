"""The three stages in the paper's order on the real-time model's own records.

Records: the real-time model (the truth is known exactly) on every stage's scenarios (current_loop
and the calibration's electrical_fw, speed_loop and its friction_4q, position_loop) with the sensor
chain's PRBS noise on (+-2 LSB, 12-bit ADCs); the fit's model has no
noise.  Start: every parameter of every stage 30 % off (alternating signs, clipped to the schema
range).  Each stage fixes what the earlier ones found; a parameter found ``not`` identifiable is
kept at its start value.  The electrical parameters and J_e must come within 5 % of the truth (and
within 3 half-widths of their 95 % interval).

Not asserted, because not met (measured after the friction_4q merge): from a 30 % start the
friction fit on the real-time model's own records lands in another minimum: eta_d -10.4 %,
eta_i +17.6 %, T_NLD -3.2 %, T_NDB +31 %, pivot viscous -46 % (pivot Coulomb aliased with the
constant screw torques, kept); the structural stage gives k_t +0.7 %, b_t +11 %, the loading
actuator +11 % / +34 %.  The motor: R -0.03 %, L_d -0.16 %, L_q -0.08 %, psi -0.005 %, J_e -1.8 %.
"""

import pytest

from ironbird.analysis.calibration import ORDER, STAGES, calibrate, scenario_file
from ironbird.params import load_params
from ironbird.scenarios import load_scenario
from ironbird.sim.simulate import simulate

TRUE = load_params(None, ["sensors.noise_enabled=true", "sensors.noise_seed=1234567891"])
RECOVERED = ("motor.resistance_ohm", "motor.d_inductance_h", "motor.q_inductance_h", "motor.flux_linkage_wb")


@pytest.mark.slow
def test_three_stages_in_order_recover_the_motor_and_the_inertia_from_30_percent_off():
    own = ("electrical_fw", "friction_4q")  # the calibration's own scenarios, by file
    records = [
        (sc, simulate(load_scenario(scenario_file(sc)) if sc in own else sc, TRUE))
        for st in ORDER
        for sc in STAGES[st].scenarios
    ]
    names = [n for st in ORDER for n in STAGES[st].parameters(TRUE)]
    start = TRUE.with_overrides(
        [
            f"{n}={min(TRUE[n] * (1.3 if k % 2 == 0 else 0.7), TRUE.spec(n).max)!r}"
            for k, n in enumerate(names)
        ]
    )
    rep = calibrate(records, params=start, n_noise=20, n_boot=100)
    assert [st["stage"] for st in rep["stages"]] == list(ORDER)
    rows = {p["name"]: p for st in rep["stages"] for p in st["parameters"]}
    errors = {n: rows[n]["value"] / TRUE[n] - 1.0 if TRUE[n] else rows[n]["value"] for n in rows}
    print("relative error per parameter:", errors)  # pytest -s shows them
    for n, p in rows.items():
        if p["verdict"] == "not":
            assert not p["fitted"] and rep["params"][n] == start[n]
    for n in RECOVERED:
        p = rows[n]
        # "weakly" when the inverter's dead time and device drop (both -V*sign(i)) are fitted too:
        # R correlates with them by more than 0.99
        assert p["verdict"] in ("identifiable", "weakly"), (n, p["verdict"])
        assert abs(errors[n]) <= 0.05, errors
        assert abs(p["value"] - TRUE[n]) <= 1.5 * (p["ci95_high"] - p["ci95_low"]), (n, p)
    assert abs(errors["motor.ema_inertia_kg_m2"]) <= 0.05, errors
    # every stage lowered its cost, and the model after all three fits its records better
    for st in rep["stages"]:
        assert st["cost_after"] < st["cost_before"]
