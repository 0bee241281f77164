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
    runs = rep["runs"] + rep_mbdo["runs"] + rep_tts["runs"]
    assert [r["severity"] for r in rep_mbdo["runs"]] == ["a upper (1)", "b lower (4)"]
    assert {r["fault"] for r in runs} == {"EMDMD", "EMSE", "EMTTS", "MBDO", "MTEL", "MTBCKL", "REBCKL"}
    for run in rep_mbdo["runs"]:  # the phases, q current and torque of the drive that lost a switch
        # (phase a upper: its i_a sits in the hifi's 0.05 A diode window, and P_dc misses, docs/faults.md)
        keep = {"i_b_a", "i_c_a", "i_q_a", "motor_torque_nm"}
        for sig in run["signals"]:
            if sig["name"] in keep:
                assert sig["nrmse"] <= sig["goal_nrmse"], (run["severity"], sig)
    for run in runs:
        for s in run["signatures"]:
            assert s["hifi"] != 0.0 and math.isfinite(s["rt"])
            assert s["error"] <= fv.SIGNATURE_GOAL, (run["fault"], run["severity"], s)
        assert run["energy_balance_hifi"] < 1e-5
