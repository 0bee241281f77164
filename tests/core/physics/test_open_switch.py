"""MBDO: the open-switch clamp as a complementarity on the current predicted at the end of the step.

Hand-derived expectations: the corrected voltages, integrated by the step's own dq equations
(forward Euler, or trapezoidal past its stability) and read on the open phase's axis rotated by
w_e dt, give an end-of-step current that never crosses zero in the forbidden direction unless the
leg sits at the rail (diode conduction); the leg is only moved towards that rail, never past it,
and left alone when the switch would not be needed."""

import math

import numpy as np
import pytest

from ironbird.core.physics.faults import open_switch_correction
from ironbird.core.physics.motor import dq_derivatives, dq_trapezoid_rates, inverse_park

R, LD, LQ, PSI, P, VDC, DT = 1.05, 2.19e-3, 2.4e-3, 0.1, 3.0, 270.0, 1 / 12000
WE_FE = 2.0 / DT  # trapezoidal above this electrical speed (illustrative)


def _end_current(v_d, v_q, i_d, i_q, w, th_e, k, i_zero):
    did, diq = dq_derivatives(v_d, v_q, i_d, i_q, w, R, LD, LQ, PSI, 0.0, 0.0, 0.0, P, 1 / LD, 1 / LQ)
    if abs(P * w) > WE_FE:
        did, diq = dq_trapezoid_rates(did, diq, P * w, R, LD, LQ, 1 / LD, 1 / LQ, DT)
    th1 = th_e + P * w * DT - 2 * math.pi * k / 3
    return (i_d + DT * did) * math.cos(th1) - (i_q + DT * diq) * math.sin(th1) + i_zero


def _case(rng):
    i_d, i_q = rng.uniform(-15, 15, 2)
    w = rng.uniform(-1500, 1500)
    th_e = rng.uniform(0, 2 * math.pi)
    v = rng.uniform(0, 1) * 0.577 * VDC
    ang = rng.uniform(0, 2 * math.pi)
    i_zero = rng.choice([0.0, rng.uniform(-0.5, 0.5)])  # a common-node current (EMTTS)
    return i_d, i_q, w, th_e, v * math.cos(ang), v * math.sin(ang), i_zero


@pytest.mark.parametrize("switch", [1, 2, 3, 4, 5, 6])
def test_the_open_phase_current_never_crosses_zero_unless_its_leg_is_at_the_rail(switch):
    rng = np.random.default_rng(switch)
    k, upper = (switch - 1) // 2, switch % 2 == 1
    sign = 1.0 if upper else -1.0  # the current direction the open switch would carry
    n_slide = n_diode = n_free = 0
    for _ in range(4000):
        i_d, i_q, w, th_e, v_d, v_q, i_zero = _case(rng)
        c, s = math.cos(th_e), math.sin(th_e)
        v_abc = inverse_park(v_d, v_q, c, s)
        i_abc = [x + i_zero for x in inverse_park(i_d, i_q, c, s)]
        did, diq = dq_derivatives(v_d, v_q, i_d, i_q, w, R, LD, LQ, PSI, 0.0, 0.0, 0.0, P, 1 / LD, 1 / LQ)
        dv_d, dv_q, dva, dvb, dvc, dv0 = open_switch_correction(
            *v_abc,
            *i_abc,
            switch,
            VDC,
            c,
            s,
            i_d,
            i_q,
            did,
            diq,
            abs(P * w) > WE_FE,
            P * w,
            R,
            LD,
            LQ,
            1 / LD,
            1 / LQ,
            DT,
            False,
            0.0,
            0.0,
            1.0,  # no stator-frame hold: the end current below integrates the dq voltage as held
            0.0,
        )
        assert dv0 == 0.0  # the star point floats: no zero sequence
        before = _end_current(v_d, v_q, i_d, i_q, w, th_e, k, i_zero)
        after = _end_current(v_d + dv_d, v_q + dv_q, i_d, i_q, w, th_e, k, i_zero)
        dl = (dva, dvb, dvc)[k] * 1.5  # leg change: the phase moves by 2/3 of it
        v0 = 0.5 * VDC - 0.5 * (max(v_abc) + min(v_abc))
        leg = v_abc[k] + v0 + dl
        # the phase voltages move as one leg: dl (e_k - 1/3), and dq agrees with abc
        assert sum((dva, dvb, dvc)) == pytest.approx(0.0, abs=1e-9)
        assert dv_d == pytest.approx(2 / 3 * dl * math.cos(th_e - 2 * math.pi * k / 3), abs=1e-9)
        if sign * before <= 0.0:  # the switch is not needed: nothing changes
            assert (dv_d, dv_q, dva, dvb, dvc) == (0.0, 0.0, 0.0, 0.0, 0.0)
            n_free += 1
            continue
        assert sign * dl < 0.0  # the leg only moves away from the open switch's rail
        rail = 0.0 if upper else VDC
        if abs(leg - rail) < 1e-9:  # diode conduction: the current may flow, the leg is at the rail
            assert sign * after >= -1e-9
            n_diode += 1
        else:  # diode off, leg floating between its command and the rail: zero end current
            assert after == pytest.approx(0.0, abs=1e-9)
            assert sign * (leg - rail) > 0.0
            n_slide += 1
    assert min(n_slide, n_diode, n_free) > 100  # every branch exercised


@pytest.mark.parametrize("switch", [1, 4])
def test_with_the_common_node_connected_the_open_phase_takes_the_whole_leg_change(switch):
    # EMTTS connects the star point: phase k sees all of dl (dq part (2/3) dl, zero sequence
    # dl / 3), the other phases nothing; the zero sequence drives the zero-sequence current
    # L_0 di_0/dt = v_0 - R i_0, so the end current of phase k includes i_0's own step
    rng = np.random.default_rng(10 + switch)
    k, upper = (switch - 1) // 2, switch % 2 == 1
    sign = 1.0 if upper else -1.0
    n_slide = 0
    for _ in range(2000):
        i_d, i_q, w, th_e, v_d, v_q, i_z = _case(rng)
        c, s = math.cos(th_e), math.sin(th_e)
        v_abc = inverse_park(v_d, v_q, c, s)
        i_abc = [x + i_z for x in inverse_park(i_d, i_q, c, s)]
        did, diq = dq_derivatives(v_d, v_q, i_d, i_q, w, R, LD, LQ, PSI, 0.0, 0.0, 0.0, P, 1 / LD, 1 / LQ)
        diz = -DT * R * i_z / LQ  # the zero-sequence current's step at zero zero-sequence voltage
        g0 = DT / (3.0 * LQ)
        dv_d, dv_q, dva, dvb, dvc, dv0 = open_switch_correction(
            *v_abc, *i_abc, switch, VDC, c, s, i_d, i_q, did, diq, abs(P * w) > WE_FE, P * w,
            R, LD, LQ, 1 / LD, 1 / LQ, DT, True, diz, g0, 1.0, 0.0,
        )  # fmt: skip
        dl = (dva, dvb, dvc)[k]
        assert [x for j, x in enumerate((dva, dvb, dvc)) if j != k] == [0.0, 0.0]
        assert dv0 == pytest.approx(dl / 3.0, abs=1e-12)
        assert dv_d == pytest.approx(2 / 3 * dl * math.cos(th_e - 2 * math.pi * k / 3), abs=1e-9)
        i_z1 = i_z + diz + DT * dv0 / LQ  # forward Euler of the zero-sequence circuit
        after = _end_current(v_d + dv_d, v_q + dv_q, i_d, i_q, w, th_e, k, i_z1)
        if dl == 0.0:
            continue
        assert sign * dl < 0.0
        v0 = 0.5 * VDC - 0.5 * (max(v_abc) + min(v_abc))
        leg = v_abc[k] + v0 + dl
        if abs(leg - (0.0 if upper else VDC)) > 1e-9:  # diode off: the current slides at zero
            assert after == pytest.approx(0.0, abs=1e-9)
            n_slide += 1
        else:
            assert sign * after >= -1e-9
    assert n_slide > 100
