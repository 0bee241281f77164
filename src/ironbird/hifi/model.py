"""High-fidelity model: parameters -> coefficients -> piecewise-continuous run -> Results.

``simulate_hifi(scenario, params=None) -> Results`` runs any scenario the real-time model runs,
unchanged, and records on the real-time model's time grid (one sample per current-loop period,
t_k = k / step_rate) under the real-time output names and units (``core.layout.OUTPUTS``), plus
hifi-only signals (``hifi.layout.EXTRA_OUTPUTS``).  Sample k holds the continuous states at t_k
and the controller outputs computed at t_k (the real-time convention).

The scenario inputs enter through the same zero-order hold as in the real-time model (one value
per current-loop period), the fault inputs of ``core.catalog`` included: every failure mode of
the real-time model is modelled here in continuous-time form (``ironbird.hifi.faults``).
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterable
from typing import TYPE_CHECKING, TextIO

import numpy as np
from scipy.optimize import brentq

from ironbird._version import __version__
from ironbird.core import layout as L
from ironbird.core.jit import python_error_kernel
from ironbird.core.physics.kinematics import rod_length
from ironbird.hifi import layout as H
from ironbird.hifi import rhs as R
from ironbird.hifi.controller import INPUT_KEYS, eacu_sample
from ironbird.hifi.faults import eccentric_phase_scales
from ironbird.hifi.kinematics import lever_arm_rate
from ironbird.hifi.solver import FreshSolveIvp, ZohRadau

if TYPE_CHECKING:
    from ironbird.params.paramset import ParameterSet
    from ironbird.results import Results
    from ironbird.scenarios.scenario import Scenario

N_DIGITAL_STATES = len(H.CS_NAMES) + 3  # EACU states + the three held phase voltages


def state_names() -> list[str]:
    """Every state of the model: continuous (integrated) then digital (held between samples)."""
    return (
        list(H.Y_NAMES) + [f"eacu.{n}" for n in H.CS_NAMES] + ["eacu.v_a_cmd", "eacu.v_b_cmd", "eacu.v_c_cmd"]
    )


def build_hifi_coefficients(
    ps, phase_resistance_factors=(1.0, 1.0, 1.0), phase_inductance_factors=(1.0, 1.0, 1.0)
) -> np.ndarray:
    """Pack the [hifi] group and the derived hifi quantities (layout.H_COEFFS)."""
    g = ps.__getitem__
    lead_k = g("screw.lead_m") / (2.0 * math.pi)
    je = g("motor.ema_inertia_kg_m2")
    share = g("hifi.rotor_inertia_share")
    jr, jn = share * je, (1.0 - share) * je
    k_th = g("hifi.screw_stiffness_n_per_m") * lead_k**2
    c_th = 2.0 * g("hifi.screw_damping_ratio") * math.sqrt(k_th * jr * jn / (jr + jn))
    # kc > kt: a rule of every parameter set (ironbird.params.checks)
    kt, kc = g("kinematics.stiffness_n_per_m"), g("hifi.backlash_contact_stiffness_n_per_m")
    k_s = 1.0 / (1.0 / kt - 1.0 / kc)
    # the real-time damper acts across the whole compliance; here it is across the structure:
    # scale it so that the modal damping of the series pair stays that of k_t, b_t
    b_s = max(g("kinematics.damping_n_s_per_m") * (k_s / kt) ** 2, 1.0)
    es, rs, b0 = (
        g("kinematics.hinge_to_airframe_m"),
        g("kinematics.hinge_to_rod_end_m"),
        g("kinematics.neutral_angle_rad"),
    )
    from ironbird.core.physics.kinematics import lever_arm_exact

    la0 = lever_arm_exact(0.0, es, rs, b0)
    wc = g("hifi.contact_smoothing_m")
    v_err = g("supply.voltage_v") * g("inverter.dead_time_s") * g("inverter.pwm_frequency_hz") + g(
        "inverter.device_drop_v"
    )
    v = {
        # the same per-phase error as the real-time PDU (sim.coefficients: v_err, dev_share)
        "v_dead": v_err,
        "i_dead": g("inverter.sign_smoothing_current_a"),
        "dev_share": g("inverter.device_drop_v") / v_err if v_err > 0.0 else 0.0,
        "j_r": jr,
        "j_n": jn,
        "inv_jr": 1.0 / jr,
        "inv_jn": 1.0 / jn,
        "k_th": k_th,
        "c_th": c_th,
        "k_struct": k_s,
        "b_struct": b_s,
        "k_contact": kc,
        "k_stop": g("hifi.endstop_stiffness_n_per_m"),
        "b_stop": g("hifi.endstop_damping_n_s_per_m"),
        "w_contact": wc,
        "k_stop_s": g("hifi.endstop_stiffness_n_per_m") * la0**2,
        "b_stop_s": g("hifi.endstop_damping_n_s_per_m") * la0**2,
        "w_contact_s": wc / la0,
        "la0": la0,
        "w_fric": g("hifi.friction_velocity_window_rad_s"),
        "w_strib": g("hifi.stribeck_velocity_rad_s"),
        "w_brake": g("hifi.brake_velocity_window_rad_s"),
        "inv_tau_brake": 1.0 / g("hifi.brake_time_constant_s"),
        "w_lvdt": 2 * math.pi * g("hifi.lvdt_bandwidth_hz"),
        "wn_res": 2 * math.pi * g("sensors.resolver_bandwidth_hz"),
        "z_res": g("sensors.resolver_damping_ratio"),
        "w_cur": 2 * math.pi * g("hifi.current_sensor_bandwidth_hz"),
        "w_of": 2 * math.pi * g("sensors.phase_output_filter_cutoff_hz"),
        "x_s0": rod_length(0.0, es, rs, b0),
        "r_fa": phase_resistance_factors[0],
        "r_fb": phase_resistance_factors[1],
        "r_fc": phase_resistance_factors[2],
        "l_fa": phase_inductance_factors[0],
        "l_fb": phase_inductance_factors[1],
        "l_fc": phase_inductance_factors[2],
        "w_ld": 2 * math.pi * g("loading_actuator.natural_frequency_hz"),
        "z_ld": g("loading_actuator.damping_ratio"),
        "piv_w": g("surface.pivot_velocity_window_rad_s"),
        "half_gap": 0.5 * g("kinematics.rod_end_backlash_m"),
        "ecc_gain": g("faults.eccentricity_harmonic_gain"),
        "tts_r_f": g("faults.tts_short_resistance_ohm"),
        "tts_k_ref": g("faults.tts_reference_growth_per_s"),
        "tts_ea_ev": g("faults.tts_activation_energy_ev"),
        "tts_t_ref": g("faults.tts_reference_temperature_k"),
        "tts_w_init": g("faults.tts_initial_fraction"),
        "tts_w_max": g("faults.tts_max_fraction"),
        "bk_rate": g("faults.backlash_wear_rate_m_per_j"),
        "bk_max": g("faults.backlash_max_m"),
        "bk_init": g("kinematics.rod_end_backlash_m"),
    }
    h = np.zeros(H.N_H)
    for i, name in enumerate(H.H_COEFFS):
        h[i] = v[name]
    return h


def surface_angle_for(ps, x_r: float) -> float:
    """Surface angle at which the exact linkage puts the rod-end at x_r."""
    es, rs, b0 = (
        ps["kinematics.hinge_to_airframe_m"],
        ps["kinematics.hinge_to_rod_end_m"],
        ps["kinematics.neutral_angle_rad"],
    )
    lo, hi = ps["kinematics.min_surface_angle_rad"], ps["kinematics.max_surface_angle_rad"]
    x0 = rod_length(0.0, es, rs, b0)
    f = lambda b: rod_length(b, es, rs, b0) - x0 - x_r  # noqa: E731
    if f(lo) * f(hi) > 0:
        raise ValueError(f"initial rod position {x_r!r} m is outside the linkage range")
    return brentq(f, lo, hi, xtol=1e-15)


def initial_state(ps, c, x_r0: float, brake_engaged: bool) -> np.ndarray:
    """At rest at rod position x_r0, surface in equilibrium through the exact linkage."""
    y = np.zeros(H.N_Y)
    y[H.Y_THN] = x_r0 / c[L.C_LEADK]
    y[H.Y_BETA] = surface_angle_for(ps, x_r0)
    y[H.Y_XL] = x_r0
    for s in (H.Y_TW, H.Y_THH, H.Y_TP, H.Y_TMAG, H.Y_TSCR):
        y[s] = ps["thermal.ambient_temperature_k"]
    y[H.Y_BRK] = 1.0 if brake_engaged else 0.0
    y[H.Y_BKL] = ps["kinematics.rod_end_backlash_m"]
    return y


@python_error_kernel
def _record(y, c, h, q, cs, status, n_steps, out, extra):
    dy = np.empty(y.size)
    aux = np.empty(R.N_A)
    R.evaluate(y, c, h, q, dy, aux)
    p = c[L.C_P]
    th = y[H.Y_THN] + y[H.Y_PHI]
    the = p * th
    ia, ib, ic = y[H.Y_IA], y[H.Y_IB], y[H.Y_IC]
    alpha = (2.0 * ia - ib - ic) / 3.0
    beta = (ib - ic) * 0.5773502691896258
    co = math.cos(the)
    si = math.sin(the)
    i_d = alpha * co + beta * si
    i_q = -alpha * si + beta * co
    va, vb, vc = aux[R.A_VA], aux[R.A_VB], aux[R.A_VC]
    alpha = (2.0 * va - vb - vc) / 3.0
    beta = (vb - vc) * 0.5773502691896258
    out[L.Y_XR] = aux[R.A_XR]
    out[L.Y_XR_MEAS] = cs[H.CS_X_MEAS]
    out[L.Y_POS_CMD] = cs[H.CS_POS_SP]
    out[L.Y_BETA] = y[H.Y_BETA]
    out[L.Y_OMEGA_S] = y[H.Y_WS]
    out[L.Y_OMEGA_M] = y[H.Y_W]
    out[L.Y_OMEGA_MEAS] = cs[H.CS_W_MEAS]
    out[L.Y_THETA] = th
    out[L.Y_SPD_REF] = cs[H.CS_SPD_REF]
    out[L.Y_IQ_CMD] = cs[H.CS_IQ_CMD]
    out[L.Y_ID] = i_d
    out[L.Y_IQ] = i_q
    out[L.Y_VD] = alpha * co + beta * si
    out[L.Y_VQ] = -alpha * si + beta * co
    out[L.Y_IA] = y[H.Y_IFA]
    out[L.Y_IB] = y[H.Y_IFB]
    out[L.Y_IC] = y[H.Y_IFC]
    out[L.Y_VA] = va
    out[L.Y_VB] = vb
    out[L.Y_VC] = vc
    out[L.Y_TM] = aux[R.A_TEM]
    out[L.Y_TF] = aux[R.A_TF]
    out[L.Y_F] = aux[R.A_FROD]
    out[L.Y_MLOAD] = aux[R.A_MAPP]
    out[L.Y_LA] = aux[R.A_LA]
    out[L.Y_IDC] = aux[R.A_PDC] * c[L.C_INV_VDC]
    out[L.Y_PDC] = aux[R.A_PDC]
    out[L.Y_TW] = y[H.Y_TW]
    out[L.Y_TH] = y[H.Y_THH]
    out[L.Y_TP] = y[H.Y_TP]
    out[L.Y_FMODE] = aux[R.A_FMODE]
    st = status
    if aux[R.A_FMODE] == 0.0:
        st |= L.ST_STICK
    if aux[R.A_CSTOP] != 0.0:
        st |= L.ST_ROD_STOP
    if aux[R.A_CSURF] != 0.0:
        st |= L.ST_SURF_STOP
    out[L.Y_STATUS] = st
    out[L.Y_EDC] = y[H.Y_EDC]
    e_loss = 0.0
    for s in H.LOSS_STATES:
        e_loss += y[s]
    out[L.Y_ELOSS] = e_loss
    out[L.Y_ESTORED] = R.stored_energy(y, c, h)
    out[L.Y_ELOAD] = y[H.Y_ELOAD]
    extra[H.X_IA] = ia
    extra[H.X_IB] = ib
    extra[H.X_IC] = ic
    extra[H.X_ISUM] = ia + ib + ic
    extra[H.X_VN] = aux[R.A_VN]
    extra[H.X_DVA] = aux[R.A_DVA]
    extra[H.X_WN] = y[H.Y_WN]
    extra[H.X_TWIST] = y[H.Y_PHI]
    extra[H.X_XP] = aux[R.A_XR] - y[H.Y_DS]
    extra[H.X_DLA] = lever_arm_rate(y[H.Y_BETA], y[H.Y_WS], c[L.C_ES], c[L.C_RS], c[L.C_BETA0])
    extra[H.X_FSTOP] = aux[R.A_FSTOP]
    extra[H.X_TBRAKE] = aux[R.A_TBRAKE]
    extra[H.X_BRK] = y[H.Y_BRK]
    extra[H.X_RA] = aux[R.A_RA]
    extra[H.X_XL] = y[H.Y_XL]
    extra[H.X_THR] = th - y[H.Y_EPS]
    extra[H.X_WR] = y[H.Y_WR]
    extra[H.X_NSTEPS] = n_steps
    extra[H.X_ISH] = y[H.Y_ISH]
    extra[H.X_IFLT] = ia - y[H.Y_ISH] if y[H.Y_TTS] > 0.0 else 0.0
    extra[H.X_DEFL] = aux[R.A_XR] - aux[R.A_XS]
    out[L.Y_I0] = (ia + ib + ic) / 3.0
    out[L.Y_TTS] = y[H.Y_TTS]
    out[L.Y_BACKLASH] = y[H.Y_BKL]
    out[L.Y_TMAG] = y[H.Y_TMAG]
    out[L.Y_TSCR] = y[H.Y_TSCR]


def _fault_onset(integ, y, q, c, h):
    """EMTTS onset / removal at a sample instant: the short appears with W = W_init and the
    shorted section carrying the terminal current (no current step in the inductances); the
    magnetic energy the split winding no longer stores (no mutual coupling between the sections)
    is booked as fault dissipation, so the energy balance still closes."""
    on = q[H.Q_TTS] >= 0.5
    w_f = y[H.Y_TTS]
    if on == (w_f > 0.0):
        return y
    before = float(R.stored_energy(y, c, h))
    y = y.copy()
    if on:
        y[H.Y_TTS] = h[H.H_TTS_WINIT]
        y[H.Y_ISH] = y[H.Y_IA]
    else:
        y[H.Y_TTS] = 0.0
        y[H.Y_ISH] = 0.0
    y[H.Y_EFAULT] += before - float(R.stored_energy(y, c, h))
    integ.set_state(y)
    return y


def _params(params, overrides=()):
    from ironbird.params import load_params

    if params is None or isinstance(params, (str, bytes)) or hasattr(params, "__fspath__"):
        return load_params(params, overrides)
    return params.with_overrides(list(overrides)) if overrides else params


def simulate_hifi(
    scenario: str | os.PathLike[str] | Scenario,
    params: str | os.PathLike[str] | ParameterSet | None = None,
    *,
    overrides: Iterable[str] = (),
    rtol: float | None = None,
    atol: float | None = None,
    method: str = "zoh-Radau",
    duration_s: float | None = None,
    phase_resistance_factors: tuple[float, float, float] = (1.0, 1.0, 1.0),
    phase_inductance_factors: tuple[float, float, float] = (1.0, 1.0, 1.0),
    ideal_sensors: bool = False,
    progress: TextIO | None = None,
) -> Results:
    """Run a scenario (name, path or Scenario) on the high-fidelity model; returns Results.

    rtol/atol default to hifi.rtol/hifi.atol (atol relative to each state's nominal scale);
    ``duration_s`` truncates the scenario; ``method`` "zoh-Radau" (default) or a solve_ivp
    method name restarted every period (comparison only); phase factors scale R and L of each
    phase (1 = healthy); ``progress`` a stream for a progress line every ~5 % of the run.
    """
    from ironbird.results import Results
    from ironbird.scenarios import Scenario, load_scenario
    from ironbird.sim.coefficients import build_coefficients
    from ironbird.sim.levels import get_level

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    ps = _params(params, overrides)
    scenario.check_params(ps)  # InputError before any allocation (as the real-time model)
    c = build_coefficients(ps, get_level("full"))
    h = build_hifi_coefficients(ps, phase_resistance_factors, phase_inductance_factors)
    rate = 1.0 / c[L.C_DT]
    dt = c[L.C_DT]
    inputs = scenario.inputs(rate)
    if duration_s is not None:
        inputs = inputs[: max(1, int(round(duration_s * rate)))]
    n = inputs.shape[0]
    ii = np.array([L.INPUT_NAMES.index(k) for k in INPUT_KEYS], dtype=np.int64)
    x_r0 = float(scenario.initial.get("rod_position_m", 0.0))
    y0 = initial_state(ps, c, x_r0, inputs[0, ii[4]] < 0.5)
    cs = np.zeros(H.N_CS)
    cs[H.CS_POS_SP] = x_r0
    ks = np.zeros(H.N_KS, dtype=np.int64)
    ks[H.KS_PRBS] = int(ps["sensors.noise_seed"])
    q = np.zeros(H.N_Q)
    rtol = ps["hifi.rtol"] if rtol is None else rtol
    atol = (ps["hifi.atol"] if atol is None else atol) * np.asarray(H.Y_SCALES)
    if method == "zoh-Radau":
        integ = ZohRadau(y0, c, h, q, rtol, atol)
    else:
        integ = FreshSolveIvp(y0, c, h, q, rtol, atol, method)
    out = np.full((n, L.N_OUTPUTS), np.nan)
    extra = np.zeros((n, H.N_X))
    stored0 = float(R.stored_energy(y0, c, h))
    j_r = h[H.H_JR]
    every = max(1, n // 20)
    t_start = time.perf_counter()
    n_steps = 0
    for k in range(n):
        u = inputs[k]
        y = integ.y
        q[H.Q_MSP] = u[ii[5]]
        q[H.Q_TLOAD] = u[ii[6]]
        q[H.Q_BRAKE] = 1.0 if u[ii[4]] < 0.5 else 0.0
        rotor = int(u[ii[7]] + 0.5)
        q[H.Q_ROTOR] = float(rotor)
        q[H.Q_WIMP] = u[ii[8]]
        q[H.Q_MAGDEG] = u[ii[9]]
        q[H.Q_EFFLOSS] = u[ii[10]]
        q[H.Q_ECC] = u[ii[11]]
        q[H.Q_TTS] = u[ii[12]]
        q[H.Q_SWITCH] = u[ii[13]]
        q[H.Q_BKF] = u[ii[14]]
        q[H.Q_SA], q[H.Q_SB], q[H.Q_SC] = eccentric_phase_scales(q[H.Q_ECC], h[H.H_ECCK])
        y = _fault_onset(integ, y, q, c, h)
        if rotor != L.ROTOR_FREE:
            w_imp = 0.0 if rotor == L.ROTOR_BLOCKED else u[ii[8]]
            if y[H.Y_W] != w_imp:
                y = y.copy()
                y[H.Y_ELOAD] -= 0.5 * j_r * (w_imp * w_imp - y[H.Y_W] ** 2)
                y[H.Y_W] = w_imp
                integ.set_state(y)
        status = eacu_sample(y, u, ii, c, cs, ks, q, ideal_sensors)
        _record(y, c, h, q, cs, status, n_steps, out[k], extra[k])
        n_steps = integ.advance((k + 1) * dt)
        if progress is not None and (k + 1) % every == 0:
            el = time.perf_counter() - t_start
            print(
                f"  hifi {scenario.name}: {100 * (k + 1) / n:3.0f} % ({(k + 1) * dt:.3f} s "
                f"simulated, {el:.1f} s wall)",
                file=progress,
                flush=True,
            )
    wall = time.perf_counter() - t_start
    y1 = integ.y
    stored1 = float(R.stored_energy(y1, c, h))
    losses = float(sum(y1[s] for s in H.LOSS_STATES))
    e_dc, e_load = float(y1[H.Y_EDC]), float(y1[H.Y_ELOAD])
    throughput = float(np.sum(np.abs(out[:, L.Y_PDC])) * dt)
    residual = e_dc - (losses + stored1 - stored0 + e_load)
    balance = abs(residual) / max(throughput, 1e-12)

    signals, units = {}, {}
    for i, (name, unit) in enumerate(zip(L.OUTPUT_NAMES, L.OUTPUT_UNITS)):
        if not np.all(np.isnan(out[:, i])):  # outputs the hifi model does not produce
            signals[name] = out[:, i]
            units[name] = unit
    for i, (name, unit, _) in enumerate(H.EXTRA_OUTPUTS):
        signals[name] = extra[:, i]
        units[name] = unit
    for i, (name, unit) in enumerate(zip(L.INPUT_NAMES, L.INPUT_UNITS)):
        signals["input_" + name] = inputs[:, i]
        units["input_" + name] = unit
    breakdown = {
        name: float(y1[H.Y_ENERGY_FIRST + i]) for i, name in enumerate(H.Y_NAMES[H.Y_ENERGY_FIRST :])
    }
    metadata = {
        "scenario": scenario.to_dict(),
        "scenario_name": scenario.name,
        "key_signals": list(scenario.key_signals),
        "level": "hifi",
        "version": "hifi",
        "model": "ironbird.hifi",
        "ideal_sensors": bool(ideal_sensors),
        "states": len(state_names()),
        "state_names": state_names(),
        "continuous_states": H.N_Y,
        "step_rate_hz": rate,
        "steps": n,
        "solver": {
            "method": method,
            "rtol": rtol,
            "atol": float(ps["hifi.atol"] if atol is None else atol[0] / H.Y_SCALES[0]),
            "accepted_steps": int(integ.steps),
            "nfev": int(getattr(getattr(integ, "solver", None), "nfev", 0)),
            "njev": int(getattr(getattr(integ, "solver", None), "njev", 0)),
            "nlu": int(getattr(getattr(integ, "solver", None), "nlu", 0)),
        },
        "parameters": ps.to_nested(),
        "parameter_source": str(ps.source),
        "parameter_overrides": list(ps.overrides),
        "status_counts": {
            "steps": n,
            "voltage_saturated_steps": int(ks[H.KS_VSAT]),
            "current_saturated_samples": int(ks[H.KS_ISAT]),
        },
        "energy_j": {**breakdown, "stored_start": stored0, "stored_end": stored1},
        "energy_balance_relative_error": balance,
        "wall_s": wall,
        "ironbird_version": __version__,
    }
    return Results(np.arange(n) * dt, signals, units, metadata)
