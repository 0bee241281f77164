"""The zero-sequence current path of a connected common node (EMTTS) in the real-time model.

With the star point floating the zero sequence of the leg voltages has no current to drive; a
turn-to-turn short connects the common node (as the high-fidelity model and the EMTTS map do), and
then the zero sequence of the dead-time errors (and of an open switch's leg) drives its own
circuit L_0 di_0/dt = v_0 - R_tot i_0, L_0 = L_q (phases without mutual coupling).

Hand-derived: balanced phase currents well above i_band make each leg error a square wave
-v_err sign(i_k); the zero sequence of three such waves, (1/3) sum_k, is a square wave of
amplitude v_err/3 at three times the electrical frequency, whose fundamental (4/pi) v_err/3
drives |I_3| = (4/pi)(v_err/3) / |R_tot + j 3 w_e L_q| through the node (the smoothing over i_band
is taken into account below by evaluating the smoothed sign numerically)."""

import math

import numpy as np
import pytest

from ironbird.analysis.fault_validation import ELEC, ELEC_WINDOW_S, fault_scenario, harmonic
from ironbird.params import load_params
from ironbird.sim.simulate import simulate

PS = load_params().with_overrides(["faults.tts_initial_fraction=0.01"])
V_ERR = PS["supply.voltage_v"] * PS["inverter.dead_time_s"] * PS["inverter.pwm_frequency_hz"]
R_TOT = PS["motor.resistance_ohm"] + PS["inverter.conduction_resistance_ohm"]
LQ = PS["motor.q_inductance_h"]
P = PS["motor.pole_pairs"]
BAND = PS["inverter.sign_smoothing_current_a"]


@pytest.fixture(scope="module")
def runs():
    sc = fault_scenario(ELEC, {"tts_onset": 1.0})
    ideal = PS.with_overrides(["inverter.dead_time_s=0"])
    return simulate(sc, PS, level="full"), simulate(sc, ideal, level="full")


def test_the_dead_time_drives_the_third_harmonic_zero_sequence_current_through_the_node(runs):
    res, _ = runs
    k = res.time_s >= ELEC_WINDOW_S
    i_d, i_q = float(np.mean(res["i_d_a"][k])), float(np.mean(res["i_q_a"][k]))
    w_e = P * float(np.mean(res["rotor_speed_rad_s"][k]))
    # the zero sequence of the smoothed-sign errors of balanced currents, its 3rd harmonic
    th = np.linspace(0.0, 2 * math.pi, 7200, endpoint=False)
    amp, phi = math.hypot(i_d, i_q), math.atan2(i_q, i_d)
    v0 = sum(-V_ERR * np.tanh(amp * np.cos(th + phi - 2 * math.pi * j / 3) / BAND) for j in range(3)) / 3
    v3 = abs(2.0 * np.mean(v0 * np.exp(-3j * th)))
    # the square wave's fundamental, reduced by the smoothing over i_band (|i| = 4.5 A here)
    assert 0.8 < v3 / (4 / math.pi * V_ERR / 3) < 1.0
    expected = v3 / abs(R_TOT + 3j * w_e * LQ)
    got = abs(harmonic(res, "common_node_current_a", 3, ELEC_WINDOW_S))
    assert got == pytest.approx(expected, rel=0.05)


def test_without_a_zero_sequence_voltage_the_zero_sequence_state_stays_zero(runs):
    _, ideal = runs
    k = ideal.time_s >= ELEC_WINDOW_S
    # the node current is then the map's phasor alone: no third harmonic (0.05 mA from the map's
    # response to the current ripple, against 0.13 A with the dead time)
    assert abs(harmonic(ideal, "common_node_current_a", 3, ELEC_WINDOW_S)) < 1e-3
    assert np.ptp(ideal["common_node_current_a"][k]) > 0.0


@pytest.mark.parametrize("switch", [0.0, 1.0])
def test_energy_balance_closes_with_the_zero_sequence_circuit(switch, runs):
    # with an open switch too (MBDO with the node connected: the open leg's zero sequence)
    sc = fault_scenario(ELEC, {"tts_onset": 1.0, "switch_open": switch})
    res = runs[0] if switch == 0.0 else simulate(sc, PS, level="full")
    assert res.metadata["energy_balance_relative_error"] < 3e-3
    if switch:  # the open upper switch of phase a: its current does not go positive
        k = res.time_s >= ELEC_WINDOW_S
        assert np.max(res["i_a_a"][k]) < 0.05 * np.max(np.abs(res["i_a_a"][k]))
