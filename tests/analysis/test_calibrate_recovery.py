"""Three-stage calibration recovers reference parameters perturbed by +-20 % from noisy data."""

import pytest

from ironbird.analysis.calibrate import calibrate, format_calibration
from ironbird.sim.simulate import simulate
from ironbird.params import load_params

TRUE = load_params()
PERTURBED = {  # +-20 %
    "motor.resistance_ohm": 1.2, "motor.q_inductance_h": 0.8, "motor.d_inductance_h": 0.8,
    "motor.flux_linkage_wb": 1.2, "motor.ema_inertia_kg_m2": 0.8,
    "screw.no_load_driving_torque_nm": 1.2, "kinematics.stiffness_n_per_m": 0.8,
    "kinematics.damping_n_s_per_m": 1.2, "surface.inertia_kg_m2": 0.8,
}
# stated recovery tolerances (relative), measured with +-2 LSB PRBS noise on every sensor
TOLERANCE = {"motor.flux_linkage_wb": 0.02, "motor.q_inductance_h": 0.05,
             "motor.resistance_ohm": 0.10, "motor.ema_inertia_kg_m2": 0.05,
             "screw.no_load_driving_torque_nm": 0.50, "kinematics.stiffness_n_per_m": 0.05,
             "kinematics.damping_n_s_per_m": 0.15, "surface.inertia_kg_m2": 0.05}


def test_three_stage_calibration_recovers_perturbed_parameters(tmp_path):
    noisy = TRUE.with_overrides(["sensors.noise_enabled=true"])
    data = {st: simulate(sc, noisy) for st, sc in
            (("current", "current_loop"), ("speed", "speed_loop"), ("position", "position_loop"))}
    start = TRUE.with_overrides([f"{k}={TRUE[k] * f!r}" for k, f in PERTURBED.items()])
    out = tmp_path / "cal.toml"
    rep = calibrate(data, params=start, out=out)
    fitted = load_params(out)                     # a valid parameter file
    for key, tol in TOLERANCE.items():
        assert fitted[key] == pytest.approx(TRUE[key], rel=tol), key
    for st in rep["stages"]:
        assert st["cost_after"] < st["cost_before"]
        for p in st["parameters"]:
            assert p["ci95_low"] <= p["value"] <= p["ci95_high"]
    assert "95 % CI" in format_calibration(rep)
