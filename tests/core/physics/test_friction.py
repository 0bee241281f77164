"""Modified Karnopp friction (Table 3, section 4.2): each region's formula, sticking, breakaway."""

import pytest

from ironbird.core.physics.friction import (
    MODE_AIDING,
    MODE_OPPOSING,
    MODE_STICK,
    MODE_TRANSITION,
    dynamic_friction,
    karnopp,
)

ETA_D, ETA_I, T_NLD, T_NDB = 0.9, 0.8, 0.1, 0.15
W0 = 1.0


@pytest.mark.parametrize("s", [1.0, -1.0])
def test_opposing_region_formula(s):
    t_ds = 2.0 * s  # load torque against the motion
    t_f, mode = dynamic_friction(s, t_ds, ETA_D, ETA_I, T_NLD, T_NDB)
    assert mode == MODE_OPPOSING
    assert t_f == pytest.approx((1 / ETA_D - 1) * t_ds + T_NLD * s)
    # the motor supplies t_ds / eta_d + T_NLD in steady motion
    assert (t_ds + t_f) * s == pytest.approx(2.0 / ETA_D + T_NLD)


@pytest.mark.parametrize("s", [1.0, -1.0])
def test_aiding_region_formula(s):
    t_ds = -2.0 * s  # load pushes in the direction of motion
    t_f, mode = dynamic_friction(s, t_ds, ETA_D, ETA_I, T_NLD, T_NDB)
    assert mode == MODE_AIDING
    assert t_f == pytest.approx((ETA_I - 1) * t_ds + T_NDB * ETA_I * s)
    # the load delivers eta_i (|t_ds| - T_NDB) to the motor
    assert -(t_ds + t_f) * s == pytest.approx(ETA_I * (2.0 - T_NDB))


@pytest.mark.parametrize("s", [1.0, -1.0])
def test_transition_region_formula_and_continuity(s):
    t_ds = -0.05 * s
    t_f, mode = dynamic_friction(s, t_ds, ETA_D, ETA_I, T_NLD, T_NDB)
    assert mode == MODE_TRANSITION
    assert t_f == pytest.approx(T_NLD * s + (T_NLD / T_NDB - 1) * t_ds)
    # continuity at both region borders
    at0, _ = dynamic_friction(s, 0.0, ETA_D, ETA_I, T_NLD, T_NDB)
    assert at0 == pytest.approx(T_NLD * s)
    eps = 1e-9
    inner, _ = dynamic_friction(s, (-T_NDB + eps) * s, ETA_D, ETA_I, T_NLD, T_NDB)
    outer, _ = dynamic_friction(s, (-T_NDB - eps) * s, ETA_D, ETA_I, T_NLD, T_NDB)
    assert inner == pytest.approx(outer, abs=1e-8)
    assert inner == pytest.approx(T_NDB * s, abs=1e-8)


def test_friction_always_opposes_motion_when_sliding():
    for w in (-50.0, -1.5, 1.5, 50.0):
        for t_ds in (-5.0, -0.1, 0.0, 0.05, 5.0):
            t_f, stick, _ = karnopp(w, 0.0, t_ds, W0, ETA_D, ETA_I, T_NLD, T_NDB, 1.2, 0.0, True)
            assert not stick
            assert t_f * w > 0.0


def test_sticks_while_net_torque_below_static_limit_and_friction_is_reactive():
    for t_a in (-0.11, -0.05, 0.0, 0.05, 0.11):  # below 1.2 * T_NLD = 0.12
        t_f, stick, mode = karnopp(0.3, t_a, 0.0, W0, ETA_D, ETA_I, T_NLD, T_NDB, 1.2, 0.0, True)
        assert stick and mode == MODE_STICK
        assert t_f == t_a  # equals the net torque, never more


def test_breaks_away_above_static_limit_with_limit_torque():
    t_f, stick, mode = karnopp(0.0, 0.13, 0.0, W0, ETA_D, ETA_I, T_NLD, T_NDB, 1.2, 0.0, True)
    assert not stick and mode == MODE_TRANSITION  # tau = 0 is the opposing/transition border
    assert t_f == pytest.approx(1.2 * T_NLD)
    assert 0.13 - t_f > 0.0  # net torque left to accelerate


def test_backdriving_starts_exactly_beyond_t_ndb():
    # no motor torque, load torque aiding positive rotation: net active torque = -t_ds
    below = karnopp(0.0, 0.149, -0.149, W0, ETA_D, ETA_I, T_NLD, T_NDB, 1.0, 0.0, True)
    above = karnopp(0.0, 0.151, -0.151, W0, ETA_D, ETA_I, T_NLD, T_NDB, 1.0, 0.0, True)
    assert below[1] is True
    assert above[1] is False and above[2] == MODE_AIDING


def test_constant_friction_of_the_reference_model_ignores_load():
    t_f, stick, _ = karnopp(10.0, 0.0, 5.0, W0, ETA_D, ETA_I, T_NLD, T_NDB, 1.2, 0.0, False)
    assert not stick and t_f == pytest.approx(T_NLD)


def test_brake_adds_a_coulomb_torque_to_the_static_limit():
    t_f, stick, _ = karnopp(0.0, 3.0, 0.0, W0, ETA_D, ETA_I, T_NLD, T_NDB, 1.0, 5.0, True)
    assert stick and t_f == 3.0
    t_f, stick, _ = karnopp(0.0, 6.0, 0.0, W0, ETA_D, ETA_I, T_NLD, T_NDB, 1.0, 5.0, True)
    assert not stick and t_f == pytest.approx(5.0 + T_NLD)
