"""Table 2 of the paper from the reference parameter set (a design requirement: +/-10 %)."""

import math

import numpy as np
import pytest

from ironbird.errors import InputError
from ironbird.params import load_params, table2_rows
from ironbird.params.dynamics import format_table2

TAU_POS = 0.02283  # s: 83.33 us / 3.65e-3, the position closed-loop time constant of the design

PAPER_ORDER = [
    ("Motor housing thermal time constant", 8797),
    ("Power drive unit thermal time constant", 5278),
    ("Motor winding thermal time constant", 88),
    ("Position closed loop (time constant or equivalent first order)", 1),
    ("Time constant of P-I speed controller", 0.601),
    ("Mechanical time constant at motor Je*Rm/Km^2", 0.327),
    ("Motor electric period at max speed", 0.320),
    ("Sampling of position setpoint from FCC", 0.220),
    ("Time constant of P-I current controller", 0.123),
    ("Electric time constant of motor windings", 0.096),
    ("Sampling period of the position control loop", 0.088),
    ("Sampling period of the speed control loop", 0.029),
    ("Period of cogging torque at max motor speed", 0.027),
    ("Period of the excitation carrier for the rod LVDT position sensor", 0.022),
    ("Sampling period of the current control loop", 3.65e-3),
    ("Sampling period of the duty cycle driving the inverter", 7.35e-6),
]


@pytest.fixture(scope="module")
def rows():
    return table2_rows(load_params(), TAU_POS)


def test_table2_has_the_16_rows_of_the_paper_in_order_with_paper_ratios(rows):
    assert [(r["effect"], r["paper_ratio"]) for r in rows] == PAPER_ORDER
    assert set(rows[0]) == {"effect", "seconds", "ratio", "paper_ratio", "source"}


def test_table2_sources_mark_simulated_and_hardware_rows(rows):
    sources = {r["effect"]: r["source"] for r in rows}
    assert sources.pop("Position closed loop (time constant or equivalent first order)") == "simulation"
    assert sources.pop("Period of the excitation carrier for the rod LVDT position sensor") == "hardware"
    assert sources.pop("Sampling period of the duty cycle driving the inverter") == "hardware"
    assert set(sources.values()) == {"parameters"}


def test_reference_set_meets_every_table2_ratio_within_10_percent(rows):
    off = [
        (r["effect"], r["ratio"], r["paper_ratio"])
        for r in rows
        if r["source"] != "simulation" and not abs(r["ratio"] / r["paper_ratio"] - 1.0) <= 0.10
    ]
    assert off == []


def test_position_row_is_tau_itself_and_ratios_are_seconds_over_tau(rows):
    assert rows[3]["seconds"] == TAU_POS and rows[3]["ratio"] == 1.0
    for r in rows:
        assert r["ratio"] == pytest.approx(r["seconds"] / TAU_POS, rel=1e-15)


def test_mechanical_time_constant_matches_hand_computation(rows):
    # J R / (1.5 p^2 psi^2) = J_e R_m / K_m^2 with K_m = 1.5 p psi, R_m = 1.5 R
    j, r, p, psi = 2.392e-3, 1.0, 3, 0.154
    by_hand = j * (1.5 * r) / (1.5 * p * psi) ** 2
    assert by_hand == pytest.approx(7.4711e-3, rel=1e-4)
    assert rows[5]["seconds"] == pytest.approx(by_hand, rel=1e-12)


def test_electric_period_cogging_period_and_thermal_rows_match_hand_computation(rows):
    assert rows[6]["seconds"] == pytest.approx(2 * math.pi / (3 * 286.72), rel=1e-12)  # 7.305 ms
    assert rows[12]["seconds"] == pytest.approx(2 * math.pi / (36 * 286.72), rel=1e-12)  # 0.609 ms
    # the coupled winding-housing network (C_w 22.4 J/K... from the reference set): eigenvalues
    # of [[-a, a], [g_wh/C_h, -b]] by hand
    ps = load_params()
    g_wh = 1 / ps["thermal.winding_to_housing_k_per_w"]
    g_ha = 1 / ps["thermal.housing_to_ambient_k_per_w"]
    a = g_wh / ps["thermal.winding_capacitance_j_per_k"]
    b = (g_wh + g_ha) / ps["thermal.housing_capacitance_j_per_k"]
    c = g_wh / ps["thermal.housing_capacitance_j_per_k"]
    lam = sorted(-np.linalg.eigvals(np.array([[-a, a], [c, -b]])))
    assert rows[2]["seconds"] == pytest.approx(1 / lam[1], rel=1e-12)  # winding (fast)
    assert rows[0]["seconds"] == pytest.approx(1 / lam[0], rel=1e-12)  # housing (slow)
    # weak coupling limit: the single RC products are the first-order approximations
    assert rows[0]["seconds"] == pytest.approx(2000.0 * 0.1004, rel=0.12)
    assert rows[1]["seconds"] == pytest.approx(
        ps["thermal.pdu_capacitance_j_per_k"] * ps["thermal.pdu_to_ambient_k_per_w"], rel=1e-12
    )
    assert rows[14]["seconds"] == pytest.approx(1 / 12000, rel=1e-12)


def test_rows_follow_the_parameters(rows):
    ps = load_params(overrides=["motor.resistance_ohm=2.0"])
    changed = table2_rows(ps, TAU_POS)
    assert changed[5]["seconds"] == pytest.approx(2 * rows[5]["seconds"])  # mechanical ~ R
    r_c = ps["inverter.conduction_resistance_ohm"]
    assert changed[9]["seconds"] == pytest.approx(rows[9]["seconds"] * (1 + r_c) / (2 + r_c))  # L/(R+Rc)


@pytest.mark.parametrize("tau", [0.0, -1.0, math.nan, math.inf, True])
def test_table2_rejects_a_non_positive_or_non_finite_tau(tau):
    with pytest.raises(InputError, match="tau_position_s"):
        table2_rows(load_params(), tau)


def test_format_table2_lists_every_row_with_deviation(rows):
    text = format_table2(rows)
    assert len(text.splitlines()) == 2 + 16
    assert "| Motor housing thermal time constant | 216 |" in text
