"""The model stays bounded over the whole allowed input range (issue "Credible physics", 1).

A rotor speed imposed anywhere in its allowed range (+-5000 rad/s: w_e dt up to 1.25 at 12 kHz,
past forward Euler's stability) must give bounded currents and a closed energy balance of the
electrical port at every level (the whole-model balance is not the measure here: the imposed rotor
drives the rod far through the linkage, and the mechanical energy flows dwarf the electrical ones).
Bound (hand-derived): with the dq voltage magnitude below V_dc and the speed held, the dq
currents follow a damped rotation towards i_ss, |i_ss| <= (V_dc + psi |w_e|) / |Z|,
|Z| = sqrt(R_tot^2 + (w_e L)^2) in dq (|Z| = R_tot for the DC-equivalent motor of the levels below
lean, which has no rotating reactance); from rest the transient at most doubles it.
"""

import math

import numpy as np
import pytest

from ironbird.core import layout as L
from ironbird.core.physics.kinematics import lever_arm_exact, linkage_poly, rod_length
from ironbird.params import load_params
from ironbird.scenarios.scenario import parse_scenario
from ironbird.sim.levels import LEVELS
from ironbird.sim.model import Model
from ironbird.sim.simulate import simulate

PS = load_params()
SPEEDS = (-5000.0, -3000.0, -1500.0, 0.0, 800.0, 1500.0, 2000.0, 3000.0, 4000.0, 5000.0)


def imposed_speed(speed_rad_s: float, mode: str = "position", duration_s: float = 0.05):
    return parse_scenario(
        {
            "scenario": {"name": f"imposed_{speed_rad_s:g}", "duration_s": duration_s},
            "inputs": {
                "mode": {"kind": "constant", "value": mode},
                "current_cmd_a": {"kind": "constant", "value": 10.0},
                "rotor_condition": {"kind": "constant", "value": "imposed"},
                "imposed_speed_rad_s": {"kind": "constant", "value": speed_rad_s},
            },
        },
        "test",
    )


def current_bound(speed_rad_s: float, dq: bool) -> float:
    w_e = PS["motor.pole_pairs"] * abs(speed_rad_s)
    r = PS["motor.resistance_ohm"] + PS["inverter.conduction_resistance_ohm"]
    l_min = min(PS["motor.d_inductance_h"], PS["motor.q_inductance_h"])
    z = math.hypot(r, w_e * l_min) if dq else r
    return 2.0 * (PS["supply.voltage_v"] + PS["motor.flux_linkage_wb"] * w_e) / z


def dq_level(level: str) -> bool:
    return LEVELS[level].flags[L.F_DQ] != 0


def electrical_port(level: str, speed: float, mode: str):
    """Run the imposed-speed scenario on a Model; returns (outputs, relative closing error of the
    electrical port: E_dc = copper + conduction + iron + fault losses + delta E_mag + W_shaft)."""
    sc = imposed_speed(speed, mode)
    m = Model(PS, level)
    inputs = sc.inputs(m.step_rate_hz)
    for name, value in m.level.fault_inputs:
        inputs[:, L.INPUT_NAMES.index(name)] = value
    l_d, l_q = PS["motor.d_inductance_h"], PS["motor.q_inductance_h"]

    def e_mag():  # dq field energy, and the zero-sequence circuit's (L_0 = L_q) with an EMTTS node
        return 0.75 * (l_d * m.x[L.S_ID] ** 2 + l_q * m.x[L.S_IQ] ** 2) + 1.5 * l_q * m.x[L.S_I0Z] ** 2

    e0 = e_mag()
    out = m.run(inputs)
    e = m.energy_breakdown()
    dt = 1.0 / m.step_rate_hz
    # the speed is imposed from the first step on: the shaft turns at `speed` throughout; the
    # torque output includes the (conservative) cogging torque, whose work over the run is bounded
    # by its potential swing 2 T_c / N_c
    w_shaft = float(np.sum(out[:, L.Y_TM]) * speed * dt)
    cog = 2.0 * m.coefficients[L.C_TCOG] / m.coefficients[L.C_NCOG] if dq_level(level) else 0.0
    residual = e["e_dc"] - (
        e["e_copper"] + e["e_conduction"] + e["e_iron"] + e["e_fault"] + (e_mag() - e0) + w_shaft
    )
    throughput = float(np.sum(np.abs(out[:, L.Y_PDC])) * dt) + 1e-9
    return out, (abs(residual) - cog) / throughput


@pytest.mark.parametrize("level", list(LEVELS))
def test_imposed_speed_over_the_whole_range_stays_bounded_and_conserves_energy(level):
    dq = dq_level(level)
    for speed in SPEEDS:
        for mode in ("position", "current"):
            out, balance = electrical_port(level, speed, mode)
            assert np.all(np.isfinite(out)), f"{level} {speed} {mode}: non-finite outputs"
            i_max = float(np.max(np.hypot(out[:, L.Y_ID], out[:, L.Y_IQ])))
            assert i_max <= current_bound(speed, dq), (level, speed, mode, i_max)
            assert balance <= 1e-3, (level, speed, mode, balance)


def test_trapezoidal_currents_reach_the_analytic_steady_state():
    """Voltage-saturated at 5000 rad/s (back-EMF 2300 V >> V_dc), the rotor imposed: the currents
    settle where A i + b = 0 for the voltage the inverter applies; at w_e L >> R the q current
    tends to -psi/L_d ... check the steady state against the dq equations solved by hand."""
    res = simulate(imposed_speed(5000.0, "current", 0.1), PS, level="lean")
    n = len(res.time_s) // 10
    i_d, i_q = res["i_d_a"][-n:], res["i_q_a"][-n:]
    v_d, v_q = res["v_d_v"][-n:], res["v_q_v"][-n:]
    w_e = PS["motor.pole_pairs"] * 5000.0
    r = PS["motor.resistance_ohm"] + PS["inverter.conduction_resistance_ohm"]
    l_d, l_q, psi = (PS["motor.d_inductance_h"], PS["motor.q_inductance_h"], PS["motor.flux_linkage_wb"])
    # steady state of L di/dt = v - R i + coupling (the held-voltage fixed point of the step)
    a = np.array([[-r, w_e * l_q], [-w_e * l_d, -r]])
    want = np.linalg.solve(a, -np.array([np.mean(v_d), np.mean(v_q) - w_e * psi]))
    np.testing.assert_allclose([np.mean(i_d), np.mean(i_q)], want, rtol=0.02, atol=0.2)


def test_lane_kernel_integrates_the_fast_rotor_bit_identically():
    """core.soa selects the trapezoidal step per lane exactly where core.step branches to it."""
    from ironbird.sim.batch import RECORDABLE, Instance, simulate_batch

    insts = []
    for speed in (300.0, 1500.0, -4000.0, 5000.0):  # forward Euler, then trapezoidal lanes
        f = imposed_speed(speed, "current").inputs_at(np.arange(25) / 500.0)
        insts.append(Instance(PS, "full", f))
    a = simulate_batch(insts, RECORDABLE, 1000.0, kernel="single")
    b = simulate_batch(insts, RECORDABLE, 1000.0, kernel="batch")
    for ra, rb in zip(a, b):
        assert ra.status_counts == rb.status_counts
        for s in RECORDABLE:
            assert ra.signals[s].tobytes() == rb.signals[s].tobytes(), s
    assert np.max(np.hypot(a[3].signals["i_d_a"], a[3].signals["i_q_a"])) > 40.0  # ran hard


# ---- the last line of defence: a non-finite state resets the actuator, NaN never leaves -----------
def test_a_non_finite_state_resets_to_the_safe_state_counts_and_flags_it():
    m = Model(PS, "full", rod_position_m=0.005)
    m.inputs["position_cmd_m"] = 0.005
    m.step_n(1200)
    theta, beta = m.state["theta_m"], m.state["beta_s"]
    m.x[L.S_IQ] = np.nan  # a state corrupted (a divergence, a bad patch)
    inputs = np.tile(m.u, (240, 1))
    out = m.run(inputs)
    assert np.all(np.isfinite(out)) and np.all(np.isfinite(m.x))
    assert m.status_counts()["nonfinite_resets"] == 1
    assert int(out[0, L.Y_STATUS]) & L.ST_RESET and not int(out[1, L.Y_STATUS]) & L.ST_RESET
    # positions kept (they were finite), the drive restarted from rest and holds the command
    assert abs(m.state["theta_m"] - theta) < 0.05 and abs(m.state["beta_s"] - beta) < 1e-3
    assert abs(m.outputs["rod_position_m"] - 0.005) < 2e-4


def test_a_persistent_non_finite_source_is_reset_every_step_and_never_leaves_the_model():
    m = Model(PS, "lean")
    m.coefficients[L.C_KT] = np.inf  # a broken coefficient: every step diverges
    out = m.run(np.tile(m.u, (100, 1)))
    assert np.all(np.isfinite(out))
    assert m.status_counts()["nonfinite_resets"] == 100
    assert np.all(out[:, L.Y_STATUS].astype(int) & L.ST_RESET)


def test_lane_kernel_guard_is_bit_identical_to_the_step():
    from ironbird.sim.batch import RECORDABLE, Instance, Prepared, _run_single, _signal_indices
    from ironbird.sim.lanes import run_soa

    f = imposed_speed(0.0, "position").inputs_at(np.arange(20) / 500.0)
    groups = []
    for _ in range(2):
        group = [Prepared(Instance(PS, "full", f)) for _ in range(3)]
        group[1].model.x[L.S_OMEGA_S] = np.inf
        group[2].model.x[L.S_TW] = np.nan
        groups.append(group)
    sig, flt = _signal_indices(RECORDABLE)
    sos = np.zeros((0, 5))
    a = _run_single(groups[0], sig, flt, sos, 20 * 24, 24, 1)
    b = run_soa(groups[1], sig, flt, sos, 20 * 24, 24, 1)
    assert a[0].tobytes() == b[0].tobytes() and np.all(np.isfinite(a[0]))
    for pa, pb in zip(*groups):
        assert pa.model.x.tobytes() == pb.model.x.tobytes()
        assert pa.model.ks.tobytes() == pb.model.ks.tobytes()
    assert [p.model.status_counts()["nonfinite_resets"] for p in groups[0]] == [0, 1, 1]
    assert groups[0][2].model.state["t_winding"] >= PS["thermal.ambient_temperature_k"] - 1e-9


# ---- the linkage's working range ---------------------------------------------------------------------
@pytest.mark.parametrize("level", ["reference", "V2", "V7", "V8", "full"])
def test_leaving_the_linkage_range_is_flagged_and_the_lever_arm_keeps_its_sign(level):
    """A large aiding hinge moment on a level without endstops drives the surface far past its
    working range: the status bit and the counter say so; the lever arm never changes sign before
    the toggle point (the exact linkage, beyond +-1 rad here) and stays finite."""
    sc = parse_scenario(
        {
            "scenario": {"name": "overload", "duration_s": 0.3},
            "inputs": {
                "mode": {"kind": "constant", "value": "current"},
                "current_cmd_a": {"kind": "constant", "value": 0.0},
                "hinge_moment_nm": {"kind": "constant", "value": 2500.0},
            },
        },
        "test",
    )
    res = simulate(sc, PS, level=level)
    beta, la = res["surface_angle_rad"], res["lever_arm_m"]
    hi = PS["kinematics.max_surface_angle_rad"]
    lo = PS["kinematics.min_surface_angle_rad"]
    outside = (beta > hi) | (beta < lo)
    flagged = (res["status"].astype(int) & L.ST_LINKAGE) != 0
    counts = res.metadata["status_counts"]["linkage_range_steps"]
    if LEVELS[level].flags[L.F_STOPS]:
        assert not outside.any() and counts == 0  # the surface stops hold it inside
    else:
        assert outside.any()
        np.testing.assert_array_equal(flagged, outside)
        assert counts == int(outside.sum())
        below_toggle = np.abs(beta) < 1.0
        assert np.all(la[below_toggle] > 0.0)
        if LEVELS[level].flags[L.F_POLY]:  # beyond the cubic's range: held at the edge value
            c = Model(PS, level).coefficients
            edge = np.where(beta[outside] > hi, hi, lo)
            held = c[L.C_P1] + edge * (c[L.C_P2] + edge * (c[L.C_P3] + edge * c[L.C_P4]))
            np.testing.assert_allclose(la[outside], held, rtol=1e-12)
    assert np.all(np.isfinite(la))


def test_the_real_time_linkage_is_continuous_at_the_edges_of_the_cubic_and_signed_past_the_toggle():
    es, rs, b0 = (
        PS["kinematics.hinge_to_airframe_m"],
        PS["kinematics.hinge_to_rod_end_m"],
        PS["kinematics.neutral_angle_rad"],
    )
    m = Model(PS, "V2")
    c = m.coefficients
    p = [c[L.C_P1], c[L.C_P2], c[L.C_P3], c[L.C_P4]]
    lo, hi = c[L.C_BETA_LO], c[L.C_BETA_HI]
    for edge, side in ((lo, -1.0), (hi, 1.0)):
        la_in, xs_in = linkage_poly(edge, *p, lo, hi)
        la_out, xs_out = linkage_poly(edge + side * 1e-9, *p, lo, hi)
        assert abs(xs_out - xs_in) < 1.01e-9 * abs(la_in) + 1e-15  # continuous x_s
        assert la_out == la_in  # held at the edge
    # dx_s/dbeta = l_a everywhere, by central differences; the sign never changes
    for beta in (-1.5, -0.6, -0.2, 0.2, 0.6, 1.5, 2.5):
        h = 1e-6
        d = (linkage_poly(beta + h, *p, lo, hi)[1] - linkage_poly(beta - h, *p, lo, hi)[1]) / (2 * h)
        la = linkage_poly(beta, *p, lo, hi)[0]
        assert abs(d - la) < 1e-7 and la > 0.0
    # the exact linkage (reference level) past the toggle point (beta + beta0 > pi): the rod
    # shortens as the surface turns on, the lever arm dL/dbeta is negative
    toggle = math.pi - b0
    assert lever_arm_exact(toggle + 0.1, es, rs, b0) < 0.0 < lever_arm_exact(toggle - 0.1, es, rs, b0)
    h = 1e-6
    b = toggle + 0.1
    assert (
        abs(
            (rod_length(b + h, es, rs, b0) - rod_length(b - h, es, rs, b0)) / (2 * h)
            - lever_arm_exact(b, es, rs, b0)
        )
        < 1e-8
    )
