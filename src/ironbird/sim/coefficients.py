"""Coefficient packing: a parameter set and a level -> the kernel's flat coefficient vector.

Everything that can be decided before a run (the lever-arm fit, the discrete filters, the loading
actuator's ZOH model, the fault maps, the input ranges) is computed here and handed to the kernel
as numbers in ``core.layout.COEFFS`` order.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ironbird.core import layout as L
from ironbird.faults.eccentricity_map import (
    eccentricity_fourier,
    eccentricity_map_for,
    eccentricity_zero_sequence_for,
)
from ironbird.faults.tts_map import tts_map_for
from ironbird.sim.design import (
    anti_alias_filter,
    fit_lever_arm,
    loading_actuator,
    resolver_speed_filter,
    smoothing_filter,
)
from ironbird.sim.levels import Level

FAULT_MAPS = ("tts", "ecc")

#: the thermal feedback coefficients and rotor couplings; all 0: the isothermal model, and the
#: real-time step skips the feedback (core.physics.thermal) at the cost of one compare
THERMAL_FEEDBACK_KEYS = (
    "copper_temperature_coefficient_per_k",
    "magnet_temperature_coefficient_per_k",
    "lubricant_viscosity_coefficient_per_k",
    "magnet_to_winding_conductance_w_per_k",
    "magnet_to_housing_conductance_w_per_k",
    "rotor_loss_share",
)

# ---- per-process memo of the costly, pure design steps ------------------------------------------------
# A campaign builds one coefficient vector per run, most with the same filters, linkage fit and
# fault-map parameters: each design step is computed once per (worker) process for each set of the
# values it reads, and the result shared (read-only).  ~25 ms of scipy (expm, butter) and ~40 ms per
# fault map saved per run.
_MEMO_MAX = 64  # entries per function (dispersed parameters: one map per run, oldest dropped)
_MEMO: dict = {}
_READS: dict = {}


def _frozen(value):
    if isinstance(value, np.ndarray):
        value.setflags(write=False)
    elif isinstance(value, tuple):
        for v in value:
            _frozen(v)
    return value


def _store(fn, key, value):
    table = _MEMO.setdefault(fn, {})
    if len(table) >= _MEMO_MAX:
        table.pop(next(iter(table)))
    table[key] = _frozen(value)
    return value


def _memo(fn, *args):
    """``fn(*args)`` once per process for each argument tuple (numbers)."""
    table = _MEMO.get(fn)
    if table is not None and args in table:
        return table[args]
    return _store(fn, args, fn(*args))


class _Reads:
    """A parameter set that records the keys read (``ps[key]``)."""

    def __init__(self, ps):
        self.ps, self.keys, self.opaque = ps, [], False

    def __getitem__(self, key):
        self.keys.append(key)
        return self.ps[key]

    def __getattr__(self, name):  # any other access: the result is not memoised
        self.opaque = True
        return getattr(self.ps, name)


def _memo_params(fn, ps):
    """``fn(ps)`` once per process for each set of the values it reads.  Exact: a pure function
    that reads the same values from two parameter sets takes the same path and returns the same."""
    keys = _READS.get(fn)
    if keys is not None:
        key = (keys, tuple(ps[k] for k in keys))
        hit = _MEMO.get(fn, {}).get(key)
        if hit is not None:
            return hit
    reads = _Reads(ps)
    value = fn(reads)
    if reads.opaque:
        return value
    keys = _READS[fn] = tuple(reads.keys)
    return _store(fn, (keys, tuple(ps[k] for k in keys)), value)


def _sign_fraction(i_band: float) -> dict:
    """The coefficients of core.physics.inverter.leg_error_third: the tanh fraction of smooth_sign
    with i_band and the error's sign folded in (x = i / i_band)."""
    from ironbird.core.physics.inverter import TANH_DEN, TANH_NUM, TANH_SAT_X

    out = {f"dt_n{k}": -TANH_NUM[k] / i_band ** (2 * k + 1) for k in range(4)}
    out.update({f"dt_d{k}": TANH_DEN[k] / i_band ** (2 * k) for k in range(4)})
    out["dt_ihi"] = TANH_SAT_X * i_band
    out["dt_ilo"] = -TANH_SAT_X * i_band
    return out


def build_coefficients(ps, level: Level, fault_maps=FAULT_MAPS) -> np.ndarray:
    """Pack a parameter set into the kernel's coefficient vector (layout.COEFFS).

    ``fault_maps`` names the fault maps to compute ("tts": EMTTS, "ecc": EMSE); a map left out is
    zero, which is exact for a run whose fault input stays off (the step never reads the map of a
    fault that is off) and saves its cost (the EMTTS map takes ~40 ms) in campaigns."""
    g = ps.__getitem__
    c = np.zeros(L.N_COEFFS)
    f_step = g("controller.step_rate_hz")
    dt = 1.0 / f_step
    sampled = level.flags[L.F_SAMPLED] != 0
    n_pos = round(f_step / g("controller.position_loop_rate_hz"))
    n_spd = round(f_step / g("controller.speed_loop_rate_hz"))
    n_sp = round(f_step / g("controller.setpoint_rate_hz"))
    aa_b, aa_a = _memo(anti_alias_filter, g("controller.speed_filter_cutoff_hz"), f_step)
    sm_b, sm_a = _memo(
        smoothing_filter, g("controller.command_filter_cutoff_hz"), g("controller.speed_loop_rate_hz")
    )
    rdc_b, rdc_a = _memo(
        resolver_speed_filter, g("sensors.resolver_bandwidth_hz"), g("sensors.resolver_damping_ratio"), dt
    )
    fit = _memo_params(lever_arm_fit, ps)
    if "tts" in fault_maps:
        tts_table, tts_w_max, tts_we_max = _memo_params(tts_map_for, ps)
    else:
        tts_table, tts_w_max, tts_we_max = np.zeros(L.C_ECC_MAP - L.C_TTS_MAP), 0.0, 0.0
    ecc_table = _memo_params(eccentricity_map_for, ps) if "ecc" in fault_maps else None
    ad, bd = _memo(
        loading_actuator, g("loading_actuator.natural_frequency_hz"), g("loading_actuator.damping_ratio"), dt
    )
    lead = g("screw.lead_m")
    dtr = drivetrain(ps, level)
    v_err = g("supply.voltage_v") * g("inverter.dead_time_s") * g("inverter.pwm_frequency_hz") + g(
        "inverter.device_drop_v"
    )
    es, rs, b0 = (
        g("kinematics.hinge_to_airframe_m"),
        g("kinematics.hinge_to_rod_end_m"),
        g("kinematics.neutral_angle_rad"),
    )
    values = {
        "dt": dt,
        "v_dc": g("supply.voltage_v"),
        "r_c": g("inverter.conduction_resistance_ohm"),
        "k_fe": g("inverter.iron_loss_current_ratio"),
        "v_max": g("inverter.max_modulation") * g("supply.voltage_v") / math.sqrt(3.0),
        "p": float(g("motor.pole_pairs")),
        "r": g("motor.resistance_ohm"),
        "l_d": g("motor.d_inductance_h"),
        "l_q": g("motor.q_inductance_h"),
        "psi": g("motor.flux_linkage_wb"),
        "j_e": g("motor.ema_inertia_kg_m2"),
        "t_cog": g("motor.cogging_torque_nm"),
        "n_cog": float(g("motor.cogging_periods_per_rev")),
        "n_sp": float(n_sp),
        "n_pos": float(n_pos),
        "n_spd": float(n_spd),
        "k_x": g("controller.position_gain_per_s"),
        "ki_x": g("controller.position_integral_gain_per_s2"),
        "dt_pos": n_pos * dt if sampled else dt,
        "kp_w": g("controller.speed_kp_a_s_per_rad"),
        "ki_w": g("controller.speed_ki_a_per_rad"),
        "dt_spd": n_spd * dt if sampled else dt,
        "kp_i": g("controller.current_kp_v_per_a"),
        "ki_i": g("controller.current_ki_v_per_a_s"),
        "w_lim": g("controller.speed_limit_rad_s"),
        "i_lim": g("controller.current_limit_a"),
        "aa_b0": aa_b[0],
        "aa_b1": aa_b[1],
        "aa_b2": aa_b[2],
        "aa_a1": aa_a[1],
        "aa_a2": aa_a[2],
        "sm_b0": sm_b[0],
        "sm_b1": sm_b[1],
        "sm_a1": sm_a[1],
        "lvdt_lsb": g("sensors.lvdt_range_m") / 2.0 ** g("sensors.lvdt_bits"),
        "res_lsb": 2.0 * math.pi / 2.0 ** g("sensors.resolver_bits"),
        "spd_lsb": g("sensors.speed_lsb_rad_s"),
        "cur_lsb": 2.0 * g("sensors.current_range_a") / 2.0 ** g("sensors.current_bits"),
        "noise": g("sensors.noise_lsb") if g("sensors.noise_enabled") else 0.0,
        "lead_k": lead / (2.0 * math.pi),
        "eta_d": g("screw.direct_efficiency"),
        "eta_i": g("screw.indirect_efficiency"),
        "t_nld": g("screw.no_load_driving_torque_nm"),
        "t_ndb": g("screw.no_drive_backdriving_torque_nm"),
        "stiction": g("screw.stiction_ratio"),
        "w0": g("screw.karnopp_window_rad_s"),
        "es": es,
        "rs": rs,
        "beta0": b0,
        "len0": math.sqrt(es * es + rs * rs - 2 * es * rs * math.cos(b0)),
        "p1": fit.coefficients[0],
        "p2": fit.coefficients[1],
        "p3": fit.coefficients[2],
        "p4": fit.coefficients[3],
        "k_t": dtr.k_rod,
        "b_t": dtr.b_rod,
        "j_s": g("surface.inertia_kg_m2"),
        "piv_b": g("surface.pivot_viscous_nm_s_per_rad"),
        "piv_c": g("surface.pivot_coulomb_nm"),
        "piv_w0": g("surface.pivot_velocity_window_rad_s"),
        "ld_a11": ad[0, 0],
        "ld_a12": ad[0, 1],
        "ld_a21": ad[1, 0],
        "ld_a22": ad[1, 1],
        "ld_b1": bd[0],
        "ld_b2": bd[1],
        "xr_min": g("endstops.rod_min_m"),
        "xr_max": g("endstops.rod_max_m"),
        "bs_min": g("endstops.surface_min_rad"),
        "bs_max": g("endstops.surface_max_rad"),
        "k_stop_r": dtr.k_stop_rotor,
        "b_stop_r": dtr.b_stop_rotor,
        "den_stop_r": 1.0 / (1.0 + dt * dtr.b_stop_rotor / g("motor.ema_inertia_kg_m2")),
        "k_stop_s": dtr.k_stop_surface,
        "b_stop_s": dtr.b_stop_surface,
        "den_stop_s": 1.0 / (1.0 + dt * dtr.b_stop_surface / g("surface.inertia_kg_m2")),
        "brake_t": g("brake.holding_torque_nm"),
        "t_amb": g("thermal.ambient_temperature_k"),
        "inv_cw": 1.0 / g("thermal.winding_capacitance_j_per_k"),
        "g_wh": 1.0 / g("thermal.winding_to_housing_k_per_w"),
        "inv_ch": 1.0 / g("thermal.housing_capacitance_j_per_k"),
        "g_ha": 1.0 / g("thermal.housing_to_ambient_k_per_w"),
        "inv_cp": 1.0 / g("thermal.pdu_capacitance_j_per_k"),
        "g_pa": 1.0 / g("thermal.pdu_to_ambient_k_per_w"),
        "of_a": 1.0 - math.exp(-2.0 * math.pi * g("sensors.phase_output_filter_cutoff_hz") * dt),
        "inv_ld": 1.0 / g("motor.d_inductance_h"),
        "inv_lq": 1.0 / g("motor.q_inductance_h"),
        "inv_je": 1.0 / g("motor.ema_inertia_kg_m2"),
        "inv_js": 1.0 / g("surface.inertia_kg_m2"),
        "inv_vdc": 1.0 / g("supply.voltage_v"),
        "th_min": g("endstops.rod_min_m") / (lead / (2.0 * math.pi)),
        "th_max": g("endstops.rod_max_m") / (lead / (2.0 * math.pi)),
        "ff": 1.0 if g("controller.back_emf_feedforward") else 0.0,
        "beta_lo": g("kinematics.min_surface_angle_rad"),
        "beta_hi": g("kinematics.max_surface_angle_rad"),
        # forward Euler keeps at least half its resistive damping below this electrical speed
        # (core.physics.motor: (w_e dt)^2 < a dt with a = R_tot / max(L_d, L_q))
        "we_fe": math.sqrt(
            (g("motor.resistance_ohm") + g("inverter.conduction_resistance_ohm"))
            / max(g("motor.d_inductance_h"), g("motor.q_inductance_h"))
            / dt
        ),
        # dead time and device drops (abc levels): the leg error at full sign, its dissipated share
        "v_err": v_err,
        "dev_share": g("inverter.device_drop_v") / v_err if v_err > 0.0 else 0.0,
        **_sign_fraction(g("inverter.sign_smoothing_current_a")),
        # field weakening off: a threshold no steady-state voltage reaches
        "v_fw": (
            g("controller.field_weakening_voltage_share")
            * g("inverter.max_modulation")
            * g("supply.voltage_v")
            / math.sqrt(3.0)
            if g("controller.field_weakening")
            else 1e300
        ),
        "rdc_b0": rdc_b[0],
        "rdc_b1": rdc_b[1],
        "rdc_b2": rdc_b[2],
        "rdc_a1": rdc_a[1],
        "rdc_a2": rdc_a[2],
        "tts_k_ref": g("faults.tts_reference_growth_per_s"),
        "tts_ea_ev": g("faults.tts_activation_energy_ev"),
        "tts_t_ref": g("faults.tts_reference_temperature_k"),
        "tts_w_init": g("faults.tts_initial_fraction"),
        "tts_w_max": tts_w_max,
        "tts_we_max": tts_we_max,
        "bk_rate": g("faults.backlash_wear_rate_m_per_j"),
        "bk_max": g("faults.backlash_max_m"),
        # thermal feedback (core.physics.thermal)
        "t_ref": g("thermal.reference_temperature_k"),
        "alpha_cu": g("thermal.copper_temperature_coefficient_per_k"),
        "alpha_br": g("thermal.magnet_temperature_coefficient_per_k"),
        "visc_b": g("thermal.lubricant_viscosity_coefficient_per_k"),
        "inv_cm": 1.0 / g("thermal.magnet_capacitance_j_per_k"),
        "g_mw": g("thermal.magnet_to_winding_conductance_w_per_k"),
        "g_mh": g("thermal.magnet_to_housing_conductance_w_per_k"),
        "rotor_share": g("thermal.rotor_loss_share"),
        "inv_cs": 1.0 / g("thermal.screw_capacitance_j_per_k"),
        "g_sa": 1.0 / g("thermal.screw_to_ambient_k_per_w"),
        "tfb": 1.0 if any(g(f"thermal.{k}") != 0.0 for k in THERMAL_FEEDBACK_KEYS) else 0.0,
    }
    for i, name in enumerate(L.COEFFS):
        c[i] = values[name]
    for i, name in enumerate(L.INPUT_NAMES):
        c[L.C_IN_LO + i], c[L.C_IN_HI + i] = L.INPUT_RANGES[name]
    c[L.C_TTS_MAP : L.C_ECC_MAP] = tts_table.ravel()
    if ecc_table is not None:
        c[L.C_ECC_MAP : L.C_ECC_Z] = eccentricity_fourier(ecc_table).ravel()
        c[L.C_ECC_Z : L.N_COEFFS] = _memo_params(eccentricity_zero_sequence_for, ps).ravel()
    return c


@dataclass(frozen=True)
class Drivetrain:
    """The compliances the real-time step sees between rotor, surface and the endstops.

    k_rod [N/m], b_rod [N*s/m]: the spring-damper between the rod position x_r = theta lead/2pi
    and the kinematic rod-end position x_s; k_stop_rotor [N*m/rad], b_stop_rotor [N*m*s/rad]: the
    elastic rod stop on the rotor angle; k_stop_surface [N*m/rad], b_stop_surface [N*m*s/rad]:
    the elastic surface stop on the surface angle (zero at levels with rigid stops)."""

    k_rod: float
    b_rod: float
    k_stop_rotor: float
    b_stop_rotor: float
    k_stop_surface: float
    b_stop_surface: float


def series(k1: float, b1: float, k2: float, b2: float) -> tuple[float, float]:
    """Two Kelvin-Voigt elements (k_i, b_i) in series, massless node between them, as one
    spring-damper: compliance 1/(k + i w b) summed and expanded to first order in w b / k,

        k = 1 / (1/k1 + 1/k2),      b = k^2 (b1 / k1^2 + b2 / k2^2),

    exact in stiffness, and in damping to O((w b / k)^2) (< 1 % at the ~100 Hz structural mode
    and the ~60 Hz contact mode of the reference set)."""
    k = 1.0 / (1.0 / k1 + 1.0 / k2)
    return k, k * k * (b1 / (k1 * k1) + b2 / (k2 * k2))


def drivetrain(ps, level: Level) -> Drivetrain:
    """Rod compliance and endstop contacts of the real-time step at ``level``.

    The paper's levels (below full): the rod compliance k_t, b_t (``kinematics.*``) alone, rigid
    stops.  Full and above (``F_ELASTIC``): the ball screw's axial compliance k_a (screw shaft,
    bearings, balls; ``hifi.screw_stiffness_n_per_m``, damping from ``hifi.screw_damping_ratio``:
    c_a = 2 zeta sqrt(k_a m_r m_n / (m_r + m_n)), m = J lead_k^-2 with the rotor/nut split of
    ``hifi.rotor_inertia_share``) lies between the rotor and the nut, and the nut carries both the
    rod and the rod stop.  The step keeps one rotor inertia J_e (rotor, screw, nut), so the nut is
    massless there and each load path sees the screw in series (``series``):

        rod:       k_t, b_t  in series with k_a, c_a                                   [N/m]
        rod stop:  k_c, b_c  in series with k_a, c_a, on the rotor angle: x lead_k^2     [N*m/rad]
        surface stop: k_c la0^2, b_c la0^2 on the surface angle (la0: lever arm at 0)    [N*m/rad]

    with k_c, b_c the stop contact (``hifi.endstop_stiffness_n_per_m``,
    ``hifi.endstop_damping_n_s_per_m``, the hifi model's own stops).  Where the structural mode
    was 112 Hz (free rotor, k_t alone) it is 102 Hz with the screw, as in the hifi model's
    three-inertia chain (docs/model.md, "Structural mode")."""
    g = ps.__getitem__
    kt, bt = g("kinematics.stiffness_n_per_m"), g("kinematics.damping_n_s_per_m")
    if level.flags[L.F_ELASTIC] == 0:
        return Drivetrain(kt, bt, 0.0, 0.0, 0.0, 0.0)
    lead_k = g("screw.lead_m") / (2.0 * math.pi)
    je, share = g("motor.ema_inertia_kg_m2"), g("hifi.rotor_inertia_share")
    m_r, m_n = share * je / lead_k**2, (1.0 - share) * je / lead_k**2
    k_a = g("hifi.screw_stiffness_n_per_m")
    c_a = 2.0 * g("hifi.screw_damping_ratio") * math.sqrt(k_a * m_r * m_n / (m_r + m_n))
    k_rod, b_rod = series(kt, bt, k_a, c_a)
    k_c, b_c = g("hifi.endstop_stiffness_n_per_m"), g("hifi.endstop_damping_n_s_per_m")
    k_stop, b_stop = series(k_c, b_c, k_a, c_a)
    la0 = g("kinematics.hinge_to_airframe_m") * g("kinematics.hinge_to_rod_end_m")
    la0 *= math.sin(g("kinematics.neutral_angle_rad"))
    la0 /= math.sqrt(
        g("kinematics.hinge_to_airframe_m") ** 2
        + g("kinematics.hinge_to_rod_end_m") ** 2
        - 2.0
        * g("kinematics.hinge_to_airframe_m")
        * g("kinematics.hinge_to_rod_end_m")
        * math.cos(g("kinematics.neutral_angle_rad"))
    )
    return Drivetrain(k_rod, b_rod, k_stop * lead_k**2, b_stop * lead_k**2, k_c * la0**2, b_c * la0**2)


def lever_arm_fit(ps):
    """The offline cubic fit of the parameter set's linkage (eq. 5)."""
    return fit_lever_arm(
        ps["kinematics.hinge_to_airframe_m"],
        ps["kinematics.hinge_to_rod_end_m"],
        ps["kinematics.neutral_angle_rad"],
        ps["kinematics.min_surface_angle_rad"],
        ps["kinematics.max_surface_angle_rad"],
    )
