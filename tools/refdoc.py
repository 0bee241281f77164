"""Generator of ``docs/reference-actuator.md``: every reference parameter, its value, unit and reason.

Numbers quoted in the reasons are computed from the parameter set with the formulas stated, and
the figures that describe a behaviour come from running the code that shows it (:func:`simulated`:
the position step of ``ironbird dynamics``, the current-loop test with and without the back-EMF
feedforward, the high-fidelity model at two tolerances), so the document follows the reference
values and the models.  Regenerate after changing ``src/ironbird/params/sets/reference.toml`` or
the model (``tests/tools/test_refdoc.py`` fails while the committed document differs)::

    python tools/refdoc.py docs/reference-actuator.md

A new schema key needs a reason in :func:`render` (it raises KeyError otherwise).
"""

from __future__ import annotations

import math
import sys

import numpy as np
from scipy.optimize import brentq

from ironbird.analysis.dynamics import dynamics_report
from ironbird.core.physics.faults import tts_growth_rate
from ironbird.hifi import simulate_hifi
from ironbird.params import ParameterSet, load_params
from ironbird.params.checks import elastic_stop_limit, lever_arm, rod_position
from ironbird.params.dynamics import TABLE2, format_table2
from ironbird.params.schema import format_number
from ironbird.sim.simulate import simulate

SPEED_STEP_S = 0.005  # current_loop: the rotor speed is imposed from 5 ms
HIFI_TOLERANCE_S = 0.04  # speed_loop span of the high-fidelity tolerance comparison


def design_tau(ps: ParameterSet) -> float:
    """tau_pos [s] of the design: one integration step is the Table 2 ratio of the current-loop
    sampling period (3.65e-3) of the position closed-loop time constant."""
    ratio = next(r for effect, r, _, _ in TABLE2 if effect.startswith("Sampling period of the current"))
    return 1.0 / (ps["controller.step_rate_hz"] * ratio)


def simulated(ps: ParameterSet) -> dict:
    """The figures of the document that come from running the models on ``ps``.

    ``dynamics``: ``ironbird dynamics`` (position step, 63 % time, and Table 2 against it);
    ``iq_min_on/off``, ``iq_end_on/off`` [A]: i_q of the current-loop test from the speed step on
    (minimum, and at the end of the test, ``iq_end_after_s`` after the step) with and without
    ``controller.back_emf_feedforward``;
    ``hifi_dw``, ``hifi_di``: largest rotor-speed [rad/s] and i_q [A] differences of the
    high-fidelity model on ``speed_loop`` between rtol 1e-5 and rtol 1e-7 (atol 1e-8).
    """
    out = {"dynamics": dynamics_report(ps)}
    for ff in ("on", "off"):
        res = simulate(
            "current_loop",
            ps.with_overrides([f"controller.back_emf_feedforward={'true' if ff == 'on' else 'false'}"]),
        )
        iq = res["i_q_a"][res.time_s >= SPEED_STEP_S]
        out[f"iq_min_{ff}"], out[f"iq_end_{ff}"] = float(iq.min()), float(iq[-1])
    out["iq_end_after_s"] = float(res.time_s[-1] - SPEED_STEP_S)
    a = simulate_hifi("speed_loop", ps, duration_s=HIFI_TOLERANCE_S, rtol=1e-5)
    b = simulate_hifi("speed_loop", ps, duration_s=HIFI_TOLERANCE_S, rtol=1e-7, atol=1e-8)
    out["hifi_dw"] = float(np.max(np.abs(a["rotor_speed_rad_s"] - b["rotor_speed_rad_s"])))
    out["hifi_di"] = float(np.max(np.abs(a["i_q_a"] - b["i_q_a"])))
    return out


def doubling_interval_k(ps: ParameterSet, t_k: float) -> float:
    """Temperature rise [K] above ``t_k`` that doubles the turn-to-turn-short growth rate of the
    step's Arrhenius law (``core.physics.faults.tts_growth_rate``)."""
    args = (
        ps["faults.tts_reference_growth_per_s"],
        ps["faults.tts_activation_energy_ev"],
        ps["faults.tts_reference_temperature_k"],
    )
    base = tts_growth_rate(t_k, *args)
    return brentq(lambda dt: tts_growth_rate(t_k + dt, *args) - 2.0 * base, 1e-3, 200.0)


def render(ps: ParameterSet | None = None, sims: dict | None = None) -> str:
    """Markdown text of the reference-actuator document for ``ps`` (default: the reference set);
    ``sims`` is :func:`simulated` of ``ps`` (computed when not given)."""
    ps = load_params() if ps is None else ps
    sims = simulated(ps) if sims is None else sims
    g = ps.__getitem__
    TAU = design_tau(ps)
    tau_sim = sims["dynamics"]["tau_position_s"]
    p, R, L, psi, J = (
        g("motor.pole_pairs"),
        g("motor.resistance_ohm"),
        g("motor.q_inductance_h"),
        g("motor.flux_linkage_wb"),
        g("motor.ema_inertia_kg_m2"),
    )
    wmax, imax, vdc = g("motor.max_speed_rad_s"), g("motor.max_current_a"), g("supply.voltage_v")
    kt = 1.5 * p * psi

    def rpm(w):
        return w * 60 / (2 * math.pi)

    w2000 = 2000 * 2 * math.pi / 60
    emf1000 = p * psi * 1000 * 2 * math.pi / 60
    vph = vdc / math.sqrt(3)
    emf_max = p * psi * wmax
    emf2, ri2, lwi2 = p * psi * w2000, R * imax, L * p * w2000 * imax
    v2 = math.hypot(emf2 + ri2, lwi2)
    v2c = math.hypot(emf2 + (R + g("inverter.conduction_resistance_ohm")) * imax, lwi2)
    fs = g("controller.step_rate_hz")
    es, rs, b0 = (
        g("kinematics.hinge_to_airframe_m"),
        g("kinematics.hinge_to_rod_end_m"),
        g("kinematics.neutral_angle_rad"),
    )
    blo, bhi = g("kinematics.min_surface_angle_rad"), g("kinematics.max_surface_angle_rad")
    n = 20001
    arms = [lever_arm(es, rs, b0, blo + (bhi - blo) * i / (n - 1)) for i in range(n)]
    amin, amax, a0 = min(arms), max(arms), lever_arm(es, rs, b0, 0.0)
    xlo, xhi = rod_position(es, rs, b0, blo), rod_position(es, rs, b0, bhi)
    xslo, xshi = (
        rod_position(es, rs, b0, g("endstops.surface_min_rad")),
        rod_position(es, rs, b0, g("endstops.surface_max_rad")),
    )
    lead = g("screw.lead_m")
    f160 = 160 / 0.055
    t160 = f160 * lead / (2 * math.pi)
    t160min = 160 / amin * lead / (2 * math.pi)
    js = g("surface.inertia_kg_m2")
    ms = js / a0**2
    me = J * (2 * math.pi / lead) ** 2
    meff = ms * me / (ms + me)
    k, b = g("kinematics.stiffness_n_per_m"), g("kinematics.damping_n_s_per_m")
    fmode = math.sqrt(k / meff) / (2 * math.pi)
    f_lo = math.sqrt(k * (1 / (js / lever_arm(es, rs, b0, blo) ** 2) + 1 / me)) / (2 * math.pi)
    f_hi = math.sqrt(k * (1 / (js / amax**2) + 1 / me)) / (2 * math.pi)
    zeta = b / (2 * math.sqrt(k * meff))
    acc = kt * imax / J
    dw = acc / fs
    tw = g("thermal.winding_capacitance_j_per_k") * g("thermal.winding_to_housing_k_per_w")
    tp = g("thermal.pdu_capacitance_j_per_k") * g("thermal.pdu_to_ambient_k_per_w")
    th = g("thermal.housing_capacitance_j_per_k") * g("thermal.housing_to_ambient_k_per_w")
    lvdt_lsb = g("sensors.lvdt_range_m") / 2 ** g("sensors.lvdt_bits")
    res_lsb = 2 * math.pi / 2 ** g("sensors.resolver_bits")
    cur_lsb = 2 * g("sensors.current_range_a") / 2 ** g("sensors.current_bits")
    rod_speed = g("controller.speed_limit_rad_s") * lead / (2 * math.pi)
    cog = 2 * math.pi / (g("motor.cogging_periods_per_rev") * wmax)
    pwm_counts = 1 / (g("inverter.pwm_frequency_hz") * g("inverter.pwm_timer_resolution_s"))
    dv = g("supply.voltage_v") * g("inverter.dead_time_s") * g("inverter.pwm_frequency_hz")
    ripple = g("supply.voltage_v") / (4 * g("motor.q_inductance_h") * g("inverter.pwm_frequency_hz"))
    kp_c, ki_c = g("controller.current_kp_v_per_a"), g("controller.current_ki_v_per_a_s")
    kp_s, ki_s = g("controller.speed_kp_a_s_per_rad"), g("controller.speed_ki_a_per_rad")
    kpos = g("controller.position_gain_per_s")

    R_ = {
        "supply.voltage_v": 'more-electric-aircraft HVDC bus (the paper only says "constant DC"; 28 V legacy bus would not reach the speed). Ideal source: no DC-link model (paper 6.3).',
        "inverter.dead_time_s": f"200 ns, typical of a SiC MOSFET leg at 20 kHz: error V_dc*t_dead*f_pwm = {dv:.2f} V per phase, opposing the phase current (paper 6.3 lists dead time as not modelled in real time; both models carry it here). Below the smoothing current it acts like a resistance of {dv / g('inverter.sign_smoothing_current_a'):.2f} ohm.",
        "inverter.device_drop_v": "0 V: SiC MOSFETs conduct through the channel in both directions (synchronous rectification), so a conducting leg drops only R_c*i; the body diode conducts only during the dead time (its drop over 2*t_dead*f_pwm of the period is below 0.03 V). An IGBT leg would have about 1 V.",
        "inverter.sign_smoothing_current_a": f"about half the peak-to-peak PWM current ripple V_dc/(4 L f_pwm) = {ripple:.2f} A: within the ripple the averaged dead-time error changes sign gradually, so sign(i) is tanh(i/{g('inverter.sign_smoothing_current_a'):g} A).",
        "inverter.conduction_resistance_ohm": f"on-resistance of the conducting device, {100 * g('inverter.conduction_resistance_ohm') / R:.0f} % of the winding resistance; adds {g('inverter.conduction_resistance_ohm') * imax:.1f} V at {imax:g} A.",
        "inverter.iron_loss_current_ratio": "iron losses as 1 % of the current magnitude (Figure 5, nonlinearity 1); a typical small share.",
        "inverter.max_modulation": f"95 % of the linear modulation range: |v_dq| <= 0.95 * V_dc/sqrt(3) = {0.95 * vph:.0f} V, the voltage margin used in the 2000 rpm check below.",
        "inverter.pwm_frequency_hz": f"typical 20 kHz switching (above audible range); with the timer resolution below it gives {pwm_counts:.0f} counts per PWM period. Averaged out; it sets the dead-time error.",
        "inverter.pwm_timer_resolution_s": f"hardware property from Table 2: 7.35e-6 * tau_pos = {7.35e-6 * TAU * 1e6:.3f} us. Not simulated in real time.",
        "motor.pole_pairs": f"p = 3: with the Table 2 electric period 0.320 * tau_pos = {0.320 * TAU * 1e3:.2f} ms ({1 / (0.320 * TAU):.1f} Hz) the maximum speed is {wmax:g} rad/s = {rpm(wmax):.0f} rpm, which puts the 2000 rpm speed test at {100 * w2000 / wmax:.0f} % of maximum (p = 4 would give {rpm(2 * math.pi / (0.320 * TAU) / 4):.0f} rpm, too tight; p = 2 would need a larger flux linkage for the same torque constant).",
        "motor.resistance_ohm": f"R = 1.0 ohm per phase; with L it gives L/R = {L / R * 1e3:.2f} ms (Table 2 electric time constant 0.096). R*I = {ri2:.0f} V at {imax:g} A.",
        "motor.d_inductance_h": "L_d = L_q: surface-magnet PMSM, no saliency.",
        "motor.q_inductance_h": f"L = {L * 1e3:.2f} mH: L/R = {L / R * 1e3:.2f} ms = 0.096 * tau_pos.",
        "motor.flux_linkage_wb": f"psi = 0.154 Wb: back-EMF p*psi*omega_max = {emf_max:.1f} V peak at max speed vs V_dc/sqrt(3) = {vph:.1f} V ({100 * emf_max / vph:.0f} %); torque constant 1.5*p*psi = {kt:.3f} N*m/A. Voltage check at 2000 rpm and {imax:g} A: back-EMF {emf2:.1f} V + R*I {ri2:.0f} V on q, L*omega_e*I {lwi2:.1f} V on d, |v| = {v2:.0f} V ({v2c:.0f} V with R_c) < 0.95 * {vph:.0f} = {0.95 * vph:.0f} V.",
        "motor.max_speed_rad_s": f"{wmax:g} rad/s = {rpm(wmax):.0f} rpm: electric frequency p*omega/2pi = {p * wmax / (2 * math.pi):.1f} Hz, period {2 * math.pi / (p * wmax) * 1e3:.2f} ms (Table 2: 0.320).",
        "motor.max_current_a": f"peak rating {imax:g} A: {kt * imax:.2f} N*m peak torque, max acceleration {acc:.0f} rad/s^2 with J_e.",
        "motor.ema_inertia_kg_m2": f"J_e from the Table 2 mechanical time constant: J*R/(1.5*p^2*psi^2) = {J * R / (1.5 * p * p * psi * psi) * 1e3:.2f} ms = 0.327 * tau_pos (= J_e*R_m/K_m^2 with K_m = 1.5*p*psi, R_m = 1.5*R). Reflected to the rod: J_e*(2pi/lead)^2 = {me:.0f} kg.",
        "motor.cogging_torque_nm": f"cogging amplitude {100 * g('motor.cogging_torque_nm') / (kt * imax):.2f} % of peak torque, typical of a skewed PMSM.",
        "motor.cogging_periods_per_rev": f"36 = LCM(36 slots, 6 poles), i.e. {g('motor.cogging_periods_per_rev') // p} periods per electrical period; period at max speed {cog * 1e3:.3f} ms = {cog / TAU:.4f} * tau_pos (Table 2: 0.027, {100 * (cog / TAU / 0.027 - 1):+.1f} %).",
        "controller.step_rate_hz": f"12 kHz integration step = current-loop sampling (paper 3.2, 5.4): 1/12000 s = 83.33 us = 3.65e-3 * tau_pos, which defines tau_pos = {TAU * 1e3:.2f} ms.",
        "controller.setpoint_rate_hz": f"200 Hz = {fs / g('controller.setpoint_rate_hz'):.0f} steps: {1e3 / g('controller.setpoint_rate_hz'):.2f} ms = {1 / g('controller.setpoint_rate_hz') / TAU:.3f} * tau_pos (Table 2: 0.220).",
        "controller.position_loop_rate_hz": f"500 Hz = {fs / g('controller.position_loop_rate_hz'):.0f} steps: {1e3 / g('controller.position_loop_rate_hz'):.2f} ms = {1 / g('controller.position_loop_rate_hz') / TAU:.4f} * tau_pos (Table 2: 0.088); also the rig data-exchange rate.",
        "controller.speed_loop_rate_hz": f"1.5 kHz = {fs / g('controller.speed_loop_rate_hz'):.0f} steps: {1e3 / g('controller.speed_loop_rate_hz'):.3f} ms = {1 / g('controller.speed_loop_rate_hz') / TAU:.4f} * tau_pos (Table 2: 0.029).",
        "controller.position_gain_per_s": f"tuned by simulation so that the 63 % time of a small (0.5 mm) rod step equals tau_pos = {TAU * 1e3:.2f} ms; 1/K = {1e3 / kpos:.1f} ms is only the estimate with ideal inner loops (speed-loop dynamics and sampling change the response). Tuned by simulating the step with `ironbird dynamics` (measured {tau_sim * 1e3:.2f} ms at K = {kpos:g} 1/s).",
        "controller.position_integral_gain_per_s2": "0: pure P position loop (the speed PI already rejects constant load torque).",
        "controller.speed_kp_a_s_per_rad": f"Kp = J_e * 250 rad/s / K_t = {J * 250 / kt:.4f} A*s/rad (250 rad/s speed-loop crossover).",
        "controller.speed_ki_a_per_rad": f"Ki = Kp / 13.72 ms = {J * 250 / kt / 13.72e-3:.1f} A/rad; Kp/Ki = {kp_s / ki_s * 1e3:.2f} ms = {kp_s / ki_s / TAU:.3f} * tau_pos (Table 2: 0.601).",
        "controller.current_kp_v_per_a": f"Kp = L * 2000 rad/s = {L * 2000:.2f} V/A (2000 rad/s current-loop crossover).",
        "controller.current_ki_v_per_a_s": f"Ki = Kp / 2.81 ms = {L * 2000 / 2.81e-3:.0f} V/(A*s); Kp/Ki = {kp_c / ki_c * 1e3:.3f} ms = {kp_c / ki_c / TAU:.4f} * tau_pos (Table 2: 0.123). The PI zero is placed below the electrical pole (2.81 ms vs L/R = 2.19 ms), as Table 2 says.",
        "controller.back_emf_feedforward": f"on: the current loop adds the dq decoupling and back-EMF terms p*omega*(psi + L_d i_d) on q and -p*omega*L_q i_q on d from the anti-aliased measured speed and the nominal flux, as EACUs do; without it the 1000 rpm speed step of the current-loop test ({emf1000:.0f} V of back-EMF) pulls i_q from +1 A to {sims['iq_min_off']:.1f} A and {1e3 * sims['iq_end_after_s']:.0f} ms later i_q is still {sims['iq_end_off']:.2f} A (with it: {sims['iq_min_on']:.1f} A and {sims['iq_end_on']:.2f} A; the feedforward uses the filtered speed, so the instantaneous speed step still shows). The nominal flux is used, so a degraded magnet (EMDMD) leaves a visible current error.",
        "controller.speed_limit_rad_s": f"{g('controller.speed_limit_rad_s'):g} rad/s, {100 * g('controller.speed_limit_rad_s') / wmax:.1f} % of max speed (margin for overshoot); rod speed {rod_speed * 1e3:.0f} mm/s, surface rate about {rod_speed / a0:.1f} rad/s at neutral.",
        "controller.current_limit_a": f"= motor peak rating ({imax:g} A): the speed loop's output limit and the drive's hard limit of |i_dq|.",
        "controller.field_weakening": "on, as a real drive: above the voltage-limited speed (back-driven, or a fast stroke at full current) the current loop trades flux for voltage so that the current limit holds.",
        "controller.field_weakening_voltage_share": "95 % of the voltage limit for the steady-state voltage, the rest is headroom for the current P-I; above that the current loop weakens the field (i_d < 0).",
        "controller.speed_filter_cutoff_hz": f"2nd-order Butterworth anti-alias on speed feedback: 300 Hz, below the {g('controller.speed_loop_rate_hz') / 2:g} Hz Nyquist frequency of the speed loop and well above its 250 rad/s ({250 / (2 * math.pi):.0f} Hz) crossover.",
        "controller.command_filter_cutoff_hz": "1st-order smoothing of the staircase speed command produced at 500 Hz: 100 Hz, below the 750 Hz Nyquist of the speed loop.",
        "sensors.lvdt_range_m": f"60 mm span (+/-30 mm) covers the rod stroke {xlo * 1e3:.1f} mm ... +{xhi * 1e3:.1f} mm.",
        "sensors.lvdt_bits": f"16 bits over 60 mm: LSB = {lvdt_lsb * 1e6:.2f} um.",
        "sensors.lvdt_carrier_frequency_hz": f"hardware property from Table 2: 0.022 * tau_pos = {0.022 * TAU * 1e3:.3f} ms -> {1 / (0.022 * TAU):.0f} Hz (1992 Hz chosen, {1 / g('sensors.lvdt_carrier_frequency_hz') * 1e3:.3f} ms). Not simulated in real time.",
        "sensors.resolver_bits": f"16-bit resolver-to-digital: LSB = {res_lsb * 1e6:.1f} urad per mechanical revolution.",
        "sensors.speed_lsb_rad_s": "0.01 rad/s speed LSB of the resolver-to-digital converter.",
        "sensors.current_range_a": f"+/-50 A full scale covers the {imax:g} A rating with 2.5x margin for transients.",
        "sensors.current_bits": f"12-bit current ADCs: LSB = {cur_lsb * 1e3:.1f} mA over +/-50 A.",
        "sensors.noise_enabled": "off by default; validation runs (section 6.2) switch it on.",
        "sensors.noise_lsb": "+/-2 LSB pseudo-random binary sequence, section 6.2.",
        "sensors.noise_seed": "any nonzero seed; fixed for reproducible runs.",
        "sensors.phase_output_filter_cutoff_hz": f"1st-order abc output filter on the phase currents sent to the rig (V13): {g('sensors.phase_output_filter_cutoff_hz'):g} Hz, above the {p * wmax / (2 * math.pi):.1f} Hz electric frequency at max speed (phase lag {math.degrees(math.atan(p * wmax / (2 * math.pi) / g('sensors.phase_output_filter_cutoff_hz'))):.1f} deg there) and below the {fs / 2:g} Hz Nyquist frequency of the 12 kHz step.",
        "screw.lead_m": f"5 mm/rev: 160 N*m on the surface over about 55 mm lever arm is {f160 / 1e3:.1f} kN on the rod, {t160:.2f} N*m at the motor, consistent with the 2.5 N*m speed-test disturbance.",
        "screw.direct_efficiency": "catalogue value typical of a precision ball screw.",
        "screw.indirect_efficiency": "catalogue value typical of a precision ball screw (not required to be below eta_d).",
        "screw.no_load_driving_torque_nm": f"T_NLD catalogue value ({100 * g('screw.no_load_driving_torque_nm') / (kt * imax):.1f} % of peak motor torque).",
        "screw.no_drive_backdriving_torque_nm": "T_NDB catalogue value, slightly above T_NLD.",
        "screw.stiction_ratio": "static limit 20 % above dynamic friction, typical of a ball screw.",
        "screw.karnopp_window_rad_s": f"1 rad/s > the speed change per step at maximum acceleration ({kt * imax:.2f} N*m / J_e / 12 kHz = {dw:.2f} rad/s), so sticking is detected within one step.",
        "kinematics.hinge_to_airframe_m": f"E_s: with R_s and beta_s0 the lever arm varies {amin * 1e3:.1f}-{amax * 1e3:.1f} mm over the working range, ratio 1:{amax / amin:.2f} (paper 4.1: 1:1.3). E_s > R_s.",
        "kinematics.hinge_to_rod_end_m": "R_s = 60 mm: the largest possible lever arm (reached at beta + beta_s0 = acos(R_s/E_s)).",
        "kinematics.neutral_angle_rad": f"beta_s0: lever arm {a0 * 1e3:.1f} mm at neutral; beta + beta_s0 stays in [{b0 + blo:.2f}, {b0 + bhi:.2f}] rad, inside (0, pi), so the rod length is monotonic.",
        "kinematics.min_surface_angle_rad": f"working range -0.35 rad (-20 deg); rod at {xlo * 1e3:.2f} mm.",
        "kinematics.max_surface_angle_rad": f"working range +0.35 rad (+20 deg); rod at +{xhi * 1e3:.2f} mm.",
        "kinematics.stiffness_n_per_m": f"2e8 N/m with the surface ({js:g} kg*m^2 / {a0 * 1e3:.1f} mm^2 = {ms:.0f} kg at the rod) and the EMA ({me:.0f} kg at the rod): structural mode {fmode:.0f} Hz at neutral ({f_lo:.0f}-{f_hi:.0f} Hz over the stroke).",
        "kinematics.damping_n_s_per_m": f"5e4 N*s/m = {100 * zeta:.1f} % of critical for that mode.",
        "kinematics.rod_end_backlash_m": "0: healthy actuator; the REBCKL/MTBCKL faults add free play.",
        "surface.inertia_kg_m2": f"winglet/wingtip surface about its hinge; {ms:.0f} kg reflected at the rod at neutral.",
        "surface.pivot_viscous_nm_s_per_rad": "simplified hinge-pivot friction, small against the 160 N*m test moment (2 N*m at 1 rad/s).",
        "surface.pivot_coulomb_nm": "1 N*m Coulomb pivot friction, < 1 % of the 160 N*m test moment.",
        "surface.pivot_velocity_window_rad_s": "Coulomb pivot friction linearised below 0.01 rad/s (dissipative, never propulsive).",
        "loading_actuator.natural_frequency_hz": "typical hydraulic iron-bird loader: 30 Hz second-order dynamics from hinge-moment setpoint to applied moment.",
        "loading_actuator.damping_ratio": "0.7, typical of a well-damped hydraulic loader.",
        "endstops.rod_min_m": f"just inside the stroke the linkage produces at -0.35 rad ({xlo * 1e3:.2f} mm) and beyond the rod position at the surface endstop ({xslo * 1e3:.2f} mm).",
        "endstops.rod_max_m": f"just inside the stroke at +0.35 rad (+{xhi * 1e3:.2f} mm) and beyond the rod position at the surface endstop (+{xshi * 1e3:.2f} mm).",
        "endstops.surface_min_rad": "0.01 rad inside the kinematic working range.",
        "endstops.surface_max_rad": "0.01 rad inside the kinematic working range.",
        "brake.holding_torque_nm": f"5 N*m > the {t160min:.2f} N*m that a 160 N*m hinge moment makes at the motor at the shortest lever arm ({amin * 1e3:.1f} mm), ignoring the screw efficiency that would lower it further.",
        "thermal.ambient_temperature_k": "20 degC ambient.",
        "thermal.winding_capacitance_j_per_k": f"with winding-to-housing resistance: tau = {tw:.3f} s = {tw / TAU:.1f} * tau_pos (Table 2: 88).",
        "thermal.winding_to_housing_k_per_w": f"sets the winding time constant {tw:.3f} s with the capacitance above.",
        "thermal.housing_capacitance_j_per_k": f"with housing-to-ambient resistance: tau = {th:.1f} s = {th / TAU:.0f} * tau_pos (Table 2: 8797).",
        "thermal.housing_to_ambient_k_per_w": f"sets the housing time constant {th:.1f} s.",
        "thermal.pdu_capacitance_j_per_k": f"with PDU-to-ambient resistance: tau = {tp:.1f} s = {tp / TAU:.0f} * tau_pos (Table 2: 5278).",
        "thermal.pdu_to_ambient_k_per_w": f"sets the PDU time constant {tp:.1f} s.",
        "thermal.reference_temperature_k": "20 degC: motor.resistance_ohm, motor.flux_linkage_wb and the screw no-load torques are data-sheet values at 20 degC, the ambient temperature of the reference set.",
        "thermal.copper_temperature_coefficient_per_k": "0 in the reference set (the isothermal model of the paper, bit for bit); annealed copper is 3.93e-3 1/K at 20 degC (IEC 60028), the value of ironbird.analysis.thermal_drift.FEEDBACK_ON.",
        "thermal.magnet_temperature_coefficient_per_k": "0 in the reference set; the reversible remanence coefficient of sintered NdFeB is about -1.2e-3 1/K (-0.11 to -0.12 %/K in magnet data sheets), of Sm2Co17 about -0.3e-3 1/K; FEEDBACK_ON uses NdFeB.",
        "thermal.lubricant_viscosity_coefficient_per_k": "0 in the reference set; Reynolds' exponential law through the two ISO 3448 points of an ISO VG 68 mineral oil (68 mm^2/s at 40 degC, 8.7 mm^2/s at 100 degC): b = ln(68/8.7)/60 K = 0.034 1/K, the value of FEEDBACK_ON.",
        "thermal.magnet_capacitance_j_per_k": f"rotor yoke, shaft and magnets of about 2.4 kg of steel and NdFeB at 460 J/(kg*K); with the two rotor conductances of FEEDBACK_ON (1.3 + 0.5 W/K) the rotor time constant is {g('thermal.magnet_capacitance_j_per_k') / 1.8:.0f} s.",
        "thermal.magnet_to_winding_conductance_w_per_k": "0 in the reference set (the rotor node disconnected: the paper's three-node network); FEEDBACK_ON: 1.3 W/K, the air gap of a 70 mm x 100 mm rotor (0.022 m^2) with a 1 mm gap, h = Nu k_air / g = 2 x 0.03 / 1e-3 = 60 W/(m^2*K) (laminar Taylor-Couette flow, Nu about 2), about 1.3 W/K.",
        "thermal.magnet_to_housing_conductance_w_per_k": "0 in the reference set; FEEDBACK_ON: 0.5 W/K, the shaft and two rolling bearings into the end shields (about 2 K/W, the order of the bearing path in lumped motor networks, Staton/Boglietti et al., IEEE Trans. Ind. Electron. 56(3), 2009).",
        "thermal.rotor_loss_share": "0 in the reference set; FEEDBACK_ON: 0.2, the rotor's share of the iron loss of a surface-magnet PMSM fed by PWM (magnet and sleeve eddy currents from slot and PWM harmonics); it is the only heat source of the rotor node, the rest of the rotor's heat comes across the air gap.",
        "thermal.screw_capacitance_j_per_k": "ball screw shaft (16 mm x 250 mm), nut and balls: about 0.9 kg of steel at 460 J/(kg*K).",
        "thermal.screw_to_ambient_k_per_w": "1.5 K/W: conduction through the nut flange and support bearings into the actuator body and the structure plus convection from the shaft; screw time constant 630 s.",
        "faults.tts_activation_energy_ev": f"0.9 eV: typical of polymer winding insulation ageing (Arrhenius, IEEE 101 / class F data lie at 0.8-1.1 eV); doubles the growth rate about every {doubling_interval_k(ps, 423.15):.0f} K near 150 C.",
        "faults.tts_reference_temperature_k": "428.15 K = 155 C, the class F insulation limit: the rate is quoted where the insulation is rated.",
        "faults.tts_reference_growth_per_s": "0.002 1/s at 155 C: an accelerated rate so that a short grows visibly within a test of minutes (PHM data generation); scale it down for life studies.",
        "faults.tts_initial_fraction": "2 % of the turns of phase a shorted at onset: a first turn-to-turn breakdown in a winding of a few tens of turns.",
        "faults.tts_max_fraction": "30 %: beyond that a real winding fails open or to ground; the i_0 map covers 0..30 %.",
        "faults.tts_short_resistance_ohm": "0.05 ohm: a low-resistance breakdown path (carbonised insulation), 5 % of the phase resistance; it sets the circulating current in the shorted turns.",
        "faults.eccentricity_harmonic_gain": "0.5: first-order air-gap permeance model, flux linkage modulated by 1 + 0.5 e cos(theta - phase) for a relative static eccentricity e (air-gap permeance ~ 1/(1 - e cos), linearised with the leakage share of a surface-magnet machine).",
        "faults.backlash_wear_rate_m_per_j": "2e-8 m/J: at 0.05 m/s and 3 kN (150 W of transmitted power) the backlash grows by 3 um/s, 0.3 mm in 100 s of heavy use: accelerated wear for PHM data.",
        "faults.backlash_max_m": "2 mm: the equivalent backlash at which a rod end or ball nut would be replaced long before; wear stops growing there.",
    }
    R_.update(hifi_reasons(ps, sims))
    missing = [k for k in ps if k not in R_]
    extra = [k for k in R_ if k not in ps]
    if missing or extra:
        raise KeyError(f"refdoc: no reason written for {missing}; reasons for unknown keys {extra}")

    TITLES = {
        "supply": "Supply",
        "inverter": "Inverter (power drive unit)",
        "motor": "Motor (3-phase PMSM)",
        "controller": "Controller (EACU)",
        "sensors": "Sensors",
        "screw": "Ball screw and its friction",
        "kinematics": "Kinematics (3-bar linkage, rod/surface compliance)",
        "surface": "Surface",
        "loading_actuator": "Loading actuator (iron-bird hydraulic loader)",
        "endstops": "Endstops",
        "brake": "Brake",
        "thermal": "Thermal network",
        "faults": "Faults (initial severities)",
    }
    TITLES.setdefault("hifi", "High-fidelity reference model (ironbird.hifi only)")

    out = []
    w = out.append
    w("# The ironbird reference actuator")
    w("")
    w("<!-- Generated by tools/refdoc.py from src/ironbird/params/sets/reference.toml; every number below")
    w("     is computed from the reference set with the formulas quoted or by running the model named.")
    w("     Regenerate (python tools/refdoc.py docs/reference-actuator.md) after changing either. -->")
    w("")
    w("The shipped parameter set `src/ironbird/params/sets/reference.toml` describes a direct-drive linear")
    w("EMA of a winglet/wingtip surface of a regional turboprop: 3-phase surface-magnet PMSM on a 270 V DC")
    w("bus, ball screw, 3-bar linkage to the surface, normally-closed brake, LVDT on the rod, resolver on")
    w("the motor.  All values are SI.  The design paper (Bertolino et al., *Development of Real-Time Models")
    w("of Electromechanical Actuators for a Hybrid Iron Bird of a Regional Aircraft*) gives no parameter")
    w("values; it gives the time-scale ratios of its Table 2.  The reference set is built to reproduce them")
    w("(see the design worksheet `reference-actuator.md` in the shared design folder).")
    w("")
    w("## Design basis")
    w("")
    w("* **Time scale.** The integration step is 1/12000 s = 83.33 us and Table 2 gives it as 3.65e-3 of")
    w(
        f"  the position closed-loop time constant, so tau_pos = 83.33 us / 3.65e-3 = {TAU * 1e3:.2f} ms.  Every"
    )
    w("  other Table 2 row then fixes one parameter or one combination (generated table below).")
    w(
        f"* **Speed and voltage.** Electric period at maximum speed 0.320 * tau_pos = {0.320 * TAU * 1e3:.2f} ms"
    )
    w(
        f"  ({1 / (0.320 * TAU):.1f} Hz); with p = {p} the maximum speed is {wmax:g} rad/s ({rpm(wmax):.0f} rpm), and the"
    )
    w(
        f"  2000 rpm speed test runs at {100 * w2000 / wmax:.0f} % of it.  Back-EMF at maximum speed {emf_max:.1f} V peak"
    )
    w(
        f"  vs V_dc/sqrt(3) = {vph:.1f} V ({100 * emf_max / vph:.0f} %).  At 2000 rpm and {imax:g} A: back-EMF {emf2:.1f} V"
    )
    w(
        f"  + R*I {ri2:.0f} V (q axis) and L*omega_e*I {lwi2:.1f} V (d axis) give |v| = {v2:.0f} V ({v2c:.0f} V with"
    )
    w(f"  the switch resistance), below 0.95 * {vph:.1f} = {0.95 * vph:.0f} V.")
    w(f"* **Torque.** K_t = 1.5 * p * psi = {kt:.3f} N*m/A; {imax:g} A gives {kt * imax:.2f} N*m.")
    w(f"* **Loads.** 160 N*m on the surface over about 55 mm lever arm = {f160 / 1e3:.2f} kN at the rod =")
    w(f"  {t160:.2f} N*m at the motor through the 5 mm/rev screw, consistent with the 2.5 N*m disturbance of")
    w(
        f"  the speed-loop test (at the neutral lever arm {a0 * 1e3:.1f} mm: {160 / a0 / 1e3:.2f} kN, {160 / a0 * lead / (2 * math.pi):.2f} N*m)."
    )
    w(
        f"* **Linkage.** E_s = {es:g} m, R_s = {rs:g} m, beta_s0 = {b0:g} rad over [{blo:g}, {bhi:g}] rad: lever arm"
    )
    w(
        f"  {amin * 1e3:.1f}-{amax * 1e3:.1f} mm (1:{amax / amin:.2f}; paper 1:1.3), rod stroke x(beta) = L(beta) - L(0) from"
    )
    w(
        f"  {xlo * 1e3:.1f} mm to +{xhi * 1e3:.1f} mm, with L(beta) = sqrt(E_s^2 + R_s^2 - 2 E_s R_s cos(beta + beta_s0))."
    )
    w(f"* **Structure.** k_t = 2e8 N/m between the surface ({ms:.0f} kg reflected at the rod) and the EMA")
    w(
        f"  ({me:.0f} kg reflected) gives a {fmode:.0f} Hz mode at neutral ({f_lo:.0f}-{f_hi:.0f} Hz over the stroke);"
    )
    w(f"  b_t = 5e4 N*s/m is {100 * zeta:.1f} % of critical.")
    w("")
    for group, keys in ps.to_nested().items():
        w(f"## {TITLES[group]} `[{group}]`")
        w("")
        w("| key | value | unit | reason |")
        w("|---|---:|---|---|")
        for key, value in keys.items():
            name = f"{group}.{key}"
            w(f"| `{key}` | {format_number(value)} | {ps.unit(name)} | {R_[name]} |")
        w("")
    w(f"## Table 2 from the reference set (simulated tau_pos = {tau_sim * 1e3:.2f} ms)")
    w("")
    w("What `ironbird dynamics` prints (`ironbird.analysis.dynamics.dynamics_report(load_params())`):")
    w(f"the position row is the simulated 63 % time of a 0.5 mm rod step, {tau_sim * 1e3:.2f} ms against the")
    w(
        f"design target {TAU * 1e3:.2f} ms ({100 * (tau_sim / TAU - 1):+.1f} %), and every ratio is taken against it; the"
    )
    w("LVDT carrier and PWM timer rows are hardware properties that are not simulated in real time.  The")
    w("requirement is every row within +/-10 % of the paper ratio; `tests/params/test_params_dynamics.py`")
    w("enforces it.")
    w("")
    out.append(format_table2(sims["dynamics"]["rows"]).rstrip())
    w("")
    w("## Consistency rules checked on every parameter set")
    w("")
    w("* `endstops.rod_min_m < endstops.rod_max_m`; `endstops.surface_min_rad < endstops.surface_max_rad`;")
    w("  `kinematics.min_surface_angle_rad < kinematics.max_surface_angle_rad`; surface endstops inside the")
    w("  kinematic range.")
    w("* Linkage: E_s > R_s; beta + beta_s0 in (0, pi) over the kinematic range (monotonic rod length); rod")
    w("  endstops inside the stroke x(beta_min) ... x(beta_max).")
    w("* Rates: step rate / each loop rate is a whole number (1e-9 relative); setpoint <= position <= speed")
    w("  <= step rate.")
    w("* Limits: `controller.current_limit_a <= motor.max_current_a`; `controller.speed_limit_rad_s <=")
    w("  motor.max_speed_rad_s`; `sensors.current_range_a >= motor.max_current_a`.")
    w("* Filters: speed and command filter cutoffs below half the speed-loop rate.")
    w("")
    w("## Notes")
    w("")
    w(
        f"* At the speed limit the rod moves at {rod_speed * 1e3:.0f} mm/s and the surface at about {rod_speed / a0:.1f} rad/s"
    )
    w(
        f"  ({math.degrees(rod_speed / a0):.0f} deg/s), fast for a flight-control surface; it follows from the Table 2"
    )
    w("  electric period, p = 3 and the 5 mm lead chosen to match the paper's test loads.")
    w("* The mechanical time constant uses the DC-equivalent motor of the paper: K_m = 1.5 p psi,")
    w("  R_m = 1.5 R, so J_e R_m / K_m^2 = J R / (1.5 p^2 psi^2).")
    return "\n".join(out) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Write the document to the path given as first argument, or to stdout."""
    argv = sys.argv[1:] if argv is None else argv
    text = render()
    if argv:
        with open(argv[0], "w", encoding="utf-8") as fh:
            fh.write(text)
    else:
        sys.stdout.write(text)
    return 0


def hifi_reasons(ps: ParameterSet, sims: dict) -> dict:
    """Reasons for the ``[hifi]`` keys (parameters of the high-fidelity model ``ironbird.hifi``);
    ``sims`` as :func:`simulated` returns."""
    g = ps.__getitem__
    kt_m = 1.5 * g("motor.pole_pairs") * g("motor.flux_linkage_wb")
    f_speed = g("controller.speed_kp_a_s_per_rad") * kt_m / g("motor.ema_inertia_kg_m2") / (2 * math.pi)
    f_current = g("controller.current_kp_v_per_a") / g("motor.q_inductance_h") / (2 * math.pi)
    f_cs = g("hifi.current_sensor_bandwidth_hz")
    lvdt_lsb = g("sensors.lvdt_range_m") / 2 ** g("sensors.lvdt_bits")
    lead_k = g("screw.lead_m") / (2 * math.pi)
    je, share = g("motor.ema_inertia_kg_m2"), g("hifi.rotor_inertia_share")
    k_th = g("hifi.screw_stiffness_n_per_m") * lead_k**2
    jr, j2 = share * je, (1 - share) * je
    f_screw = math.sqrt(k_th * (1 / jr + 1 / j2)) / (2 * math.pi)
    kt, kc = g("kinematics.stiffness_n_per_m"), g("hifi.backlash_contact_stiffness_n_per_m")
    ks = 1 / (1 / kt - 1 / kc) if kc > kt else float("nan")
    me = je / lead_k**2
    f_stop = math.sqrt(g("hifi.endstop_stiffness_n_per_m") / me) / (2 * math.pi)
    k_r = 1 / (1 / kt + 1 / g("hifi.screw_stiffness_n_per_m"))
    a0 = lever_arm(
        g("kinematics.hinge_to_airframe_m"),
        g("kinematics.hinge_to_rod_end_m"),
        g("kinematics.neutral_angle_rad"),
        0.0,
    )
    f_struct = math.sqrt(k_r * (1 / me + a0**2 / g("surface.inertia_kg_m2"))) / (2 * math.pi)
    k_stop_max = elastic_stop_limit(ps)[1]
    t_nld = g("screw.no_load_driving_torque_nm")
    w_eps = g("hifi.friction_velocity_window_rad_s")
    return {
        "hifi.rotor_inertia_share": f"{100 * share:.0f} % of J_e ({jr:.3g} kg*m^2) on the rotor side (rotor, coupling), {j2:.3g} kg*m^2 on the screw/nut side (screw shaft, nut, rod reflected).",
        "hifi.screw_stiffness_n_per_m": f"1 kN/um, a preloaded precision ball screw with its bearings: torsional {k_th:.0f} N*m/rad, rotor/nut mode at {f_screw:.0f} Hz, above the speed and current loop crossovers ({f_speed:.0f} Hz, {f_current:.0f} Hz: Kp_speed*K_t/J_e and Kp_current/L).  From the full level on the real-time step puts it in series with the rod compliance and with the rod stop (sim.coefficients.drivetrain): structural mode {f_struct:.0f} Hz at neutral with a free rotor.",
        "hifi.screw_damping_ratio": "5 % of critical: lightly damped metallic structure with lubricated contacts.",
        "hifi.backlash_contact_stiffness_n_per_m": f"pin/bore contact 20x stiffer than the lumped compliance; the structure in series is then k_s = 1/(1/k_t - 1/k_c) = {ks:.4g} N/m so that the series stiffness equals kinematics.stiffness_n_per_m when in contact.",
        "hifi.endstop_stiffness_n_per_m": f"1e9 N/m steel-on-steel stop with a small elastomer ring: contact mode with the EMA mass ({me:.0f} kg reflected at the rod) at {f_stop:.0f} Hz.  Also the elastic stops of the real-time step from the full level on (rod stop in series with the screw, surface stop x l_a0^2); largest stiffness its 12 kHz step integrates (omega_c dt <= 1): {k_stop_max:.3g} N/m.",
        "hifi.endstop_damping_n_s_per_m": f"2e5 N*s/m, about {100 * g('hifi.endstop_damping_n_s_per_m') / (2 * math.sqrt(g('hifi.endstop_stiffness_n_per_m') * me)):.0f} % of critical for that contact mode (impact energy mostly absorbed).",
        "hifi.contact_smoothing_m": f"1 um: contact forces are smoothed over 1 um (of the order of the {lvdt_lsb * 1e6:.2f} um LVDT LSB), enough for a continuous Jacobian; with zero backlash the rod-end law is exactly linear.",
        "hifi.friction_velocity_window_rad_s": f"tanh window {w_eps:g} rad/s, {g('screw.karnopp_window_rad_s') / w_eps:.0f}x inside the Karnopp window of the real-time model (screw.karnopp_window_rad_s): beyond 3x the window the friction equals Table 3 to {100 * (1 - math.tanh(3)):.1f} % (1 - tanh 3); at rest it acts as a {t_nld / w_eps:.0f} N*m*s/rad viscous term.",
        "hifi.stribeck_velocity_rad_s": "0.2 rad/s: the stiction peak (screw.stiction_ratio) decays inside the real-time Karnopp window, so outside it both models have the same dynamic friction.",
        "hifi.brake_velocity_window_rad_s": f"0.01 rad/s: the engaged brake creeps at most 0.01*atanh(T/T_hold) rad/s below its holding torque ({g('brake.holding_torque_nm'):g} N*m).",
        "hifi.brake_time_constant_s": "5 ms armature engagement/release of a small spring-applied brake.",
        "hifi.lvdt_bandwidth_hz": f"500 Hz demodulator low-pass, a quarter of the {g('sensors.lvdt_carrier_frequency_hz'):g} Hz carrier (Table 2 row: the carrier limits the demodulator).",
        "sensors.resolver_bandwidth_hz": "1 kHz type-II tracking loop of the resolver-to-digital converter (typical 0.5-2 kHz); its speed output lags the rotor by about 2 zeta / w_n = 0.22 ms.",
        "sensors.resolver_damping_ratio": "0.7, the usual tracking-loop damping.",
        "hifi.current_sensor_bandwidth_hz": f"10 kHz: Hall sensor (>100 kHz) behind a first-order ADC anti-alias filter at 10 kHz, above the {g('controller.step_rate_hz') / 2e3:g} kHz Nyquist frequency of the 12 kHz current loop ({1e6 / (2 * math.pi * f_cs):.0f} us of lag: {math.degrees(math.atan(f_current / f_cs)):.1f} deg at the {f_current:.0f} Hz current-loop crossover).",
        "hifi.rtol": f"1e-6: tight for a reference model; going from 1e-5 to 1e-7 (atol 1e-8) moves rotor speed and current by at most {sims['hifi_dw']:.2g} rad/s and {sims['hifi_di']:.2g} A over the first {HIFI_TOLERANCE_S * 1e3:.0f} ms of speed_loop (tests/hifi requires < 0.05 of each), far below the model differences under study.",
        "hifi.atol": "1e-6 of each state's nominal scale (1 A, 1 rad, 1 mm, 1 N*m, 1 K, 1 J): 1 nm on positions.",
    }


if __name__ == "__main__":
    raise SystemExit(main())
