"""Offline fault maps: the shipped tables (and the generator's fresh output) against closed forms
and independent solutions of their circuit / field models, never against the generator itself."""

import itertools
import math

import numpy as np
import pytest

from ironbird.faults import generate
from ironbird.faults.eccentricity_map import (
    build_eccentricity_map,
    dq_perturbation,
    eccentricity_fourier,
    phase_scales,
)
from ironbird.faults.tts_map import simulate_three_phase, solve_phase_a
from ironbird.params import load_params

PS = load_params()
R = PS["motor.resistance_ohm"]
L_MEAN = 0.5 * (PS["motor.d_inductance_h"] + PS["motor.q_inductance_h"])
R_F = PS["faults.tts_short_resistance_ohm"]
PSI = PS["motor.flux_linkage_wb"]
GAIN = PS["faults.eccentricity_harmonic_gain"]


@pytest.fixture(scope="module", params=["shipped", "regenerated"])
def tables(request, tmp_path_factory):
    """{file name: rows} of the shipped CSVs, or of the generator's fresh output."""
    if request.param == "shipped":
        paths = [generate.TTS_FILE, generate.ECC_FILE]
    else:
        paths = generate.write(PS, tmp_path_factory.mktemp("maps"))
    return {p.name: np.loadtxt(p, delimiter=",", skiprows=1) for p in paths}


def _tts(tables):
    rows = tables[generate.TTS_FILE.name]
    w, we = rows[:, 0], rows[:, 1]
    g_i = rows[:, 2] + 1j * rows[:, 3]
    g_e = rows[:, 4] + 1j * rows[:, 5]
    return w, we, g_i, g_e, rows[:, 6], rows[:, 7], rows[:, 8] + 1j * rows[:, 9]


def test_tts_table_without_short_is_zero_and_its_grid_is_the_stated_one(tables):
    w, we, g_i, g_e, p_ii, p_ee, p_ie = _tts(tables)
    assert np.unique(w).size == 16 and np.unique(we).size == 32
    assert w.max() == pytest.approx(PS["faults.tts_max_fraction"])
    assert we.max() == pytest.approx(1.25 * PS["motor.pole_pairs"] * PS["motor.max_speed_rad_s"])
    healthy = w == 0.0
    for col in (g_i, g_e, p_ii, p_ee, p_ie):  # zero up to round-off
        assert np.abs(col[healthy]).max() <= 1e-12
    assert np.all(np.abs(g_i[~healthy]) > 0.0)


def test_tts_table_at_standstill_matches_the_resistive_divider(tables):
    # omega = 0: the windings are resistances; the shorted section W R in parallel with R_f.
    # I_nom = 1 A, E = 0 (terminal voltage R): I_a = (W R + R_f) / (W R + R_f - W^2 R)
    # I_nom = 0, E = 1 V (terminal voltage 1 V): I_a = W^2 / (W R + R_f - W^2 R)
    w, we, g_i, g_e, p_ii, _, _ = _tts(tables)
    dc = we == 0.0
    wd = w[dc]
    den = wd * R + R_F - wd**2 * R
    np.testing.assert_allclose(g_i[dc].real, ((wd * R + R_F) / den - 1.0) / 3.0, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(g_e[dc].real, wd**2 / den / 3.0, rtol=1e-12, atol=1e-15)
    assert np.all(g_i[dc].imag == 0.0) and np.all(g_e[dc].imag == 0.0)
    # the extra loss is the extra input power 0.5 R (I_a - 1) at the terminal voltage R
    np.testing.assert_allclose(p_ii[dc], 0.5 * R * 3.0 * g_i[dc].real, rtol=1e-10, atol=1e-15)


def test_tts_extra_loss_is_the_extra_input_power_at_every_grid_point(tables):
    # with E = 0 no power leaves the circuit and inductors store none over a cycle: the faulty
    # phase dissipates what its terminal takes, 0.5 Re(V conj(I_a)) with V = (R + j w L) I_nom
    w, we, g_i, _, p_ii, _, _ = _tts(tables)
    i_a = 1.0 + 3.0 * g_i
    taken = 0.5 * ((R + 1j * we * L_MEAN) * np.conj(i_a)).real
    np.testing.assert_allclose(p_ii, taken - 0.5 * R, rtol=1e-9, atol=1e-12 * R)
    assert np.all(p_ii[w > 0] > 0.0)  # a short only ever adds loss


@pytest.mark.slow
def test_shipped_tts_gains_match_the_time_domain_three_phase_model():
    shipped = np.loadtxt(generate.TTS_FILE, delimiter=",", skiprows=1)
    w, we, g_i, g_e, _, _, _ = _tts({generate.TTS_FILE.name: shipped})
    row = 10 * 32 + 20  # an interior grid point
    i_nom, e = 4.0 + 1.0j, 1j * we[row] * PSI
    i_a = simulate_three_phase(w[row], we[row], R, L_MEAN, R_F, i_nom, e)
    i_0 = g_i[row] * i_nom + g_e[row] * e  # the map's common-node current
    assert abs((i_a - i_nom) / 3.0 - i_0) <= 1e-5 * abs(i_a)


def _span_mean_inv_gap(e, lo, hi):
    """Closed form of the mean of 1 / (1 - e cos a) over [lo, hi] inside [-pi, pi]."""
    c = math.sqrt((1.0 + e) / (1.0 - e))

    def f(a):
        return (2.0 / math.sqrt(1.0 - e * e)) * (
            math.pi / 2 if a == math.pi else math.atan(c * math.tan(a / 2))
        )

    return (f(hi) - f(lo)) / (hi - lo)


def test_eccentricity_table_matches_the_closed_form_gap_permeance_and_park(tables):
    rows = tables[generate.ECC_FILE.name]
    e, th = rows[:, 0], rows[:, 1]
    assert np.unique(e).size == 10 and np.unique(th).size == 64 and e.max() == pytest.approx(0.9)
    dd = np.zeros_like(e)
    dq = np.zeros_like(e)
    ddd = np.zeros_like(e)
    ddq = np.zeros_like(e)
    for ev in np.unique(e):
        m = e == ev
        # phase a under the narrowest gap spans [-pi/3, pi/3]; b and c span [pi/3, pi] and
        # [-pi, -pi/3] (mirror images: equal scales)
        s_a = (1 - GAIN) + GAIN * _span_mean_inv_gap(ev, -math.pi / 3, math.pi / 3)
        s_b = (1 - GAIN) + GAIN * _span_mean_inv_gap(ev, math.pi / 3, math.pi)
        delta = np.array([s_a, s_b, s_b]) - 1.0
        t = th[m][:, None] - np.array([0.0, 2 * np.pi / 3, 4 * np.pi / 3])
        # amplitude-invariant Park of the phase flux deviations delta_k psi cos(theta - shift_k)
        dd[m] = 2 / 3 * PSI * (delta * np.cos(t) ** 2).sum(axis=1)
        dq[m] = -2 / 3 * PSI * (delta * np.cos(t) * np.sin(t)).sum(axis=1)
        ddd[m] = -2 / 3 * PSI * (delta * np.sin(2 * t)).sum(axis=1)
        ddq[m] = -2 / 3 * PSI * (delta * np.cos(2 * t)).sum(axis=1)
    scale = np.abs(dd).max()
    assert scale > 0.01 * PSI  # the severest case is no small effect
    # the generator averages 1/g over 512 points of each span: ~1e-3 of the deviation
    for got, want in ((rows[:, 2], dd), (rows[:, 3], dq), (rows[:, 4], ddd), (rows[:, 5], ddq)):
        np.testing.assert_allclose(got, want, rtol=0, atol=5e-3 * scale)
    assert np.all(rows[e == 0.0, 2:] == 0.0)


@pytest.mark.slow
@pytest.mark.parametrize("w_frac,omega_e", [(0.02, 300.0), (0.15, 600.0), (0.3, 1000.0)])
def test_tts_phasor_solution_matches_the_time_domain_three_phase_model(w_frac, omega_e):
    r, l, r_f = PS["motor.resistance_ohm"], PS["motor.q_inductance_h"], PS["faults.tts_short_resistance_ohm"]
    i_nom, e = 4.0 + 1.0j, 1j * omega_e * PS["motor.flux_linkage_wb"]
    i_a, _, _ = solve_phase_a(w_frac, omega_e, r, l, r_f, i_nom, e)
    i_a_time = simulate_three_phase(w_frac, omega_e, r, l, r_f, i_nom, e)
    assert abs(i_a - i_a_time) / abs(i_a) < 1e-6


def test_tts_map_limits():
    r, l, r_f = 1.0, 2e-3, 0.05
    # no short: the faulty phase draws exactly the commanded current
    i_a, _i_s, i_f = solve_phase_a(0.0, 500.0, r, l, r_f, 3.0 + 2.0j, 50j)
    assert abs(i_a - (3.0 + 2.0j)) < 1e-12 and abs(i_f) < 1e-12
    # a short at standstill with no current draws nothing
    i_a, _, _ = solve_phase_a(0.1, 0.0, r, l, r_f, 0j, 0j)
    assert i_a == 0
    # the circulating current grows with the shorted fraction at speed
    currents = [abs(solve_phase_a(w, 800.0, r, l, r_f, 0j, 120j)[2]) for w in (0.02, 0.1, 0.3)]
    assert currents == sorted(currents) and currents[0] > 0


def test_eccentricity_map_is_zero_when_healthy_and_grows_with_severity():
    table = build_eccentricity_map(0.154, 0.5)
    assert np.all(table[0] == 0.0)
    ripple = [np.ptp(table[i, :, 0]) for i in range(table.shape[0])]
    assert all(b > a for a, b in itertools.pairwise(ripple))


def test_eccentricity_unbalances_the_phase_flux_scales():
    s = phase_scales(0.4, 0.5)
    assert s[0] > 1.0 > s[1] and s[1] == pytest.approx(s[2])  # narrow gap under phase a
    assert np.allclose(phase_scales(0.0, 0.5), 1.0)


def test_eccentricity_fourier_form_reproduces_the_map():
    table = build_eccentricity_map(0.154, 0.5)
    coef = eccentricity_fourier(table)
    th = np.arange(table.shape[1]) * 2 * np.pi / table.shape[1]
    for i in range(table.shape[0]):
        a0, ac, a_s, b0, bc, b_s = coef[i]
        assert np.allclose(a0 + ac * np.cos(2 * th) + a_s * np.sin(2 * th), table[i, :, 0], atol=1e-14)
        assert np.allclose(b0 + bc * np.cos(2 * th) + b_s * np.sin(2 * th), table[i, :, 1], atol=1e-14)
        assert np.allclose(2 * (a_s * np.cos(2 * th) - ac * np.sin(2 * th)), table[i, :, 2], atol=1e-13)
    dd, dq = dq_perturbation(0.3, 0.5, 0.154, th)
    assert np.max(np.abs(dd)) > 0 and np.max(np.abs(dq)) > 0
