"""The model stays bounded over the whole allowed input range (issue "Credible physics", 1).

A rotor speed imposed anywhere in its allowed range (+-5000 rad/s: w_e dt up to 1.25 at 12 kHz,
past forward Euler's stability) must give bounded currents and a closed energy balance of the
electrical port at every level (the whole-model balance is not the measure here: the imposed rotor
drives the rod far through the linkage, and the mechanical energy flows dwarf the electrical ones).  Bound (hand-derived): with the dq voltage magnitude below V_dc and the speed held, the dq
currents follow a damped rotation towards i_ss, |i_ss| <= (V_dc + psi |w_e|) / |Z|,
|Z| = sqrt(R_tot^2 + (w_e L)^2) in dq (|Z| = R_tot for the DC-equivalent motor of the levels below
lean, which has no rotating reactance); from rest the transient at most doubles it.
"""

import math

import numpy as np
import pytest

from ironbird.core import layout as L
from ironbird.params import load_params
from ironbird.scenarios.scenario import parse_scenario
from ironbird.sim.levels import LEVELS
from ironbird.sim.model import Model
from ironbird.sim.simulate import simulate

PS = load_params()
SPEEDS = (-5000.0, -3000.0, -1500.0, 0.0, 800.0, 1500.0, 2000.0, 3000.0, 4000.0, 5000.0)


def imposed_speed(speed_rad_s: float, mode: str = "position", duration_s: float = 0.05):
    return parse_scenario({
        "scenario": {"name": f"imposed_{speed_rad_s:g}", "duration_s": duration_s},
        "inputs": {"mode": {"kind": "constant", "value": mode},
                   "current_cmd_a": {"kind": "constant", "value": 10.0},
                   "rotor_condition": {"kind": "constant", "value": "imposed"},
                   "imposed_speed_rad_s": {"kind": "constant", "value": speed_rad_s}}},
        "test")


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

    def e_mag():
        return 0.75 * (l_d * m.x[L.S_ID] ** 2 + l_q * m.x[L.S_IQ] ** 2)

    e0 = e_mag()
    out = m.run(inputs)
    e = m.energy_breakdown()
    dt = 1.0 / m.step_rate_hz
    # the speed is imposed from the first step on: the shaft turns at `speed` throughout; the
    # torque output includes the (conservative) cogging torque, whose work over the run is bounded
    # by its potential swing 2 T_c / N_c
    w_shaft = float(np.sum(out[:, L.Y_TM]) * speed * dt)
    cog = 2.0 * m.coefficients[L.C_TCOG] / m.coefficients[L.C_NCOG] if dq_level(level) else 0.0
    residual = e["e_dc"] - (e["e_copper"] + e["e_conduction"] + e["e_iron"] + e["e_fault"]
                            + (e_mag() - e0) + w_shaft)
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
    l_d, l_q, psi = (PS["motor.d_inductance_h"], PS["motor.q_inductance_h"],
                     PS["motor.flux_linkage_wb"])
    # steady state of L di/dt = v - R i + coupling (the held-voltage fixed point of the step)
    a = np.array([[-r, w_e * l_q], [-w_e * l_d, -r]])
    want = np.linalg.solve(a, -np.array([np.mean(v_d), np.mean(v_q) - w_e * psi]))
    np.testing.assert_allclose([np.mean(i_d), np.mean(i_q)], want, rtol=0.02, atol=0.2)


def test_lane_kernel_integrates_the_fast_rotor_bit_identically():
    """core.soa selects the trapezoidal step per lane exactly where core.step branches to it."""
    from ironbird.sim.batch import RECORDABLE, Instance, simulate_batch

    insts = []
    for speed in (300.0, 1500.0, -4000.0, 5000.0):   # forward Euler, then trapezoidal lanes
        f = imposed_speed(speed, "current").inputs_at(np.arange(25) / 500.0)
        insts.append(Instance(PS, "full", f))
    a = simulate_batch(insts, RECORDABLE, 1000.0, kernel="single")
    b = simulate_batch(insts, RECORDABLE, 1000.0, kernel="batch")
    for ra, rb in zip(a, b):
        assert ra.status_counts == rb.status_counts
        for s in RECORDABLE:
            assert ra.signals[s].tobytes() == rb.signals[s].tobytes(), s
    assert np.max(np.hypot(a[3].signals["i_d_a"], a[3].signals["i_q_a"])) > 40.0   # ran hard
