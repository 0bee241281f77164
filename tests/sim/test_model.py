"""The assembled real-time model: hand-derived closed loops, friction, endstops, brake, levels,
energy balance on every built-in scenario, determinism and garbage inputs."""

import math

import numpy as np
import pytest
from scipy import signal

from ironbird.core import layout as L
from ironbird.params import load_params
from ironbird.scenarios import builtin_names
from ironbird.sim.coefficients import lever_arm_fit
from ironbird.sim.design import exact_lever_arm
from ironbird.sim.levels import LEVELS, get_level
from ironbird.sim.model import Model
from ironbird.sim.simulate import simulate

PS = load_params()
DT = 1.0 / PS["controller.step_rate_hz"]


def _run(level, n, params=PS, **inputs_by_step):
    """Run a model for n steps; each kwarg maps an input name to (first_step, value)."""
    m = Model(params, level)
    u = np.tile(m.u, (n, 1))
    for name, (k0, value) in inputs_by_step.items():
        u[k0:, L.INPUT_NAMES.index(name)] = value
    return m, m.run(u)


# ---- current loop ------------------------------------------------------------------------------
def _locked_rotor_reference(n, k0, i_cmd):
    """The discretised P-I current loop around R-L written out by hand (forward Euler)."""
    kp, ki = PS["controller.current_kp_v_per_a"], PS["controller.current_ki_v_per_a_s"]
    r = PS["motor.resistance_ohm"] + PS["inverter.conduction_resistance_ohm"]
    l = PS["motor.q_inductance_h"]
    i, integ, out = 0.0, 0.0, np.zeros(n)
    for k in range(n):
        out[k] = i
        e = (i_cmd if k >= k0 else 0.0) - i
        v = kp * e + integ
        integ += ki * e * DT
        i = i + DT / l * (v - r * i)
    return out


def test_locked_rotor_current_step_matches_the_discretised_pi_rl_loop():
    n, k0 = 240, 6
    _, out = _run(
        "V8", n, mode=(0, L.MODE_CURRENT), rotor_condition=(0, L.ROTOR_BLOCKED), current_cmd_a=(k0, 1.0)
    )
    expected = _locked_rotor_reference(n, k0, 1.0)
    assert np.max(np.abs(out[:, L.Y_IQ] - expected)) < 1e-12
    assert np.all(out[:, L.Y_OMEGA_M] == 0.0)


def test_locked_rotor_current_step_follows_the_continuous_closed_loop():
    kp, ki = PS["controller.current_kp_v_per_a"], PS["controller.current_ki_v_per_a_s"]
    r = PS["motor.resistance_ohm"] + PS["inverter.conduction_resistance_ohm"]
    l = PS["motor.q_inductance_h"]
    n, k0 = 600, 6
    _, out = _run(
        "V8", n, mode=(0, L.MODE_CURRENT), rotor_condition=(0, L.ROTOR_BLOCKED), current_cmd_a=(k0, 1.0)
    )
    t = np.arange(n - k0) * DT
    _, cont = signal.step(([kp, ki], [l, r + kp, ki]), T=t)
    # forward Euler at 12 kHz against the exact continuous response.  The discrete loop leads:
    # after one step it is at Kp*dt/L = 0.167 A where the continuous loop is at 0.153 A, and the
    # lead peaks at about 3.3 % of the step five steps later, then vanishes (same final value).
    err = out[k0:, L.Y_IQ] - cont
    assert err[1] == pytest.approx(kp * DT / l - cont[1], rel=1e-9)
    assert np.max(np.abs(err)) < 0.04
    assert np.mean(np.abs(err)) < 0.003
    r2 = 1 - np.sum(err**2) / np.sum((cont - cont.mean()) ** 2)
    assert r2 > 0.995
    assert out[-1, L.Y_IQ] == pytest.approx(1.0, abs=2e-3)


def test_full_level_current_loop_adds_only_quantisation_to_the_ideal_loop():
    # with the PDU's dead time off (tests/sim/test_limits.py has the loop with it)
    n, k0 = 240, 6
    _, full = _run(
        "full",
        n,
        params=PS.with_overrides(["inverter.dead_time_s=0"]),
        mode=(0, L.MODE_CURRENT),
        rotor_condition=(0, L.ROTOR_BLOCKED),
        current_cmd_a=(k0, 1.0),
    )
    lsb = 2 * PS["sensors.current_range_a"] / 2 ** PS["sensors.current_bits"]
    expected = _locked_rotor_reference(n, k0, 1.0)
    assert np.max(np.abs(full[:, L.Y_IQ] - expected)) < 2 * lsb
    assert np.max(np.abs(full[:, L.Y_ID])) < 2 * lsb  # i_d regulated to zero


# ---- friction ------------------------------------------------------------------------------------
def test_rotor_stays_stuck_while_motor_torque_is_below_the_static_limit():
    kt = 1.5 * PS["motor.pole_pairs"] * PS["motor.flux_linkage_wb"]
    t_static = PS["screw.stiction_ratio"] * PS["screw.no_load_driving_torque_nm"]
    i_below = 0.8 * t_static / kt
    m, out = _run("V8", 1200, mode=(0, L.MODE_CURRENT), current_cmd_a=(0, i_below))
    assert np.all(out[:, L.Y_OMEGA_M] == 0.0)
    assert m.state["theta_m"] == 0.0
    assert m.status_counts()["stick_steps"] == 1200
    m, out = _run("V8", 1200, mode=(0, L.MODE_CURRENT), current_cmd_a=(0, 2.0 * t_static / kt))
    assert out[-1, L.Y_OMEGA_M] > 1.0  # breaks away and accelerates


def test_sliding_friction_follows_table_3_in_the_assembled_model():
    # steady slow motion against a surface load: the friction output equals the opposing formula
    _, out = _run("V8", 6000, mode=(0, L.MODE_SPEED), speed_cmd_rad_s=(0, 20.0), hinge_moment_nm=(0, 100.0))
    k = -1
    t_ds = out[k, L.Y_F] * PS["screw.lead_m"] / (2 * math.pi)
    assert out[k, L.Y_OMEGA_M] > 19.0 and t_ds > 0
    expected = (1 / PS["screw.direct_efficiency"] - 1) * t_ds + PS["screw.no_load_driving_torque_nm"]
    assert out[k, L.Y_TF] == pytest.approx(expected, rel=1e-12)
    assert out[k, L.Y_FMODE] == 1


# ---- endstops and brake -----------------------------------------------------------------------------
def test_rod_endstop_holds_the_rod_at_its_limit_and_absorbs_the_impact():
    m, out = _run("V8", 4000, mode=(0, L.MODE_SPEED), speed_cmd_rad_s=(0, 150.0))
    x_max = PS["endstops.rod_max_m"]
    x = out[:, L.Y_XR]
    assert x.max() <= x_max + 1e-15
    hit = int(np.argmax(x >= x_max))
    assert hit > 0 and out[hit, L.Y_OMEGA_M] == 0.0  # speed integrator hard reset on impact
    assert out[hit - 1, L.Y_OMEGA_M] > 100.0
    # the surface swings on the compliance and may pull the rod off the stop; it never passes it
    # and the speed loop, still demanding +150 rad/s, holds it there at rest
    assert np.all(x[-600:] == x_max) and np.all(out[-600:, L.Y_OMEGA_M] == 0.0)
    assert np.all(out[-600:, L.Y_STATUS].astype(int) & L.ST_ROD_STOP)
    assert m.energy_breakdown()["e_endstop"] > 0.5 * PS["motor.ema_inertia_kg_m2"] * 100.0**2


def test_engaged_brake_holds_against_the_surface_load():
    m, out = _run("V8", 6000, brake_release=(0, 0.0), hinge_moment_nm=(600, 160.0))
    assert np.all(out[:, L.Y_OMEGA_M] == 0.0)
    assert m.state["theta_m"] == 0.0
    assert abs(out[-1, L.Y_IQ]) < 1e-6  # drive inhibited while braked
    t_ds = out[-1, L.Y_F] * PS["screw.lead_m"] / (2 * math.pi)
    assert 1.0 < abs(t_ds) < PS["brake.holding_torque_nm"]


def test_brake_slips_when_the_load_exceeds_its_holding_torque():
    ps = PS.with_overrides(["brake.holding_torque_nm=0.5"])
    m = Model(ps, "V8")
    u = np.tile(m.u, (6000, 1))
    u[:, L.IN_BRAKE_RELEASE] = 0.0
    u[600:, L.IN_HINGE_MOMENT] = 160.0
    m.run(u)
    assert m.state["theta_m"] < -1.0  # back-driven by the hinge moment
    assert m.energy_breakdown()["e_brake"] > 0.0


def test_brake_and_endstops_do_not_exist_below_v8():
    m, out = _run("V7", 1200, brake_release=(0, 0.0), mode=(0, L.MODE_SPEED), speed_cmd_rad_s=(0, 50.0))
    assert out[-1, L.Y_OMEGA_M] > 40.0
    assert m.status_counts()["brake_engaged_steps"] == 0


# ---- kinematics ---------------------------------------------------------------------------------------
def test_polynomial_lever_arm_max_relative_error_over_the_stroke():
    fit = lever_arm_fit(PS)
    assert fit.max_relative_error <= 0.002  # paper section 4.1: 0.2 %
    beta = np.linspace(fit.beta_min_rad, fit.beta_max_rad, 2001)
    exact = exact_lever_arm(
        beta,
        PS["kinematics.hinge_to_airframe_m"],
        PS["kinematics.hinge_to_rod_end_m"],
        PS["kinematics.neutral_angle_rad"],
    )
    approx = np.polyval(fit.coefficients[::-1], beta)
    assert np.max(np.abs(approx / exact - 1.0)) <= 0.002
    assert 1.2 < fit.lever_arm_ratio < 1.4  # paper: about 1:1.3


# ---- sampling ----------------------------------------------------------------------------------------------
def test_loops_run_at_their_sample_rates_from_v9():
    _, out = _run("full", 1200, position_cmd_m=(7, 0.001))
    spd = out[:, L.Y_SPD_REF]
    changes = np.flatnonzero(np.diff(spd) != 0.0) + 1
    assert len(changes) > 10 and np.all(changes % 8 == 0)  # speed loop every 8 steps
    iq_cmd = out[:, L.Y_IQ_CMD]
    assert np.all((np.flatnonzero(np.diff(iq_cmd) != 0.0) + 1) % 8 == 0)
    pos_cmd = out[:, L.Y_POS_CMD]
    assert np.flatnonzero(np.diff(pos_cmd))[0] + 1 == 60  # FCC setpoint sampled at 200 Hz
    lsb = PS["sensors.lvdt_range_m"] / 2 ** PS["sensors.lvdt_bits"]
    meas = out[:, L.Y_XR_MEAS] / lsb
    assert np.allclose(meas, np.round(meas), atol=1e-9)  # LVDT quantised


def test_unsampled_levels_update_every_step():
    _, out = _run("V8", 600, position_cmd_m=(7, 0.001))
    assert np.count_nonzero(np.diff(out[:, L.Y_IQ_CMD])) > 500


# ---- energy ------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("level", list(LEVELS))
@pytest.mark.parametrize("scenario", builtin_names())
def test_energy_balance_closes_on_every_builtin_scenario(scenario, level):
    res = simulate(scenario, PS, level=level)
    md = res.metadata
    assert md["energy_balance_relative_error"] <= 0.005
    # every loss is a dissipation: the constraint resets (stick, endstops, brake) only remove energy
    for name, value in md["energy_j"].items():
        if name not in ("e_dc", "e_load", "stored_start", "stored_end"):
            assert value >= -1e-9 * max(1.0, abs(md["energy_j"]["e_dc"])), name


def test_energy_balance_detects_a_missing_loss():
    res = simulate("position_loop", PS, level="full")
    e = res.metadata["energy_j"]
    losses = sum(v for k, v in e.items() if k not in ("e_dc", "e_load", "stored_start", "stored_end"))
    dc_throughput = np.sum(np.abs(res["dc_power_w"])) * DT
    without_copper = (
        e["e_dc"] - (losses - e["e_copper"]) - (e["stored_end"] - e["stored_start"]) - e["e_load"]
    )
    assert abs(without_copper) / dc_throughput > 0.1


# ---- determinism and robustness ----------------------------------------------------------------------------
def test_two_runs_are_bit_identical_even_with_sensor_noise():
    ps = PS.with_overrides(["sensors.noise_enabled=true"])
    a = simulate("tet_sequence", ps, level="full")
    b = simulate("tet_sequence", ps, level="full")
    for name in a.names:
        assert np.array_equal(a[name], b[name]), name
    quiet = simulate("tet_sequence", PS, level="full")
    assert not np.array_equal(a["rod_position_measured_m"], quiet["rod_position_measured_m"])


@pytest.mark.parametrize("level", ["reference", "full"])
def test_garbage_inputs_never_produce_nan_states(level):
    rng = np.random.default_rng(11)
    m = Model(PS, level)
    n = 24000
    u = np.tile(m.u, (n, 1))
    u[:, L.IN_POSITION_CMD] = 0.005 * np.sin(np.arange(n) * DT * 10)
    garbage = np.array([np.nan, np.inf, -np.inf, 1e30, -1e30, 1e300])
    rows = rng.integers(0, n, 3000)
    cols = rng.integers(0, L.N_INPUTS, 3000)
    u[rows, cols] = rng.choice(garbage, 3000)
    out = m.run(u)
    assert np.all(np.isfinite(m.x)) and np.all(np.isfinite(out))
    counts = m.status_counts()
    assert counts["nonfinite_inputs"] > 0 and counts["clamped_inputs"] > 0
    assert counts["nonfinite_inputs"] + counts["clamped_inputs"] == pytest.approx(3000, rel=0.05)
    assert np.all(out[rows, L.Y_STATUS].astype(int) & L.ST_INPUT)


def test_nan_input_holds_the_last_valid_value():
    m = Model(PS, "full")
    m.inputs["position_cmd_m"] = 0.002
    m.step_n(120)
    m.inputs["position_cmd_m"] = float("nan")
    m.step_n(1200)
    assert m.state["pos_sp"] == 0.002
    assert m.status_counts()["nonfinite_inputs"] == 1200


def test_step_n_and_run_agree_bit_for_bit():
    a = Model(PS, "full")
    b = Model(PS, "full")
    a.inputs["position_cmd_m"] = 0.003
    a.step_n(2400)
    u = np.tile(b.u, (2400, 1))
    u[:, L.IN_POSITION_CMD] = 0.003
    b.run(u)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.ks, b.ks)


# ---- levels ------------------------------------------------------------------------------------------------
def test_levels_by_name_and_paper_version():
    assert get_level("V1") is LEVELS["reference"]
    assert get_level("V11") is LEVELS["lean"] and get_level("V14") is LEVELS["full"]
    for lev in LEVELS.values():
        assert set(lev.states) <= set(L.STATE_NAMES)
    assert len(LEVELS["reference"].states) == 8 and len(LEVELS["V2"].states) == 7
    assert len(LEVELS["full"].states) >= 23
    counts = [len(LEVELS[n].states) for n in ("V2", "V7", "V8", "V9", "lean", "full")]
    assert counts == sorted(counts)


def test_unknown_level_is_rejected_with_a_suggestion():
    from ironbird.errors import InputError

    with pytest.raises(InputError, match="did you mean 'full'"):
        get_level("ful")


def test_imposed_rotor_speed_is_held_exactly():
    res = simulate("current_loop", PS, level="full")
    w = res["rotor_speed_rad_s"]
    t = res.time_s
    assert np.all(w[t < 0.005 - 1e-9] == 0.0)
    assert np.allclose(w[t > 0.005 + 1e-9], 104.72)
