"""Thermal feedback in the real-time and the hifi model against each other and a hand calculation:
a hot actuator (every node at 100 degC) with the rotor driven at an imposed speed and the current
loop holding 5 A of q current.  In steady state v_q = R_tot(T_w) i_q + p omega psi(T_m), and the
screw friction is Table 3 with the no-load torques scaled by nu(T_s)."""

import numpy as np
import pytest

from ironbird.analysis.thermal_drift import FEEDBACK_ON
from ironbird.core.physics.friction import dynamic_friction
from ironbird.hifi import simulate_hifi
from ironbird.params import load_params
from ironbird.scenarios import load_scenario
from ironbird.sim.simulate import simulate

SCENARIO = """
[scenario]
name = "hot_imposed_speed"
description = "Current mode, 5 A of q current, rotor driven at 100 rad/s from the start."
duration_s = 0.02

[inputs.mode]
kind = "constant"
value = "current"

[inputs.current_cmd_a]
kind = "constant"
value = 5.0

[inputs.rotor_condition]
kind = "constant"
value = "imposed"

[inputs.imposed_speed_rad_s]
kind = "constant"
value = 100.0
"""
HOT = 373.15


def _means(res, ps, t0=0.01):
    t = np.asarray(res.time_s)
    m = t >= t0
    out = {k: float(np.mean(np.asarray(res[k])[m])) for k in ("v_q_v", "i_q_a")}
    # the screw friction against Table 3 at each sample's load torque, with the no-load torques
    # scaled by nu (hot) or not (nu = 1): the largest deviation of each [N*m]
    t_ds = np.asarray(res["rod_force_n"])[m] * ps["screw.lead_m"] / (2 * np.pi)
    t_f = np.asarray(res["friction_torque_nm"])[m]
    nu_hot = np.exp(-ps["thermal.lubricant_viscosity_coefficient_per_k"] * (HOT - 293.15))
    for label, nu in (("nu_hot", nu_hot), ("nu_1", 1.0)):
        want = [
            dynamic_friction(
                1.0,
                td,
                ps["screw.direct_efficiency"],
                ps["screw.indirect_efficiency"],
                ps["screw.no_load_driving_torque_nm"] * nu,
                ps["screw.no_drive_backdriving_torque_nm"] * nu,
            )[0]
            for td in t_ds
        ]
        out[f"friction_err_{label}"] = float(np.max(np.abs(t_f - np.array(want))))
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    path = tmp_path_factory.mktemp("thermal") / "hot_imposed_speed.toml"
    path.write_text(SCENARIO)
    sc = load_scenario(path)
    ov = [*FEEDBACK_ON, "inverter.dead_time_s=0"]  # no dead-time voltage error in v_q
    hot = load_params(overrides=[*ov, f"thermal.ambient_temperature_k={HOT}"])
    cold = load_params(overrides=ov)
    return {
        "rt_hot": _means(simulate(sc, params=hot, level="full"), hot),
        "rt_cold": _means(simulate(sc, params=cold, level="full"), cold),
        "hifi_hot": _means(simulate_hifi(sc, hot), hot),
        "ps": hot,
    }


def test_hot_back_emf_and_resistance_are_the_hand_calculation_in_both_models(runs):
    ps = runs["ps"]
    dt_k = HOT - 293.15
    r_tot = ps["motor.resistance_ohm"] * (1 + 3.93e-3 * dt_k) + ps["inverter.conduction_resistance_ohm"]
    psi = ps["motor.flux_linkage_wb"] * (1 - 1.2e-3 * dt_k)
    for model in ("rt_hot", "hifi_hot"):
        r = runs[model]
        want = r_tot * r["i_q_a"] + 3 * 100.0 * psi
        assert r["i_q_a"] == pytest.approx(5.0, abs=0.1), model
        assert r["v_q_v"] == pytest.approx(want, rel=3e-3), model
    # the feedback moved v_q by the hand-calculated amount (cold: R_tot = 1.05 ohm, psi = 0.154 Wb)
    cold = runs["rt_cold"]
    assert cold["v_q_v"] == pytest.approx(1.05 * cold["i_q_a"] + 3 * 100.0 * 0.154, rel=3e-3)
    assert runs["rt_hot"]["v_q_v"] - cold["v_q_v"] < -2.0


def test_hot_screw_friction_is_table3_with_the_viscosity_law_in_both_models(runs):
    # nu(100 degC) = exp(-0.034 * 80 K) = 0.0659: the no-load drags drop from 0.10/0.12 N*m to
    # 6.6/7.9 mN*m; the friction of every sample is Table 3 at its load torque with them
    for model in ("rt_hot", "hifi_hot"):
        r = runs[model]
        assert r["friction_err_nu_hot"] < 1e-5, model  # measured 1.1e-6 (RT), 1.3e-6 (hifi)
        assert r["friction_err_nu_1"] > 0.07, model
    assert runs["rt_cold"]["friction_err_nu_1"] < 1e-4  # (the recording's anti-alias filter)
