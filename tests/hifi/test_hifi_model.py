"""High-fidelity model: energy balance, an analytic closed loop, solver convergence, abc balance,
component laws (eq. 4, smoothed friction, contacts), every built-in scenario starts."""

import math

import numpy as np
import pytest

from ironbird.core.physics.friction import dynamic_friction
from ironbird.core.physics.kinematics import lever_arm_exact
from ironbird.hifi import simulate_hifi, state_names
from ironbird.hifi.contact import dead_band, ramp, ramp_potential
from ironbird.hifi.kinematics import lever_arm_rate, linkage
from ironbird.hifi.screw import screw_friction
from ironbird.params import load_params
from ironbird.scenarios import builtin_names

PS = load_params()


def test_model_has_at_least_40_documented_states():
    names = state_names()
    assert len(names) >= 40 and len(set(names)) == len(names)


@pytest.mark.slow
def test_energy_balance_closes_tightly_on_a_loaded_speed_run():
    res = simulate_hifi("speed_loop", PS, duration_s=0.12)  # acceleration + shaft load
    assert res.metadata["energy_balance_relative_error"] < 1e-5
    e = res.metadata["energy_j"]
    assert e["e_dc"] > 1.0 and e["e_copper"] > 0.0 and e["e_screw_friction"] > 0.0


def test_locked_rotor_current_step_matches_the_sampled_pi_around_the_exact_rl_circuit():
    # dead time off, ideal and fine sensors: the EACU P-I at 12 kHz with zero-order hold around the
    # continuous R-L winding, whose exact discretisation is i+ = a i + (1 - a) v / R
    ps = PS.with_overrides(
        [
            "inverter.dead_time_s=0",
            "sensors.current_bits=32",
            "thermal.copper_temperature_coefficient_per_k=0",  # R at T_ref (the reference set's 0)
        ]
    )
    res = simulate_hifi("current_loop", ps, duration_s=0.0045, ideal_sensors=True)
    dt = 1.0 / ps["controller.step_rate_hz"]
    r = ps["motor.resistance_ohm"] + ps["inverter.conduction_resistance_ohm"]
    a = math.exp(-r / ps["motor.q_inductance_h"] * dt)
    kp, ki = ps["controller.current_kp_v_per_a"], ps["controller.current_ki_v_per_a_s"]
    i, integ, ref = 0.0, 0.0, []
    for k in range(len(res)):
        ref.append(i)
        e = (1.0 if k >= 6 else 0.0) - i
        v = kp * e + integ
        integ += ki * e * dt
        i = a * i + (1.0 - a) * v / r
    assert np.max(np.abs(res["i_q_a"] - np.array(ref))) < 2e-4


@pytest.mark.slow
def test_tighter_tolerance_changes_the_results_very_little():
    a = simulate_hifi("speed_loop", PS, duration_s=0.04, rtol=1e-5)
    b = simulate_hifi("speed_loop", PS, duration_s=0.04, rtol=1e-7, atol=1e-8)
    assert np.max(np.abs(a["rotor_speed_rad_s"] - b["rotor_speed_rad_s"])) < 0.05  # of ~200 rad/s
    assert np.max(np.abs(a["i_q_a"] - b["i_q_a"])) < 0.05  # of ~20 A


@pytest.mark.slow
def test_healthy_phases_sum_to_zero_and_an_unbalanced_phase_shows():
    res = simulate_hifi("speed_loop", PS, duration_s=0.06)
    ia, ib, ic = (res[f"phase_current_{p}_a"] for p in "abc")
    assert np.max(np.abs(res["phase_current_sum_a"])) < 1e-6 * np.max(np.abs(ia))
    late = res.time_s > 0.045  # ~200 rad/s: whole electrical periods
    amp = [np.sqrt(np.mean(v[late] ** 2)) for v in (ia, ib, ic)]
    assert min(amp) > 0.5 and max(amp) - min(amp) < 0.1 * max(amp)
    unb = simulate_hifi("speed_loop", PS, duration_s=0.06, phase_resistance_factors=(3.0, 1.0, 1.0))
    assert np.max(np.abs(unb["phase_current_sum_a"])) < 1e-6 * np.max(np.abs(ia))
    assert not np.allclose(unb["phase_current_a_a"], ia, atol=0.05)


def test_lever_arm_rate_is_eq4_the_derivative_of_the_exact_lever_arm():
    es, rs, b0 = 0.30, 0.06, 1.08
    for beta in (-0.3, 0.0, 0.25):
        h = 1e-6
        fd = (lever_arm_exact(beta + h, es, rs, b0) - lever_arm_exact(beta - h, es, rs, b0)) / (2 * h)
        assert lever_arm_rate(beta, 1.0, es, rs, b0) == pytest.approx(fd, rel=1e-6)
        # and the lever arm is dx_s/dbeta (eq. 1)
        x0 = math.sqrt(es**2 + rs**2 - 2 * es * rs * math.cos(b0))
        dx = (linkage(beta + h, es, rs, b0, x0)[0] - linkage(beta - h, es, rs, b0, x0)[0]) / (2 * h)
        assert dx == pytest.approx(lever_arm_exact(beta, es, rs, b0), rel=1e-6)


@pytest.mark.parametrize("t_ds", [-0.5, -0.05, 0.0, 0.3, 2.0])
def test_smoothed_friction_is_table3_away_from_zero_speed_and_never_propulsive(t_ds):
    args = (0.9, 0.85, 0.1, 0.12)
    for w in (1.0, -1.0, 5.0):
        t_f, _ = screw_friction(w, t_ds, *args, 1.2, 0.02, 0.2)
        ref, _ = dynamic_friction(1.0 if w > 0 else -1.0, t_ds, *args)
        assert t_f == pytest.approx(ref, rel=1e-6)
    for w in (-0.05, -1e-3, 0.0, 1e-3, 0.05):
        t_f, _ = screw_friction(w, t_ds, *args, 1.2, 0.02, 0.2)
        assert t_f * w >= 0.0


def test_contact_laws_are_exactly_linear_without_backlash_and_dead_inside_the_gap():
    for g in (-1e-4, -1e-6, 0.0, 3e-7, 2e-5):
        f, e = dead_band(g, 0.0, 4e9, 1e-6)
        assert f == pytest.approx(4e9 * g, abs=1e-6) and e == pytest.approx(2e9 * g * g, abs=1e-9)
    f, _ = dead_band(0.0, 1e-4, 4e9, 1e-6)
    assert abs(f) < 1e-6
    w = 1e-6
    for x in (-3e-6, 0.0, 2e-6):  # potential is the integral of the ramp
        h = 1e-9
        assert (ramp_potential(x + h, w) - ramp_potential(x - h, w)) / (2 * h) == pytest.approx(
            ramp(x, w), rel=1e-5
        )


@pytest.mark.parametrize("name", builtin_names())
def test_every_builtin_scenario_runs_unchanged(name):
    res = simulate_hifi(name, PS, duration_s=0.01)
    assert len(res) == 120 and np.all(np.isfinite(res["rod_position_m"]))
    for n in ("rod_position_m", "surface_angle_rad", "rotor_speed_rad_s", "i_q_a", "rod_force_n"):
        assert n in res
