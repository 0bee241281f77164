"""Calibration building blocks: the fast runner, the weights, identifiability, nuisance offsets
and delays, other sample rates and missing samples, and bad input.

Records are made by the real-time model itself (exact truth); each expectation is derived here.
"""

import math

import numpy as np
import pytest

from ironbird.analysis.calibration import calibrate, fit_stage, format_calibration, stage_names
from ironbird.analysis.calibration.fit import Problem, identifiability, noise_sigma, run_model, sensitivity
from ironbird.errors import InputError
from ironbird.params import load_params
from ironbird.results import Results
from ironbird.scenarios import load_scenario
from ironbird.sim.simulate import simulate

TRUE = load_params()
ELEC = ("i_q_a", "i_d_a", "v_q_v", "v_d_v", "motor_torque_nm")


@pytest.mark.parametrize("scenario", ["current_loop", "position_loop"])
def test_fast_runner_gives_the_outputs_of_simulate(scenario):
    ref = simulate(scenario, TRUE)
    run = run_model(load_scenario(scenario), TRUE)
    assert np.array_equal(run.time_s, ref.time_s)
    for name in ("i_q_a", "v_q_v", "rod_position_m", "rotor_speed_rad_s", "rod_force_n"):
        assert np.array_equal(run[name], ref[name]), name


def test_noise_estimate_of_white_noise_on_a_smooth_signal():
    rng = np.random.default_rng(3)
    t = np.linspace(0, 1, 20_000)
    y = np.sin(2 * np.pi * 3 * t) + rng.normal(0, 0.01, t.size)
    assert noise_sigma(y) == pytest.approx(0.01, rel=0.05)
    y[::50] = np.nan  # missing samples are left out
    assert noise_sigma(y) == pytest.approx(0.01, rel=0.1)


def test_a_parameter_without_effect_is_not_identifiable_and_kept():
    # blocked rotor: the surface pivot friction cannot show in the current loop
    rec = simulate("current_loop", TRUE)
    prob = Problem([("current_loop", rec)], TRUE, ["motor.resistance_ohm", "surface.pivot_coulomb_nm"], ELEC)
    tab = identifiability(prob, sensitivity(prob, prob.x0()))
    rows = {r["name"]: r for r in tab["parameters"]}
    assert rows["surface.pivot_coulomb_nm"]["sensitivity"] == 0.0
    assert rows["surface.pivot_coulomb_nm"]["verdict"] == "not"
    assert rows["motor.resistance_ohm"]["verdict"] == "identifiable"
    assert tab["rank"] == 1
    start = TRUE.with_overrides(["motor.resistance_ohm=1.2", "surface.pivot_coulomb_nm=0.5"])
    rep, fitted = fit_stage(
        "electrical",
        [("current_loop", rec)],
        start,
        parameters=["motor.resistance_ohm", "surface.pivot_coulomb_nm"],
        n_boot=50,
        n_noise=0,
    )
    assert fitted["surface.pivot_coulomb_nm"] == 0.5  # kept, not a number made up
    # the fit's smooth model against 12-bit quantised data: measured 0.25 % off
    assert fitted["motor.resistance_ohm"] == pytest.approx(1.0, rel=5e-3)
    text = format_calibration({"stages": [rep]})
    assert "not identifiable from this data" in text


def test_sensor_offset_and_channel_delay_are_recovered_as_nuisance():
    rec = simulate("current_loop", TRUE.with_overrides(["sensors.noise_enabled=false"]))
    dt = rec.time_s[1] - rec.time_s[0]
    delay = 2.5 * dt  # v_q logged 2.5 samples late
    offset = 0.05  # A on the q current
    sig = {
        "i_q_a": rec["i_q_a"] + offset,
        "v_q_v": np.interp(rec.time_s - delay, rec.time_s, rec["v_q_v"]),
        "motor_torque_nm": rec["motor_torque_nm"],
    }
    # a record of the real-time model (its level in the metadata): its torque, the step's mean, is
    # compared as it is (a bench's or the hifi's would be averaged over the model's step)
    md = {"scenario_name": "current_loop", "level": rec.metadata["level"]}
    meas = Results(rec.time_s, sig, {k: rec.units[k] for k in sig}, md)
    start = TRUE.with_overrides(["motor.resistance_ohm=1.25"])
    rep, fitted = fit_stage(
        "electrical",
        [("current_loop", meas)],
        start,
        parameters=["motor.resistance_ohm"],
        offsets=["i_q_a"],
        delays=["v_q_v"],
        n_boot=50,
        n_noise=0,
        refine=True,  # the second pass on the model as configured (12-bit current sensors):
        # measured offset 0.04962 A, delay 2.4999 samples, R 1.0007 ohm; the smooth pass alone
        # leaves the offset at 0.04899 A (the quantised loop's trajectory is not the smooth one's)
    )
    rows = {p["name"]: p for p in rep["parameters"]}
    assert rows["offset:i_q_a"]["value"] == pytest.approx(offset, rel=0.02)
    assert rows["delay:v_q_v"]["value"] == pytest.approx(delay, rel=0.05)
    assert fitted["motor.resistance_ohm"] == pytest.approx(1.0, rel=5e-3)
    # without the nuisance parameters the same data bias R
    _, biased = fit_stage(
        "electrical",
        [("current_loop", meas)],
        start,
        parameters=["motor.resistance_ohm"],
        n_boot=0,
        n_noise=0,
    )
    assert abs(biased["motor.resistance_ohm"] - 1.0) > 5 * abs(fitted["motor.resistance_ohm"] - 1.0)


def test_another_sample_rate_and_missing_samples():
    rec = simulate("current_loop", TRUE.with_overrides(["sensors.noise_enabled=false"]))
    t = np.arange(0.0, rec.time_s[-1], 1e-4)  # 10 kHz bench instead of the model's 12 kHz
    sig = {k: np.interp(t, rec.time_s, rec[k]) for k in ("i_q_a", "v_q_v", "v_d_v")}
    for k in sig:
        sig[k][5::17] = np.nan  # missing samples
    meas = Results(t, sig, {k: rec.units[k] for k in sig}, {"scenario_name": "current_loop"})
    start = TRUE.with_overrides(["motor.resistance_ohm=0.8", "motor.q_inductance_h=0.0026"])
    rep, fitted = fit_stage(
        "electrical",
        [("current_loop", meas)],
        start,
        parameters=["motor.resistance_ohm", "motor.q_inductance_h"],
        n_boot=50,
        n_noise=0,
    )
    assert fitted["motor.resistance_ohm"] == pytest.approx(1.0, rel=0.01)
    assert fitted["motor.q_inductance_h"] == pytest.approx(TRUE["motor.q_inductance_h"], rel=0.01)
    n_valid = sum(int(np.isfinite(v).sum()) for v in sig.values())
    assert n_valid < 3 * t.size
    assert math.isfinite(rep["cost_after"]) and rep["cost_after"] < rep["cost_before"]


def test_bad_input_names_the_stage_parameter_or_signal():
    with pytest.raises(InputError, match=r"--stages: electrcal: unknown calibration stage.*'electrical'"):
        stage_names("electrcal")
    assert stage_names("position,current") == ["electrical", "structural"]
    rec = simulate("current_loop", TRUE)
    with pytest.raises(InputError, match=r"--parameters: motor.resistance: not a parameter.*resistance_ohm"):
        calibrate([("current_loop", rec)], stages="electrical", parameters=["motor.resistance"])
    with pytest.raises(InputError, match=r"--offsets: rod_position_m: not a compared signal"):
        fit_stage(
            "electrical", [("current_loop", rec)], TRUE, offsets=["rod_position_m"], n_boot=0, n_noise=0
        )
    with pytest.raises(InputError, match=r"mechanical: no reference record for this stage"):
        calibrate([("current_loop", rec)], stages="mechanical")
