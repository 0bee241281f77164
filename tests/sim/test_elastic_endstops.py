"""Elastic endstops of the real-time step (full level and above) against hand-derived bounds and the
high-fidelity model (issue "Credible physics", 3.2).

The impact: from rest at -4 mm, the rod position command steps to +21.5 mm, beyond the +20.2 mm rod
endstop; the rotor, speed-saturated and braking at the current limit, meets the stop at ~158 rad/s
(0.126 m/s at the rod).  Impact force = the largest force of the rod stop on the rod during the
contact (the hifi ``endstop_force_n``; in the real-time step -k_s d - b_s v at the rotor, with the
stop's k_s, b_s in series with the screw, ``sim.coefficients.drivetrain``).
"""

import math

import numpy as np
import pytest

from ironbird.core import layout as L
from ironbird.core.physics.endstops import integrate_elastic, penetration
from ironbird.errors import InputError
from ironbird.params import load_params
from ironbird.params.checks import _ELASTIC_KEYS, elastic_stop_limit
from ironbird.scenarios.scenario import parse_scenario
from ironbird.sim.coefficients import drivetrain
from ironbird.sim.levels import LEVELS
from ironbird.sim.simulate import simulate

PS = load_params()
LEAD_K = PS["screw.lead_m"] / (2 * math.pi)


def impact(target=0.0215, duration_s=0.25):
    return parse_scenario(
        {
            "scenario": {"name": "impact", "duration_s": duration_s},
            "initial": {"rod_position_m": -0.004},
            "inputs": {
                "mode": {"kind": "constant", "value": "position"},
                "position_cmd_m": {
                    "kind": "table",
                    "interpolation": "linear",
                    "times_s": [0.0, 0.02, 0.021],
                    "values": [-0.004, -0.004, target],
                },
            },
        },
        "test",
    )


def rt_stop_force(res, ps=PS):
    """Force of the rod stop on the rod [N] at each step: -k d(theta_k) - b w_(k+1) in contact
    (the spring at the start of the step, the damper implicit at the new speed)."""
    d = drivetrain(ps, LEVELS["full"])
    th = res["rotor_angle_rad"]
    w = res["rotor_speed_rad_s"]
    w1 = np.append(w[1:], w[-1])
    lk = ps["screw.lead_m"] / (2 * math.pi)
    pen = np.array([penetration(t, ps["endstops.rod_min_m"] / lk, ps["endstops.rod_max_m"] / lk) for t in th])
    return (-d.k_stop_rotor * pen - d.b_stop_rotor * w1 * (pen != 0.0)) / lk, pen


# ---- the integrator and its stability bound ------------------------------------------------------
@pytest.mark.parametrize(
    "zeta, wdt, stable",
    [(0.0, 1.99, True), (0.0, 2.01, False), (1.0, 4.80, True), (1.0, 4.86, False), (20.0, 80.0, True)],
)
def test_semi_implicit_contact_is_stable_below_its_hand_derived_bound(zeta, wdt, stable):
    """x'' = -w^2 x - 2 zeta w x' with the spring explicit and the damper implicit is stable iff
    w dt < 2 zeta + 2 sqrt(1 + zeta^2) (Jury test of the 2x2 step matrix, docs/model.md)."""
    bound = 2 * zeta + 2 * math.sqrt(1 + zeta * zeta)
    assert (wdt < bound) == stable
    dt, w = 1.0, wdt
    den = 1.0 / (1.0 + dt * 2 * zeta * w)
    x, v = 1.0, 0.0
    peak = 0.0
    for _ in range(4000):
        x, v, contact = integrate_elastic(x, v, -w * w * x, dt, 1.0, den)
        assert contact
        peak = max(peak, abs(x))
    assert (peak < 1e3) == stable  # marginal cases stay within 1/sqrt(1 - (w dt/2)^2) ~ 10


def test_penetration_is_signed_and_zero_between_the_stops():
    assert penetration(0.5, -1.0, 1.0) == 0.0
    assert penetration(1.25, -1.0, 1.0) == 0.25
    assert penetration(-1.5, -1.0, 1.0) == -0.5


# ---- the levels -------------------------------------------------------------------------------------
def test_only_full_and_above_use_the_elastic_stops():
    for name, lev in LEVELS.items():
        d = drivetrain(PS, lev)
        paper = name in ("reference", "V2", "V7", "V8", "V9", "lean")
        assert (lev.flags[L.F_ELASTIC] == 0) == paper
        if paper:  # the paper's levels: rigid stops, the rod compliance alone
            assert d.k_stop_rotor == 0.0 and d.k_rod == PS["kinematics.stiffness_n_per_m"]


# ---- impact against the high-fidelity model -------------------------------------------------------------
@pytest.fixture(scope="module")
def impact_runs():
    from ironbird.hifi import simulate_hifi

    return simulate(impact(), PS, level="full"), simulate_hifi(impact(), PS)


def test_impact_force_matches_the_hifi_model_within_5_percent(impact_runs):
    rt, hifi = impact_runs
    f_rt, _ = rt_stop_force(rt)
    f_hifi = hifi["endstop_force_n"]
    assert f_hifi.min() < -5e4  # a real impact on the extended stop (pushes the rod back)
    assert f_rt.min() == pytest.approx(f_hifi.min(), rel=0.05)
    # at the same moment (the contact lasts ~3 ms to its peak): within one contact quarter-period
    t_rt, t_h = rt.time_s[np.argmin(f_rt)], hifi.time_s[np.argmin(f_hifi)]
    assert abs(t_rt - t_h) < 0.5e-3
    assert (rt["status"].astype(int) & L.ST_ROD_STOP).any()


def test_impact_energy_balance_closes_and_the_stop_dissipation_is_its_damper(impact_runs):
    rt, _ = impact_runs
    md = rt.metadata
    assert md["energy_balance_relative_error"] <= 0.005
    # the stops' loss is b v^2: sum of dt b w_(k+1) (w_k + w_(k+1)) / 2 over the contact steps of
    # the rod stop (on the rotor) and of the surface stop (x_s(0.34 rad) = 20.15 mm: the surface
    # meets its stop 54 um before the rod meets its own, in both models)
    d = drivetrain(PS, LEVELS["full"])
    _, pen = rt_stop_force(rt)
    dt = 1.0 / PS["controller.step_rate_hz"]
    w = rt["rotor_speed_rad_s"]
    k = np.flatnonzero(pen[:-1] != 0.0)
    e_rod = float(np.sum(dt * d.b_stop_rotor * w[k + 1] * 0.5 * (w[k] + w[k + 1])))
    beta, ws = rt["surface_angle_rad"], rt["surface_rate_rad_s"]
    lo, hi = PS["endstops.surface_min_rad"], PS["endstops.surface_max_rad"]
    k = np.flatnonzero([penetration(b, lo, hi) != 0.0 for b in beta[:-1]])
    e_surf = float(np.sum(dt * d.b_stop_surface * ws[k + 1] * 0.5 * (ws[k] + ws[k + 1])))
    assert e_rod > 1.0 and e_surf > 0.1
    assert md["energy_j"]["e_endstop"] == pytest.approx(e_rod + e_surf, rel=1e-6)


def test_penetration_is_what_the_stiffness_implies(impact_runs):
    rt, _ = impact_runs
    d = drivetrain(PS, LEVELS["full"])
    _, pen = rt_stop_force(rt)
    # energy bound: k d^2 / 2 <= kinetic energy at the impact + work of the largest motor torque
    # over d + the surface's kinetic energy (it pushes through the rod)
    k_hit = int(np.argmax(pen > 0.0))
    w0, ws0 = rt["rotor_speed_rad_s"][k_hit - 1], rt["surface_rate_rad_s"][k_hit - 1]
    ke = 0.5 * PS["motor.ema_inertia_kg_m2"] * w0**2 + 0.5 * PS["surface.inertia_kg_m2"] * ws0**2
    t_max = 1.5 * PS["motor.pole_pairs"] * PS["motor.flux_linkage_wb"] * PS["controller.current_limit_a"]
    k_t = d.k_stop_rotor
    d_max = (t_max + math.sqrt(t_max**2 + 2 * k_t * ke)) / k_t
    assert 0.5 * d_max < pen.max() <= d_max
    # at rest against the stop (after the rebound, 0.3 s on) the controller pushes at its current
    # limit: the static penetration is the net torque over the stop's stiffness
    rt = simulate(impact(duration_s=0.4), PS, level="full")
    _, pen = rt_stop_force(rt)
    k = -1
    assert rt["i_q_a"][k] == pytest.approx(PS["controller.current_limit_a"], rel=2e-3)
    t_net = rt["motor_torque_nm"][k] - rt["friction_torque_nm"][k] - rt["rod_force_n"][k] * LEAD_K
    assert abs(rt["rotor_speed_rad_s"][k]) < 1e-3
    assert pen[k] == pytest.approx(t_net / k_t, rel=1e-3)


# ---- stiffness bound ---------------------------------------------------------------------------------------
def test_the_schema_rule_rejects_a_stiffness_the_step_cannot_integrate():
    v = {k: PS[k] for k in _ELASTIC_KEYS}
    wdt, k_max = elastic_stop_limit(v)
    assert wdt < 0.2  # the reference set: omega_c dt = 0.14
    assert 1e10 < k_max < 1e12
    with pytest.raises(InputError) as info:
        load_params(overrides=[f"hifi.endstop_stiffness_n_per_m={1.01 * k_max}"])
    e = info.value
    assert e.key == "hifi.endstop_stiffness_n_per_m" and e.unit == "N/m"
    assert "step rate" in str(e) and f"<= {k_max!r}" in str(e)
    load_params(overrides=[f"hifi.endstop_stiffness_n_per_m={0.99 * k_max}"])  # accepted


@pytest.mark.parametrize("which", ["rod", "surface"])
def test_stable_at_the_highest_allowed_stiffness_and_damping(which):
    v = {k: PS[k] for k in _ELASTIC_KEYS}
    _, k_max = elastic_stop_limit(v)
    over = [f"hifi.endstop_stiffness_n_per_m={0.99 * k_max}", "hifi.endstop_damping_n_s_per_m=1e9"]
    if which == "surface":  # rod stops out of the way: the surface meets its own stop first
        over += ["endstops.rod_max_m=0.0207"]
    ps = PS.with_overrides(over)
    res = simulate(impact(), ps, level="full")
    bit = L.ST_ROD_STOP if which == "rod" else L.ST_SURF_STOP
    assert (res["status"].astype(int) & bit).any()
    assert res.metadata["status_counts"]["nonfinite_resets"] == 0
    assert all(np.isfinite(res[s]).all() for s in res.names)
    assert res.metadata["energy_balance_relative_error"] <= 0.005
    # energy bound on the penetration: k d^2 / 2 <= kinetic energy at the first contact + the
    # largest motor torque times the rotor's travel after it
    d = drivetrain(ps, LEVELS["full"])
    bits = res["status"].astype(int) & bit
    k_hit = int(np.argmax(bits != 0))
    th = res["rotor_angle_rad"]
    ke = 0.5 * ps["motor.ema_inertia_kg_m2"] * res["rotor_speed_rad_s"][k_hit] ** 2
    ke += 0.5 * ps["surface.inertia_kg_m2"] * res["surface_rate_rad_s"][k_hit] ** 2
    t_max = 1.5 * ps["motor.pole_pairs"] * ps["motor.flux_linkage_wb"] * ps["controller.current_limit_a"]
    work = ke + t_max * (th[k_hit:].max() - th[k_hit])
    if which == "surface":
        pen = res["surface_angle_rad"].max() - ps["endstops.surface_max_rad"]
        k_c = d.k_stop_surface
    else:
        pen = th.max() - ps["endstops.rod_max_m"] / LEAD_K
        k_c = d.k_stop_rotor
    assert 0.0 < pen <= math.sqrt(2.0 * work / k_c)
