"""Thermal feedback (core.physics.thermal): R(T_w), psi(T_m) with the rotor node, the screw
lubricant nu(T_s) -- hand calculations, the off case bit for bit, the energy balance."""

import math

import numpy as np
import pytest

from ironbird.analysis.thermal_drift import FEEDBACK_ON
from ironbird.core import layout as L
from ironbird.core.physics.friction import dynamic_friction
from ironbird.core.physics.thermal import thermal_derivatives, viscosity_step
from ironbird.params import load_params
from ironbird.sim.model import Model
from ironbird.sim.simulate import simulate

T_REF = 293.15
ON = load_params(overrides=list(FEEDBACK_ON))


def _blocked_current_step(ps, **state):
    """One full-level step of a blocked rotor in current mode from the given states."""
    m = Model(ps, level="full")
    m.inputs["mode"] = 2.0
    m.inputs["rotor_condition"] = 1.0
    m.inputs["current_cmd_a"] = 10.0
    for k, v in state.items():
        m.x[getattr(L, k)] = v
    i0 = m.x[L.S_IQ]
    m.step_n(1)
    return m, i0


def test_copper_resistance_at_the_winding_temperature_is_the_hand_calculation():
    # R(100 degC) = 1.0 ohm * (1 + 3.93e-3 * 80 K) = 1.3144 ohm, read back from the copper loss the
    # step books: e_cu = dt * R * 1.5 * i_q0 * (i_q0 + i_q1) / 2 (forward Euler at standstill, i_d0 = 0)
    for ps, r_want in ((ON, 1.0 * (1.0 + 3.93e-3 * 80.0)), (load_params(), 1.0)):
        m, i0 = _blocked_current_step(ps, S_TW=373.15, S_IQ=10.0)
        dt = m.coefficients[L.C_DT]
        r = m.x[L.S_E_CU] / (dt * 1.5 * i0 * 0.5 * (i0 + m.x[L.S_IQ]))
        assert r == pytest.approx(r_want, rel=1e-12)


def test_flux_linkage_at_the_magnet_temperature_is_the_hand_calculation():
    # psi(120 degC) = 0.154 Wb * (1 - 1.2e-3 * 100 K) = 0.13552 Wb, times (1 - 0.1) magnet
    # degradation; the torque output of the step is 1.5 p psi (i_q0 + i_q1) / 2, the torque of the
    # step's mean current (L_d = L_q, no cogging, blocked rotor)
    ps = ON.with_overrides(["motor.cogging_torque_nm=0"])
    m = Model(ps, level="full")
    m.inputs["mode"] = 2.0
    m.inputs["rotor_condition"] = 1.0
    m.inputs["current_cmd_a"] = 10.0
    m.inputs["magnet_degradation"] = 0.1
    m.x[L.S_TM] = 393.15
    m.x[L.S_IQ] = 10.0
    m.step_n(1)
    psi = m.y[L.Y_TM] / (1.5 * 3 * 0.5 * (10.0 + m.x[L.S_IQ]))
    assert psi == pytest.approx(0.154 * 0.9 * (1.0 - 1.2e-3 * 100.0), rel=1e-12)


def test_lubricant_drag_at_the_screw_temperature_is_table3_with_scaled_no_load_torques():
    # hot start (ambient 60 degC): nu = exp(-0.034 * 40) = 0.2567; moving under the surface's
    # load, the friction of the step is Table 3 with T_NLD nu and T_NDB nu
    ps = ON.with_overrides(["thermal.ambient_temperature_k=333.15"])
    m = Model(ps, level="full")
    nu = m.x[L.S_VISC]
    assert nu == pytest.approx(math.exp(-0.034 * 40.0), rel=1e-15)
    m.inputs["mode"] = 1.0
    m.inputs["speed_cmd_rad_s"] = 60.0
    m.step_n(2400)
    w, t_f, f_rod = m.y[L.Y_OMEGA_M], m.y[L.Y_TF], m.y[L.Y_F]
    assert w > 30.0 and m.y[L.Y_FMODE] != 0
    c = m.coefficients
    t_ds = f_rod * c[L.C_LEADK]
    nu = m.x[L.S_VISC]  # the ratio the next step uses; this step used the previous one
    want, _ = dynamic_friction(1.0, t_ds, c[L.C_ETAD], c[L.C_ETAI], c[L.C_TNLD] * nu, c[L.C_TNDB] * nu)
    cold, _ = dynamic_friction(1.0, t_ds, c[L.C_ETAD], c[L.C_ETAI], c[L.C_TNLD], c[L.C_TNDB])
    assert t_f == pytest.approx(want, rel=1e-6)
    assert cold - t_f > 0.05  # the drag fell from 0.1 N*m to 0.026 N*m


def test_viscosity_ratio_integrated_along_the_temperature_is_the_exponential_law():
    b = 0.034
    rng = np.random.default_rng(7)
    t = T_REF + np.concatenate(([0.0], np.cumsum(rng.uniform(-4e-4, 1.2e-3, 100_000))))  # +40 K
    nu = 1.0
    for d in np.diff(t):
        nu = viscosity_step(nu, b, d)
    assert nu == pytest.approx(math.exp(-b * (t[-1] - T_REF)), rel=1e-8)
    assert viscosity_step(0.7, 0.0, 12.5) == 0.7


def _steady(p_cu, p_fe, p_cond, p_s, g, dt=0.5, n=60_000):
    t = [293.15] * 5
    for _ in range(n):
        d = thermal_derivatives(*t, p_cu, p_fe, p_cond, p_s, 293.15, *g)
        t = [ti + dt * di for ti, di in zip(t, d)]
    return t


def test_steady_state_of_the_five_node_network_is_the_hand_calculation():
    ps = ON
    g_wh = 1.0 / ps["thermal.winding_to_housing_k_per_w"]
    g_ha = 1.0 / ps["thermal.housing_to_ambient_k_per_w"]
    g_pa = 1.0 / ps["thermal.pdu_to_ambient_k_per_w"]
    g_mw = ps["thermal.magnet_to_winding_conductance_w_per_k"]
    g_mh = ps["thermal.magnet_to_housing_conductance_w_per_k"]
    s_r = ps["thermal.rotor_loss_share"]
    g_sa = 1.0 / ps["thermal.screw_to_ambient_k_per_w"]
    g = (
        1.0 / ps["thermal.winding_capacitance_j_per_k"],
        g_wh,
        1.0 / ps["thermal.housing_capacitance_j_per_k"],
        g_ha,
        1.0 / ps["thermal.pdu_capacitance_j_per_k"],
        g_pa,
        1.0 / ps["thermal.magnet_capacitance_j_per_k"],
        g_mw,
        g_mh,
        s_r,
        1.0 / ps["thermal.screw_capacitance_j_per_k"],
        g_sa,
    )
    p_cu, p_fe, p_cond, p_s = 100.0, 20.0, 10.0, 8.0
    tw, th, tp, tm, ts = _steady(p_cu, p_fe, p_cond, p_s, g)
    # by hand: all heat leaves through the housing; the rotor sits between winding and housing,
    # a = T_w - T_h = (P_cu + s P_fe g_mw / G) / (g_wh + g_mw g_mh / G), G = g_mw + g_mh,
    # b = T_m - T_h = (s P_fe + a g_mw) / G
    th_want = 293.15 + (p_cu + p_fe) / g_ha
    gg = g_mw + g_mh
    a = (p_cu + s_r * p_fe * g_mw / gg) / (g_wh + g_mw * g_mh / gg)
    b = (s_r * p_fe + a * g_mw) / gg
    assert th == pytest.approx(th_want, abs=1e-6)
    assert tw == pytest.approx(th_want + a, abs=1e-6)
    assert tm == pytest.approx(th_want + b, abs=1e-6)
    assert tp == pytest.approx(293.15 + p_cond / g_pa, abs=1e-6)
    assert ts == pytest.approx(293.15 + p_s / g_sa, abs=1e-6)
    assert th < tw < tm  # 4 W of rotor loss: the magnets run hotter than the winding here
    # a disconnected rotor node: the paper's three-node network, bit for bit, and T_m at ambient
    off = g[:7] + (0.0, 0.0, 0.0) + g[10:]
    x = (330.0, 310.0, 305.0, 320.0, 300.0)
    dtw, dth, _dtp, dtm, _ = thermal_derivatives(*x, p_cu, p_fe, p_cond, p_s, 293.15, *off)
    q_wh = (x[0] - x[1]) * g_wh
    assert dtw == (p_cu - q_wh) * g[0]
    assert dth == (q_wh + p_fe - (x[1] - 293.15) * g_ha) * g[2]
    assert dtm == 0.0


def test_coefficients_at_zero_reproduce_the_isothermal_model_bit_for_bit():
    # every other thermal-feedback parameter changed (T_ref far from ambient, capacitances, the
    # screw path): with the coefficients and the rotor couplings at 0 nothing but the two new
    # temperatures may differ from the reference run
    ps = load_params(
        overrides=[
            "thermal.reference_temperature_k=350",
            "thermal.magnet_capacitance_j_per_k=10",
            "thermal.screw_capacitance_j_per_k=20",
            "thermal.screw_to_ambient_k_per_w=9",
        ]
    )
    a = simulate("position_loop", level="full")
    b = simulate("position_loop", params=ps, level="full")
    for name in a.names:
        if name != "screw_temperature_k":
            assert np.asarray(a[name]).tobytes() == np.asarray(b[name]).tobytes(), name
    assert np.all(np.asarray(a["magnet_temperature_k"]) == 293.15)


def test_energy_balance_closes_with_the_feedback_on_and_hot():
    ps = ON.with_overrides(["thermal.ambient_temperature_k=363.15"])
    res = simulate("flight_profile", params=ps, level="full")
    assert res.metadata["energy_balance_relative_error"] <= 0.005
    cold = simulate("flight_profile", params=ON, level="full")
    # hot: R +27.5 %, psi -8.4 %: more current for the same hinge moment, more copper loss
    e_hot, e_cold = res.metadata["energy_j"], cold.metadata["energy_j"]
    assert e_hot["e_copper"] > 1.3 * e_cold["e_copper"]


CAMPAIGN = """
[campaign]
name = "thermal_ambient"
seed = 3
output_dir = "out"
scenarios = ["position_loop"]
duration_s = 0.3
runs_per_case = 1
batch_size = 4

[record]
signals = ["i_q_a", "v_q_v", "winding_temperature_k", "magnet_temperature_k", "screw_temperature_k"]
rate_hz = 500.0

[faults]
types = ["healthy"]

[dispersion]
"thermal.ambient_temperature_k" = [253.15, 293.15, 353.15]
{feedback}
"""


def test_a_campaign_disperses_the_ambient_temperature_through_the_feedback(tmp_path):
    from ironbird.campaign import load, load_spec, run_campaign

    lines = "\n".join(f'"{o.split("=")[0]}" = {o.split("=")[1]}' for o in FEEDBACK_ON)
    path = tmp_path / "spec.toml"
    path.write_text(CAMPAIGN.format(feedback=lines))
    run_campaign(load_spec(path, output_dir=tmp_path / "out"), workers=0, progress=False)
    records, runs = load(tmp_path / "out")
    assert list(runs["status"]) == ["done"] * 3
    by_t = {}
    for rid, t_amb in zip(runs["run_id"], runs["param.thermal.ambient_temperature_k"]):
        r = records[records["run_id"] == rid]
        # every node starts at the run's ambient temperature and barely moves in 0.3 s (the
        # first records are the anti-alias filter's start)
        assert r["magnet_temperature_k"].iloc[-1] == pytest.approx(t_amb, abs=0.05)
        assert r["screw_temperature_k"].iloc[-1] == pytest.approx(t_amb, abs=0.05)
        # the step's back-EMF and resistance at that temperature: v_q at the end of the move
        by_t[t_amb] = float(np.mean(np.abs(r["v_q_v"].to_numpy()[20:80])))
    cold, ref, hot = (by_t[k] for k in sorted(by_t))
    # R(T), psi(T) and nu(T) of each run act: the mean |v_q| of the move differs by 8-10 %
    assert abs(hot - ref) > 0.01 * ref and abs(cold - ref) > 0.01 * ref


def test_rotor_losses_without_a_path_out_are_rejected_with_the_keys():
    from ironbird.errors import InputError

    with pytest.raises(InputError) as e:
        load_params(overrides=["thermal.rotor_loss_share=0.2"])
    text = str(e.value)
    assert "thermal.rotor_loss_share" in text and "magnet_to_winding_conductance_w_per_k" in text
    assert "no path out" in text
