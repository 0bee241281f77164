"""Each failure mode's signature against the healthy run of the same scenario (issue: PHM)."""

import numpy as np
import pytest

from ironbird.core import layout as L
from ironbird.params import load_params
from ironbird.scenarios import load_scenario
from ironbird.sim.model import Model
from ironbird.sim.simulate import simulate

PS = load_params()
RATE = PS["controller.step_rate_hz"]


def run(scenario, level="full", params=PS, **faults):
    """Run a scenario with fault inputs given as name=(start_s, value)."""
    sc = load_scenario(scenario)
    m = Model(params, level, rod_position_m=float(sc.initial.get("rod_position_m", 0.0)))
    u = sc.inputs(RATE)
    t = np.arange(u.shape[0]) / RATE
    for name, (t0, value) in faults.items():
        u[t >= t0, L.INPUT_NAMES.index(name)] = value
    out = m.run(u)
    return t, out, m


def hold_phase(t, lo, hi):
    return (t >= lo) & (t < hi)


def test_zero_severities_reproduce_the_healthy_run_bit_for_bit():
    _, healthy, _ = run("tet_sequence")
    _, zero, _ = run(
        "tet_sequence",
        magnet_degradation=(0.0, 0.0),
        efficiency_loss=(0.0, 0.0),
        eccentricity=(0.0, 0.0),
        tts_onset=(0.0, 0.0),
        switch_open=(0.0, 0.0),
        backlash_fault=(0.0, 0.0),
    )
    assert np.array_equal(healthy, zero)


def test_magnet_degradation_raises_the_q_current_for_the_same_load():
    t, healthy, _ = run("position_loop")
    _, faulty, _ = run("position_loop", magnet_degradation=(0.0, 0.2))
    hold = hold_phase(t, 0.45, 0.6)  # 160 N*m held by the motor
    ratio = faulty[hold, L.Y_IQ].mean() / healthy[hold, L.Y_IQ].mean()
    assert ratio == pytest.approx(1 / 0.8, rel=0.05)  # same torque from 80 % of the flux


def test_efficiency_loss_raises_current_and_dc_power_while_driving_a_load():
    t, healthy, _ = run("speed_loop")
    _, faulty, _ = run("speed_loop", efficiency_loss=(0.0, 0.3))
    move = hold_phase(t, 0.05, 0.16)
    assert np.mean(np.abs(faulty[move, L.Y_IQ])) > 1.02 * np.mean(np.abs(healthy[move, L.Y_IQ]))
    assert np.mean(faulty[move, L.Y_PDC]) > 1.02 * np.mean(healthy[move, L.Y_PDC])


def test_turn_to_turn_short_makes_a_common_node_current_that_grows_with_temperature():
    hot = PS.with_overrides(["thermal.ambient_temperature_k=413.15"])
    t, out_cold, m_cold = run("speed_loop", tts_onset=(0.02, 1.0))
    _, out_hot, m_hot = run("speed_loop", params=hot, tts_onset=(0.02, 1.0))
    assert np.all(out_cold[t < 0.02, L.Y_I0] == 0.0)
    fast = hold_phase(t, 0.06, 0.16)
    i0 = out_cold[fast, L.Y_I0]
    assert np.max(np.abs(i0)) > 0.05
    # phase unbalance: the phase currents no longer sum to zero
    s = out_cold[fast, L.Y_IA] + out_cold[fast, L.Y_IB] + out_cold[fast, L.Y_IC]
    assert np.max(np.abs(s)) > 0.1
    # Arrhenius: growth over the run at two winding temperatures
    w0 = PS["faults.tts_initial_fraction"]
    g_cold = m_cold.state["tts_fraction"] - w0
    g_hot = m_hot.state["tts_fraction"] - w0
    assert g_cold > 0 and g_hot > 5 * g_cold
    ea, kb = PS["faults.tts_activation_energy_ev"], 8.617333262e-5
    t_cold = np.mean(out_cold[t >= 0.02, L.Y_TW])
    t_hot = np.mean(out_hot[t >= 0.02, L.Y_TW])
    expected = np.exp(-ea / kb * (1 / t_hot - 1 / t_cold))
    assert g_hot / g_cold == pytest.approx(expected, rel=0.05)
    # the extra dissipation of the short is drawn from the DC source
    assert m_cold.energy_breakdown()["e_fault"] > 0


def test_static_eccentricity_puts_a_rotor_angle_periodic_ripple_on_id_iq():
    t, healthy, _ = run("speed_loop")
    _, faulty, _ = run("speed_loop", eccentricity=(0.0, 0.5))
    steady = hold_phase(t, 0.06, 0.1)  # near 2000 rpm, no load
    f_e = PS["motor.pole_pairs"] * 209.44 / (2 * np.pi)

    def band_amplitude(sig, lo, hi):
        w = np.hanning(len(sig))
        s = (sig - sig.mean()) * w
        spec = np.abs(np.fft.rfft(s)) * 2 / w.sum()
        f = np.fft.rfftfreq(len(s), 1 / RATE)
        return spec[(f >= lo) & (f <= hi)].max()

    # a negative-sequence back-EMF: ripple at twice the electrical frequency
    for col, margin in ((L.Y_ID, 50.0), (L.Y_IQ, 10.0)):  # i_q also carries the speed transient
        a_h = band_amplitude(healthy[steady, col], 1.8 * f_e, 2.2 * f_e)
        a_f = band_amplitude(faulty[steady, col], 1.8 * f_e, 2.2 * f_e)
        assert a_f > 0.5 and a_f > margin * a_h, (col, a_f, a_h)


def test_open_upper_switch_suppresses_positive_current_in_its_phase():
    t, out, _ = run("speed_loop", switch_open=(0.0, 1.0))
    load = hold_phase(t, 0.1, 0.15)  # 2.5 N*m shaft load: ~3.6 A
    ia, ib = out[load, L.Y_IA], out[load, L.Y_IB]
    # phase a cannot source current: the clamp holds its end-of-step current at zero (what is left
    # is the step's rotor-angle update with the new speed, measured 2.4 mA) while it motors
    assert -ia.min() > 5.0 and ia.max() < 0.02
    assert ib.max() > 0.5 * -ib.min()  # phase b still conducts both ways
    _, healthy, _ = run("speed_loop")
    iah = healthy[load, L.Y_IA]
    assert iah.max() > 0.8 * -iah.min()


def test_open_lower_switch_suppresses_negative_current_in_its_phase():
    t, out, _ = run("speed_loop", switch_open=(0.0, 4.0))
    load = hold_phase(t, 0.1, 0.15)
    ib, ic = out[load, L.Y_IB], out[load, L.Y_IC]
    assert ib.max() > 5.0 and ib.min() > -0.02  # phase b cannot sink current
    assert -ic.min() > 0.5 * ic.max()  # phase c still conducts both ways


@pytest.mark.parametrize("mode,lvdt_follows", [(1, "surface"), (2, "rod")])
def test_backlash_wear_grows_with_usage_and_shows_on_the_lvdt_only_for_mtbckl(mode, lvdt_follows):
    ps = PS.with_overrides(["kinematics.rod_end_backlash_m=0.0002", "faults.backlash_wear_rate_m_per_j=2e-6"])
    t, out, _m = run("flight_profile", params=ps, backlash_fault=(1.0, float(mode)))
    b = out[:, L.Y_BACKLASH]
    assert np.all(b[t < 1.0] == 0.0002)  # no wear before the fault
    assert np.all(np.diff(b) >= 0.0) and b[-1] > 2 * 0.0002
    # expected wear: rate x integral of |rod speed| x |rod force|
    v = np.gradient(out[:, L.Y_XR], 1 / RATE)
    work = np.sum(np.abs(v * out[:, L.Y_F])[t >= 1.0]) / RATE
    assert b[-1] - 0.0002 == pytest.approx(2e-6 * work, rel=0.05)
    lvdt = out[:, L.Y_XR_MEAS]
    lsb = PS["sensors.lvdt_range_m"] / 2 ** PS["sensors.lvdt_bits"]
    err_rod = np.max(np.abs(lvdt - out[:, L.Y_XR])[t >= 1.0])
    if lvdt_follows == "rod":  # REBCKL: downstream of the LVDT
        assert err_rod <= lsb
    else:  # MTBCKL: the LVDT reads across it
        assert err_rod > 0.25 * b[-1]


def test_all_faults_at_once_stay_finite_and_close_the_energy_balance():
    res = simulate("tet_sequence", PS, level="V22")
    for name in res.names:
        assert np.all(np.isfinite(res[name])), name
    assert res.metadata["energy_balance_relative_error"] <= 0.005


def test_switching_faults_on_and_off_mid_run_keeps_the_states_continuous():
    on, off = 0.06, 0.12
    sc = load_scenario("speed_loop")
    m = Model(PS, "full", rod_position_m=float(sc.initial["rod_position_m"]))
    u = sc.inputs(RATE)
    t = np.arange(u.shape[0]) / RATE
    window = (t >= on) & (t < off)
    u[window, L.INPUT_NAMES.index("eccentricity")] = 0.5
    u[window, L.INPUT_NAMES.index("magnet_degradation")] = 0.3
    rec = m.run(u)
    l_min = min(PS["motor.d_inductance_h"], PS["motor.q_inductance_h"])
    v_max = PS["inverter.max_modulation"] * PS["supply.voltage_v"] / np.sqrt(3)
    di_bound = (2 * v_max) / l_min / RATE  # the most a current can move in a step
    for k in (int(on * RATE), int(off * RATE)):
        for col in (L.Y_ID, L.Y_IQ):
            assert abs(rec[k + 1, col] - rec[k, col]) < di_bound
        for col in (L.Y_OMEGA_M, L.Y_XR, L.Y_BETA, L.Y_TW):
            normal = np.max(np.abs(np.diff(rec[k - 240 : k - 1, col])))
            assert abs(rec[k + 1, col] - rec[k, col]) <= 3 * normal + 1e-12
    # after switching off the ripple dies out: the healthy run and this one converge
    _, healthy, _ = run("speed_loop")
    late = t > off + 0.03
    assert np.max(np.abs(rec[late, L.Y_ID] - healthy[late, L.Y_ID])) < 0.5
