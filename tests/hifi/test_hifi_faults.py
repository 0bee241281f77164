"""The failure modes of the high-fidelity model against hand-derived limiting cases.

Component laws first (closed-form eccentric permeance, the open leg, wear and Arrhenius laws),
then short runs: zero severity is the healthy run bit for bit, an open switch removes its
half-wave, the backlash dead zone equals the gap, the wear is k_w * integral |v F| dt, the
energy balance closes with a turn-to-turn short."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from ironbird.analysis.fault_validation import ELEC, MECH, dead_zone, fault_scenario
from ironbird.faults.eccentricity_map import phase_scales
from ironbird.hifi import simulate_hifi
from ironbird.hifi.faults import (
    DIODE_WINDOW_A,
    eccentric_phase_scales,
    open_switch_voltages,
    short_growth_rate,
    wear_rate,
)
from ironbird.params import load_params

PS = load_params()


@pytest.mark.parametrize("e", [0.05, 0.3, 0.6, 0.9])
def test_eccentric_phase_scales_are_the_coil_span_mean_of_the_gap_permeance(e):
    k = 0.5
    got = eccentric_phase_scales(e, k)
    for centre, s in zip((0.0, 2 * math.pi / 3, 4 * math.pi / 3), got):
        mean, _ = quad(lambda a: 1.0 / (1.0 - e * math.cos(a)), centre - math.pi / 3, centre + math.pi / 3)
        assert s == pytest.approx((1 - k) + k * mean / (2 * math.pi / 3), rel=1e-12)
    # the narrowest gap sits in phase a's span; b and c see mirror-image gaps
    assert got[0] > 1.0 and got[1] == pytest.approx(got[2], rel=1e-12)
    # the real-time map's generator (a 512-point sampled mean) agrees to its quadrature error
    np.testing.assert_allclose(got, phase_scales(e, k), rtol=2e-3)


def test_zero_eccentricity_is_exactly_healthy():
    assert eccentric_phase_scales(0.0, 0.5) == (1.0, 1.0, 1.0)


def test_open_upper_switch_clamps_its_leg_to_the_negative_rail_only_for_positive_current():
    v_dc = 270.0
    va, vb, vc = 40.0, -10.0, -30.0
    v0 = -0.5 * (40.0 - 30.0)
    a, b, c = open_switch_voltages(va, vb, vc, 10.0, -4.0, -6.0, 1, v_dc)
    assert a + v0 == pytest.approx(-0.5 * v_dc, abs=1e-9) and (b, c) == (vb, vc)
    a, _, _ = open_switch_voltages(va, vb, vc, -10.0, 4.0, 6.0, 1, v_dc)
    assert a == pytest.approx(va, abs=1e-9)
    # open lower switch of phase b: positive rail while its current is negative
    _, b, _ = open_switch_voltages(va, vb, vc, 6.0, -5.0, -1.0, 4, v_dc)
    assert b + v0 == pytest.approx(0.5 * v_dc, abs=1e-9)
    assert DIODE_WINDOW_A <= 0.1


def test_wear_and_growth_laws():
    assert wear_rate(0.02, -3000.0, 2e-8, 1e-4, 2e-3) == pytest.approx(2e-8 * 60.0)
    assert wear_rate(0.02, 3000.0, 2e-8, 2e-3, 2e-3) == 0.0
    t_ref = 428.15
    assert short_growth_rate(t_ref, 0.002, 0.9, t_ref) == pytest.approx(0.002)
    ratio = short_growth_rate(400.0, 1.0, 0.9, t_ref) / short_growth_rate(350.0, 1.0, 0.9, t_ref)
    assert ratio == pytest.approx(math.exp(0.9 / 8.617333262e-5 * (1 / 350.0 - 1 / 400.0)), rel=1e-12)


def test_zero_severity_fault_inputs_are_the_healthy_run_bit_for_bit():
    zero = {"eccentricity": 0.0, "tts_onset": 0.0, "switch_open": 0.0, "backlash_fault": 0.0}
    a = simulate_hifi(fault_scenario(ELEC, {}), PS, duration_s=0.01)
    b = simulate_hifi(fault_scenario(ELEC, zero), PS, duration_s=0.01)
    for name in ("i_q_a", "i_a_a", "rotor_speed_rad_s", "dc_power_w", "common_node_current_a"):
        assert np.array_equal(a[name], b[name]), name
    # a floating star: the phase currents sum to zero (to round-off: Radau keeps linear invariants)
    assert np.max(np.abs(a["common_node_current_a"])) < 1e-9


@pytest.mark.slow
def test_an_open_lower_switch_removes_its_phase_negative_half_wave():
    healthy = simulate_hifi(fault_scenario(ELEC, {}), PS, duration_s=0.05)
    res = simulate_hifi(fault_scenario(ELEC, {"switch_open": 4.0}), PS, duration_s=0.05)
    k = res.time_s > 0.02
    assert np.min(healthy["phase_current_b_a"][k]) < -3.0
    # the phase slides at zero current where the lower switch would carry it (the ideal diode
    # regularised over DIODE_WINDOW_A)
    assert np.min(res["phase_current_b_a"][k]) > -2 * DIODE_WINDOW_A
    assert np.max(res["phase_current_b_a"][k]) > 3.0  # the other half-wave stays
    assert res.metadata["energy_balance_relative_error"] < 1e-5


@pytest.mark.slow
def test_backlash_dead_zone_equals_the_gap_and_wears_by_the_law():
    b0 = 2e-4
    ps = PS.with_overrides([f"kinematics.rod_end_backlash_m={b0}", "faults.backlash_wear_rate_m_per_j=0"])
    res = simulate_hifi(fault_scenario(MECH, {"backlash_fault": 2.0}), ps, duration_s=0.2)
    assert dead_zone(res, ps, 0.05) == pytest.approx(b0, rel=0.03)
    assert np.all(res["backlash_m"] == b0)
    k_w = 1e-6
    ps = PS.with_overrides(
        [f"kinematics.rod_end_backlash_m={b0}", f"faults.backlash_wear_rate_m_per_j={k_w}"]
    )
    res = simulate_hifi(fault_scenario(MECH, {"backlash_fault": 1.0}), ps, duration_s=0.2)
    lead_k = ps["screw.lead_m"] / (2 * math.pi)
    power = np.abs(res["nut_speed_rad_s"] * lead_k * res["rod_force_n"])
    dt = res.time_s[1] - res.time_s[0]
    expected = b0 + k_w * np.sum(0.5 * (power[1:] + power[:-1])) * dt
    assert res.final("backlash_m") - b0 > 5e-6  # ~9 um of wear in 0.2 s
    assert res.final("backlash_m") == pytest.approx(expected, rel=0.02)
    assert res.metadata["energy_balance_relative_error"] < 1e-5


@pytest.mark.slow
def test_turn_short_draws_a_common_node_current_and_the_energy_balance_closes():
    ps = PS.with_overrides(["faults.tts_initial_fraction=0.05"])
    res = simulate_hifi(fault_scenario(ELEC, {"tts_onset": 1.0}), ps, duration_s=0.04)
    i0 = res["common_node_current_a"]
    assert np.all(res["tts_fraction"] >= 0.05) and np.max(res["tts_fraction"]) < 0.0501
    np.testing.assert_allclose(
        3 * i0, res["phase_current_a_a"] + res["phase_current_b_a"] + res["phase_current_c_a"], atol=1e-12
    )
    assert np.max(np.abs(i0[res.time_s > 0.02])) > 0.2
    # the breakdown path dissipates: the short's loss is in the balance, which closes
    assert res.metadata["energy_j"]["e_fault"] > 0.0
    assert res.metadata["energy_balance_relative_error"] < 1e-5
