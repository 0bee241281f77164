"""The electrical stage on records the real-time model did not make.

* The comparison instant: the real-time ``motor_torque_nm`` is the torque of the step's mean
  current (core/step.py), a hifi or bench record samples the torque at an instant; the
  calibration compares the model with the record's mean over the model's step after each sample
  (``fit.step_mean``).  Measured on the hifi current_loop at the true parameters: 0.012 N*m rms
  through the step mean, 0.115 N*m at the instant (half a step of the current's slope).
* Aliasing: the inverter's dead time and device drop act on currents and voltages only through
  their sum, the leg voltage error V_dc t_dead f_pwm + V_f (sim/coefficients.py): the
  identifiability table says so (the drop ``not`` identifiable, "only with" the dead time, which
  is fitted for both) instead of giving both a pseudo-inverse sigma of 1e-19.
* The excitation: current_loop excites the d axis only through the cross-coupling transient after
  its speed step (|i_d| < 0.6 A); the calibration's own electrical_fw holds i_d near -3 to -4 A by
  field weakening, where L_d shows in the steady v_q.
* The goal: from every electrical parameter 30 % off, on hifi records of current_loop and
  electrical_fw with the PRBS sensor noise and the dead time on, R, L_d, L_q, psi within 3 %.
  Measured: R +2.43 %, L_d -0.03 %, L_q -0.39 %, psi -0.01 % (the leg voltage error -16.8 %, see
  docs/calibration.md: the real-time step evaluates the leg errors at the step's start currents).
  On current_loop alone: R -0.65 %, L_d -19 %, L_q -0.20 %, psi +0.02 %.
"""

import numpy as np
import pytest

from ironbird.analysis.calibration import STAGES, calibrate, fit_stage, format_calibration, scenario_file
from ironbird.analysis.calibration.fit import Problem, made_by_realtime, step_mean
from ironbird.params import load_params
from ironbird.results import Results
from ironbird.scenarios import load_scenario
from ironbird.sim.simulate import simulate

TRUE = load_params(None, ["sensors.noise_enabled=true", "sensors.noise_seed=1234567891", "hifi.rtol=1e-5"])
MOTOR = ("motor.resistance_ohm", "motor.d_inductance_h", "motor.q_inductance_h", "motor.flux_linkage_wb")


def leg_voltage_error(ps):
    return (
        ps["supply.voltage_v"] * ps["inverter.dead_time_s"] * ps["inverter.pwm_frequency_hz"]
        + ps["inverter.device_drop_v"]
    )


def test_step_mean_is_exact_on_linear_pieces_and_scales_white_noise():
    h = 1.0 / 12000.0
    t = np.arange(12) * h
    y = 3.0 * t + 1.0
    tk, m, gain = step_mean(t, y, h)
    assert tk.size == t.size - 1  # the last sample's step runs past the record
    np.testing.assert_allclose(m, 0.5 * (y[:-1] + y[1:]), rtol=0, atol=1e-15)
    assert gain == pytest.approx(1.0 / np.sqrt(2.0), rel=1e-12)  # the mean of two independent samples
    # a 10 kHz bench: the step [t, t + h] spans parts of two sample intervals, still exact on a line
    t10 = np.arange(30) * 1e-4
    tk, m, gain = step_mean(t10, 5.0 * t10, h)
    np.testing.assert_allclose(m, 5.0 * (tk + 0.5 * h), rtol=1e-12)
    assert 0.5 < gain < 1.0


def test_which_records_are_the_real_time_models_own():
    rt = simulate("current_loop", load_params())
    assert made_by_realtime(rt)
    assert not made_by_realtime(Results(rt.time_s, {}, {}, {"level": "hifi", "model": "ironbird.hifi"}))
    assert not made_by_realtime(Results(rt.time_s, {}, {}, {"scenario_name": "current_loop"}))  # a log
    # a bench log's torque is compared through its step mean, the real-time record's as it is
    bench = Results(rt.time_s, {"motor_torque_nm": rt["motor_torque_nm"]}, {"motor_torque_nm": "N*m"}, {})
    names = ["motor.resistance_ohm"]
    p_rt = Problem([("current_loop", rt)], load_params(), names, ("motor_torque_nm",))
    p_bench = Problem([("current_loop", bench)], load_params(), names, ("motor_torque_nm",))
    assert not p_rt.step_mean_series and p_bench.step_mean_series == {(0, "motor_torque_nm")}
    assert p_bench.series[0].t.size == p_rt.series[0].t.size - 1


def test_dead_time_and_device_drop_are_aliased_and_their_sum_is_recovered():
    truth = load_params(None, ["sensors.noise_enabled=true", "sensors.noise_seed=1234567891"])
    rec = simulate("current_loop", truth)
    # the drop starts 0.2 V off its true 0 and is not identifiable apart from the dead time: the
    # dead time must take the whole leg voltage error
    start = truth.with_overrides(["inverter.dead_time_s=2.6e-07", "inverter.device_drop_v=0.2"])
    rep, fitted = fit_stage(
        "electrical",
        [("current_loop", rec)],
        start,
        parameters=["motor.resistance_ohm", "inverter.dead_time_s", "inverter.device_drop_v"],
        n_boot=50,
        n_noise=0,
    )
    ident = {r["name"]: r for r in rep["identifiability"]["parameters"]}
    assert ident["inverter.device_drop_v"]["verdict"] == "not"
    assert ident["inverter.device_drop_v"]["aliased_with"] == "inverter.dead_time_s"
    assert rep["identifiability"]["aliased"] == {"inverter.device_drop_v": "inverter.dead_time_s"}
    assert rep["identifiability"]["rank"] == 2  # of 3: the pair counts once
    # the others' predicted sigma is a real number, not the pseudo-inverse's 1e-19
    for n in ("motor.resistance_ohm", "inverter.dead_time_s"):
        assert 1e-5 < ident[n]["sigma_rel"] < 0.3, ident[n]
        assert ident[n]["verdict"] in ("identifiable", "weakly")
    assert fitted["inverter.device_drop_v"] == 0.2  # kept, not made up
    # the split does not matter: from the true drop (0 V) the fit lands on the same sum and R
    _, from_true_drop = fit_stage(
        "electrical",
        [("current_loop", rec)],
        start.with_overrides(["inverter.device_drop_v=0.0"]),
        parameters=["motor.resistance_ohm", "inverter.dead_time_s", "inverter.device_drop_v"],
        n_boot=0,
        n_noise=0,
    )
    assert leg_voltage_error(fitted) == pytest.approx(leg_voltage_error(from_true_drop), rel=1e-3)
    assert fitted["motor.resistance_ohm"] == pytest.approx(from_true_drop["motor.resistance_ohm"], rel=1e-3)
    # measured on this record: the sum +4.7 %, R -1.2 % (one blocked-rotor current level: R and
    # the leg error trade within the noise; electrical_fw has three levels of both signs)
    assert leg_voltage_error(fitted) == pytest.approx(leg_voltage_error(truth), rel=0.08)
    assert fitted["motor.resistance_ohm"] == pytest.approx(1.0, rel=0.03)
    assert "only their combination is identifiable" in format_calibration({"stages": [rep]})


def test_electrical_fw_excites_the_d_axis_and_current_loop_does_not():
    ps = load_params()
    cl = simulate("current_loop", ps)
    fw = simulate(load_scenario(scenario_file("electrical_fw")), ps)
    assert np.max(np.abs(cl["i_d_a"])) < 0.6
    hold = (fw.time_s > 0.036) & (fw.time_s < 0.05)
    assert np.all(fw["i_d_a"][hold] < -2.5)  # field weakening holds the d current
    # the steady v_q carries w_e L_d i_d (several volts), the voltage stays below its limit
    p = ps["motor.pole_pairs"]
    w_e = p * fw["rotor_speed_rad_s"][hold]
    assert np.all(np.abs(w_e * ps["motor.d_inductance_h"] * fw["i_d_a"][hold]) > 5.0)
    assert not np.any(np.asarray(fw["status"], dtype=np.int64) & 1)
    assert "electrical_fw" in STAGES["electrical"].scenarios


@pytest.fixture(scope="module")
def hifi_records():
    from ironbird.hifi import simulate_hifi

    return [
        ("current_loop", simulate_hifi("current_loop", TRUE)),
        ("electrical_fw", simulate_hifi(load_scenario(scenario_file("electrical_fw")), TRUE)),
    ]


@pytest.mark.slow
def test_real_time_torque_matches_the_hifi_through_the_step_mean(hifi_records):
    hifi = hifi_records[0][1]
    rt = simulate("current_loop", TRUE.with_overrides(["sensors.noise_enabled=false"]))
    h = 1.0 / TRUE["controller.step_rate_hz"]
    tk, ref, _ = step_mean(np.asarray(hifi.time_s), np.asarray(hifi["motor_torque_nm"]), h)
    model = np.asarray(rt["motor_torque_nm"])
    at_instant = np.sqrt(np.mean((model - np.asarray(hifi["motor_torque_nm"])) ** 2))
    through_mean = np.sqrt(np.mean((model[: tk.size] - ref) ** 2))
    # measured 0.115 and 0.012 N*m (the hifi's sensor noise, 0.01 N*m rms, included)
    assert at_instant > 0.08
    assert through_mean < 0.02


@pytest.mark.slow
def test_electrical_goals_on_hifi_records_from_30_percent_off(hifi_records):
    names = list(STAGES["electrical"].parameters(TRUE))
    start = TRUE.with_overrides(
        [
            f"{n}={min(TRUE[n] * (1.3 if k % 2 == 0 else 0.7), TRUE.spec(n).max)!r}"
            for k, n in enumerate(names)
        ]
    )
    rep = calibrate(hifi_records, stages="electrical", params=start, n_noise=0, n_boot=100)
    got = rep["params"]
    errors = {n: got[n] / TRUE[n] - 1.0 for n in MOTOR}
    print("electrical stage on hifi records:", errors)  # pytest -s shows them
    for n in MOTOR:
        assert abs(errors[n]) <= 0.03, errors
    rows = {p["name"]: p for p in rep["stages"][0]["parameters"]}
    assert rows["inverter.device_drop_v"]["verdict"] == "not" and not rows["inverter.device_drop_v"]["fitted"]
    # every compared signal fits within a few times its noise (model error, not a wrong minimum)
    for sigs in rep["stages"][0]["residual_after"].values():
        for s, a in sigs.items():
            assert a["rms_over_sigma"] < 6.0, (s, a)
