"""``validate --faults``: the real-time and high-fidelity models agree on every fault's signature
(one severity per fault, the goal 10 %), the features measure what they claim, bad input."""

import math

import numpy as np
import pytest

from ironbird.analysis import fault_validation as fv
from ironbird.errors import InputError
from ironbird.params import load_params
from ironbird.results import Results

PS = load_params()


def _record(t, **signals):
    return Results(t, signals, dict.fromkeys(signals, "1"), {"parameters": PS.to_nested()})


def test_harmonic_recovers_a_second_harmonic_phasor_over_whole_periods():
    t = np.arange(0, 0.2, 1 / 12000)
    theta_m = 150.0 * t
    th_e = PS["motor.pole_pairs"] * theta_m
    iq = 4.0 + 0.7 * np.cos(2 * th_e + 0.4)
    res = _record(t, rotor_angle_rad=theta_m, i_q_a=iq)
    c2 = fv.harmonic(res, "i_q_a", 2, 0.05)
    assert abs(c2) == pytest.approx(0.7, rel=2e-3) and np.angle(c2) == pytest.approx(0.4, abs=1e-2)


def test_lost_half_wave_of_a_removed_half_wave_is_one():
    t = np.arange(0, 0.1, 1 / 12000)
    i = 5.0 * np.sin(2 * math.pi * 70 * t)
    healthy = _record(t, i_a_a=i)
    assert fv.lost_half_wave(_record(t, i_a_a=np.minimum(i, 0.0)), healthy, 1, 0.0) == pytest.approx(1.0)
    assert fv.lost_half_wave(_record(t, i_a_a=np.maximum(i, 0.0)), healthy, 1, 0.0) == pytest.approx(0.0)


def test_zero_sequence_rms_of_a_sine_with_an_offset():
    """RMS of i_0 = m + A sin: sqrt(m^2 + A^2/2) over whole periods (the V22 signature), where the
    C_1 projection over a partial, reversing turn is dominated by the offset's leak."""
    t = np.arange(0, 0.3, 1 / 12000)
    theta_m = 0.35 * np.sin(2 * math.pi * 4 * t)  # reversing: about one electrical period
    i0 = -0.4 + 1.2 * np.sin(2 * math.pi * 48 * t)  # 12 whole periods in the window
    res = _record(t, rotor_angle_rad=theta_m, common_node_current_a=i0)
    res.metadata["scenario_name"] = fv.MECH
    k = t >= fv.MECH_WINDOW_S
    expect = math.sqrt(np.mean(i0[k]) ** 2 + np.var(i0[k]))
    assert fv.signature("zero_sequence_rms", res, None, PS, {}) == pytest.approx(expect, rel=1e-12)
    assert expect == pytest.approx(math.sqrt(0.4**2 + 1.2**2 / 2), rel=2e-3)


def test_unknown_fault_code_is_a_clear_error():
    with pytest.raises(InputError, match="EMSE"):
        fv.run_fault_validation(PS, ["EMSEE"])


@pytest.mark.slow
def test_rt_and_hifi_signatures_agree_at_one_severity_per_fault():
    # the higher severity of each fault; MBDO both: the phase-a upper and the phase-b lower switch
    rep = fv.run_fault_validation(PS, ["EMDMD", "EMSE", "MTEL", "MTBCKL", "REBCKL"], severities=(1,))
    rep_mbdo = fv.run_fault_validation(PS, ["MBDO"], severities=(0, 1))
    # EMTTS at W = 0.02 with the inverter dead time (both models): the real-time model's
    # zero-sequence state carries the dead time's zero sequence through the connected common node
    # (before it: 10.3 %, docs/faults.md)
    rep_tts = fv.run_fault_validation(PS, ["EMTTS"], severities=(0,))
    # all at once: the eccentric rotor's zero-sequence EMF drives the connected node too
    rep_all = fv.run_fault_validation(PS, ["V22"])
    node = next(s for s in rep_all["runs"][0]["signals"] if s["name"] == "common_node_current_a")
    assert node["nrmse"] <= node["goal_nrmse"], node  # 7.79 % without the zero-sequence EMF
    runs = rep["runs"] + rep_mbdo["runs"] + rep_tts["runs"] + rep_all["runs"]
    assert [r["severity"] for r in rep_mbdo["runs"]] == ["a upper (1)", "b lower (4)"]
    assert {r["fault"] for r in runs} == {"EMDMD", "EMSE", "EMTTS", "MBDO", "MTEL", "MTBCKL", "REBCKL", "V22"}
    for run in rep_mbdo["runs"]:  # the phases, q current and torque of the drive that lost a switch
        # (phase a upper: its i_a is near zero where the hifi's 5 mA diode window lets the
        # regularised diode through, and P_dc misses, docs/faults.md)
        keep = {"i_b_a", "i_c_a", "i_q_a", "motor_torque_nm"}
        for sig in run["signals"]:
            if sig["name"] in keep:
                assert sig["nrmse"] <= sig["goal_nrmse"], (run["severity"], sig)
    for run in runs:
        for s in run["signatures"]:
            assert s["hifi"] != 0.0 and math.isfinite(s["rt"])
            assert s["error"] <= fv.SIGNATURE_GOAL, (run["fault"], run["severity"], s)
        assert run["energy_balance_hifi"] < 1e-5
