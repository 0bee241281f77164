"""The bridge between data and kernels: parameter set + fidelity level -> packed arrays -> a model.

``Model`` owns preallocated state, input and output arrays with named views and advances them with
the compiled step (``step_n``) for real-time use; ``simulate`` runs a whole scenario inside
compiled code and returns ``Results``.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ironbird import __version__
from ironbird.core import layout as L
from ironbird.core import step as kernel
from ironbird.core.kinematics import rod_position_poly
from ironbird.design import (anti_alias_filter, exact_rod_position, fit_lever_arm,
                             loading_actuator, smoothing_filter)
from ironbird.faults.eccentricity_map import eccentricity_fourier, eccentricity_map_for
from ironbird.faults.tts_map import tts_map_for
from ironbird.jitcache import bind_cache_to_core

# a cached kernel embeds the code of the kernels it calls: tie every cache entry to all of core/
bind_cache_to_core()


# ---- fidelity levels --------------------------------------------------------------------------------
@dataclass(frozen=True)
class Level:
    """A fidelity level: the paper's model version it reproduces and the features it enables."""

    name: str
    version: str
    flags: tuple[int, ...]
    states: tuple[str, ...]
    description: str
    fault_inputs: tuple[tuple[str, float], ...] = ()   # inputs held at these values (V15-V22)


_BASE_STATES = ("i_q", "omega_m", "theta_m", "beta_s", "omega_s", "int_spd", "int_iq")
_V7 = _BASE_STATES + ("m_load", "m_load2")
_V8 = _V7 + ("backlash",)
_V9 = _V8 + ("aa_z1", "aa_z2", "sm_z1", "pos_sp", "spd_cmd", "spd_ref", "iq_cmd")
_V11 = _V9 + ("i_d", "int_id")
_V14 = _V11 + ("ia_f", "ib_f", "ic_f", "t_winding", "t_housing", "t_pdu")


def _flags(*on: int) -> tuple[int, ...]:
    return tuple(1 if i in on else 0 for i in range(L.N_FLAGS))


LEVELS = {
    "reference": Level("reference", "V1", _flags(), _BASE_STATES + ("x_s",),
                       "Figure 5: DC-equivalent motor, exact 3-bar kinematics (x_s integrated), "
                       "constant Karnopp friction, continuous P-I loops"),
    "V2": Level("V2", "V2", _flags(L.F_POLY), _BASE_STATES,
                "V1 with the cubic polynomial lever arm and its integral (eqs. 5-6)"),
    "V7": Level("V7", "V7", _flags(L.F_POLY, L.F_LOADDEP, L.F_LOADER), _V7,
                "V2 + load-dependent Karnopp friction with nested-if stick test (Table 3, Fig. 10)"
                " + iron-bird loading actuator dynamics"),
    "V8": Level("V8", "V8", _flags(L.F_POLY, L.F_LOADDEP, L.F_LOADER, L.F_STOPS), _V8,
                "V7 + rod and surface endstops (Table 4), rod-end backlash, pivot friction, brake"),
    "V9": Level("V9", "V9", _flags(L.F_POLY, L.F_LOADDEP, L.F_LOADER, L.F_STOPS, L.F_SAMPLED),
                _V9, "V8 + sampled position/speed loops, setpoint sampling, quantisation, "
                "anti-aliasing and smoothing filters"),
    "lean": Level("lean", "V11", _flags(L.F_POLY, L.F_LOADDEP, L.F_LOADER, L.F_STOPS,
                                        L.F_SAMPLED, L.F_DQ), _V11,
                  "V9 + dq PMSM with cogging, inverter voltage-vector limit, dq control (V10-V11)"),
    "full": Level("full", "V14", _flags(L.F_POLY, L.F_LOADDEP, L.F_LOADER, L.F_STOPS,
                                        L.F_SAMPLED, L.F_DQ, L.F_ABC), _V14,
                  "V11 + abc PDU (hexagon voltage limit, abc current sensing through Clarke/Park),"
                  " abc phase outputs with output filter, thermal network (V12-V14)"),
}
_FULL = LEVELS["full"]
_FULL_FAULT_STATES = _V14 + ("tts_fraction",)
# Table 5, V15-V22: the final model with one fault (default severity), then all at once
FAULT_LEVELS = (
    ("V15", "EMDMD", "distributed magnet degradation, flux -20 %", (("magnet_degradation", 0.2),)),
    ("V16", "EMSE", "static eccentricity 30 % of the air gap", (("eccentricity", 0.3),)),
    ("V17", "EMTTS", "turn-to-turn short in phase a from t = 0, growing with temperature",
     (("tts_onset", 1.0),)),
    ("V18", "MBDO", "base-drive open circuit of the phase-a upper switch", (("switch_open", 1.0),)),
    ("V19", "MTBCKL", "ball-screw backlash wear (LVDT downstream)", (("backlash_fault", 1.0),)),
    ("V20", "MTEL", "screw efficiency loss 20 % (bearing jamming onset)",
     (("efficiency_loss", 0.2),)),
    ("V21", "REBCKL", "rod-end backlash wear (LVDT upstream)", (("backlash_fault", 2.0),)),
)
for _v, _code, _text, _inputs in FAULT_LEVELS:
    LEVELS[_v] = Level(_v, _v, _FULL.flags, _FULL_FAULT_STATES if _code == "EMTTS" else _V14,
                       f"full + {_code}: {_text}", _inputs)
LEVELS["V22"] = Level("V22", "V22", _FULL.flags, _FULL_FAULT_STATES,
                      "full + all faults at once (backlash as MTBCKL)",
                      tuple(kv for _v, code, _t, inputs in FAULT_LEVELS if code != "REBCKL"
                            for kv in inputs))
_ALIASES = {"V1": "reference", "V11": "lean", "V14": "full"}


def get_level(name: str) -> Level:
    """A level by name (reference, V2, V7, V8, V9, lean, full) or paper version (V1, V11, V14)."""
    key = _ALIASES.get(name, name)
    if key not in LEVELS:
        from ironbird.errors import InputError, close_match
        choices = sorted(set(LEVELS) | set(_ALIASES))
        raise InputError("--level", "level", "unknown fidelity level", value=name,
                         allowed=", ".join(choices), suggestion=close_match(name, choices))
    return LEVELS[key]


# ---- coefficients -------------------------------------------------------------------------------------
FAULT_MAPS = ("tts", "ecc")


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
    aa_b, aa_a = anti_alias_filter(g("controller.speed_filter_cutoff_hz"), f_step)
    sm_b, sm_a = smoothing_filter(g("controller.command_filter_cutoff_hz"),
                                  g("controller.speed_loop_rate_hz"))
    fit = lever_arm_fit(ps)
    if "tts" in fault_maps:
        tts_table, tts_w_max, tts_we_max = tts_map_for(ps)
    else:
        tts_table, tts_w_max, tts_we_max = np.zeros(L.C_ECC_MAP - L.C_TTS_MAP), 0.0, 0.0
    ecc_table = eccentricity_map_for(ps) if "ecc" in fault_maps else None
    ad, bd = loading_actuator(g("loading_actuator.natural_frequency_hz"),
                              g("loading_actuator.damping_ratio"), dt)
    lead = g("screw.lead_m")
    es, rs, b0 = (g("kinematics.hinge_to_airframe_m"), g("kinematics.hinge_to_rod_end_m"),
                  g("kinematics.neutral_angle_rad"))
    values = {
        "dt": dt, "v_dc": g("supply.voltage_v"), "r_c": g("inverter.conduction_resistance_ohm"),
        "k_fe": g("inverter.iron_loss_current_ratio"),
        "v_max": g("inverter.max_modulation") * g("supply.voltage_v") / math.sqrt(3.0),
        "p": float(g("motor.pole_pairs")), "r": g("motor.resistance_ohm"),
        "l_d": g("motor.d_inductance_h"), "l_q": g("motor.q_inductance_h"),
        "psi": g("motor.flux_linkage_wb"), "j_e": g("motor.ema_inertia_kg_m2"),
        "t_cog": g("motor.cogging_torque_nm"), "n_cog": float(g("motor.cogging_periods_per_rev")),
        "n_sp": float(n_sp), "n_pos": float(n_pos), "n_spd": float(n_spd),
        "k_x": g("controller.position_gain_per_s"),
        "ki_x": g("controller.position_integral_gain_per_s2"),
        "dt_pos": n_pos * dt if sampled else dt,
        "kp_w": g("controller.speed_kp_a_s_per_rad"), "ki_w": g("controller.speed_ki_a_per_rad"),
        "dt_spd": n_spd * dt if sampled else dt,
        "kp_i": g("controller.current_kp_v_per_a"), "ki_i": g("controller.current_ki_v_per_a_s"),
        "w_lim": g("controller.speed_limit_rad_s"), "i_lim": g("controller.current_limit_a"),
        "aa_b0": aa_b[0], "aa_b1": aa_b[1], "aa_b2": aa_b[2], "aa_a1": aa_a[1], "aa_a2": aa_a[2],
        "sm_b0": sm_b[0], "sm_b1": sm_b[1], "sm_a1": sm_a[1],
        "lvdt_lsb": g("sensors.lvdt_range_m") / 2.0 ** g("sensors.lvdt_bits"),
        "res_lsb": 2.0 * math.pi / 2.0 ** g("sensors.resolver_bits"),
        "spd_lsb": g("sensors.speed_lsb_rad_s"),
        "cur_lsb": 2.0 * g("sensors.current_range_a") / 2.0 ** g("sensors.current_bits"),
        "noise": g("sensors.noise_lsb") if g("sensors.noise_enabled") else 0.0,
        "lead_k": lead / (2.0 * math.pi), "eta_d": g("screw.direct_efficiency"),
        "eta_i": g("screw.indirect_efficiency"), "t_nld": g("screw.no_load_driving_torque_nm"),
        "t_ndb": g("screw.no_drive_backdriving_torque_nm"), "stiction": g("screw.stiction_ratio"),
        "w0": g("screw.karnopp_window_rad_s"),
        "es": es, "rs": rs, "beta0": b0, "len0": math.sqrt(es * es + rs * rs - 2 * es * rs * math.cos(b0)),
        "p1": fit.coefficients[0], "p2": fit.coefficients[1], "p3": fit.coefficients[2],
        "p4": fit.coefficients[3],
        "k_t": g("kinematics.stiffness_n_per_m"), "b_t": g("kinematics.damping_n_s_per_m"),
        "j_s": g("surface.inertia_kg_m2"), "piv_b": g("surface.pivot_viscous_nm_s_per_rad"),
        "piv_c": g("surface.pivot_coulomb_nm"), "piv_w0": g("surface.pivot_velocity_window_rad_s"),
        "ld_a11": ad[0, 0], "ld_a12": ad[0, 1], "ld_a21": ad[1, 0], "ld_a22": ad[1, 1],
        "ld_b1": bd[0], "ld_b2": bd[1],
        "xr_min": g("endstops.rod_min_m"), "xr_max": g("endstops.rod_max_m"),
        "bs_min": g("endstops.surface_min_rad"), "bs_max": g("endstops.surface_max_rad"),
        "brake_t": g("brake.holding_torque_nm"),
        "t_amb": g("thermal.ambient_temperature_k"),
        "inv_cw": 1.0 / g("thermal.winding_capacitance_j_per_k"),
        "g_wh": 1.0 / g("thermal.winding_to_housing_k_per_w"),
        "inv_ch": 1.0 / g("thermal.housing_capacitance_j_per_k"),
        "g_ha": 1.0 / g("thermal.housing_to_ambient_k_per_w"),
        "inv_cp": 1.0 / g("thermal.pdu_capacitance_j_per_k"),
        "g_pa": 1.0 / g("thermal.pdu_to_ambient_k_per_w"),
        "of_a": 1.0 - math.exp(-2.0 * math.pi * g("sensors.phase_output_filter_cutoff_hz") * dt),
        "inv_ld": 1.0 / g("motor.d_inductance_h"), "inv_lq": 1.0 / g("motor.q_inductance_h"),
        "inv_je": 1.0 / g("motor.ema_inertia_kg_m2"), "inv_js": 1.0 / g("surface.inertia_kg_m2"),
        "inv_vdc": 1.0 / g("supply.voltage_v"),
        "th_min": g("endstops.rod_min_m") / (lead / (2.0 * math.pi)),
        "th_max": g("endstops.rod_max_m") / (lead / (2.0 * math.pi)),
        "ff": 1.0 if g("controller.back_emf_feedforward") else 0.0,
        "tts_k_ref": g("faults.tts_reference_growth_per_s"),
        "tts_ea_ev": g("faults.tts_activation_energy_ev"),
        "tts_t_ref": g("faults.tts_reference_temperature_k"),
        "tts_w_init": g("faults.tts_initial_fraction"), "tts_w_max": tts_w_max,
        "tts_we_max": tts_we_max,
        "bk_rate": g("faults.backlash_wear_rate_m_per_j"), "bk_max": g("faults.backlash_max_m"),
    }
    for i, name in enumerate(L.COEFFS):
        c[i] = values[name]
    for i, name in enumerate(L.INPUT_NAMES):
        c[L.C_IN_LO + i], c[L.C_IN_HI + i] = L.INPUT_RANGES[name]
    c[L.C_TTS_MAP:L.C_ECC_MAP] = tts_table.ravel()
    if ecc_table is not None:
        c[L.C_ECC_MAP:L.N_COEFFS] = eccentricity_fourier(ecc_table).ravel()
    return c


def lever_arm_fit(ps):
    """The offline cubic fit of the parameter set's linkage (eq. 5)."""
    return fit_lever_arm(ps["kinematics.hinge_to_airframe_m"], ps["kinematics.hinge_to_rod_end_m"],
                         ps["kinematics.neutral_angle_rad"], ps["kinematics.min_surface_angle_rad"],
                         ps["kinematics.max_surface_angle_rad"])


# ---- named views -----------------------------------------------------------------------------------------
class NamedView:
    """Named access to a preallocated float array: ``view["i_q"]``, ``view["i_q"] = 1.0``."""

    __slots__ = ("array", "_index", "units")

    def __init__(self, array: np.ndarray, names, units):
        self.array = array
        self._index = {n: i for i, n in enumerate(names)}
        self.units = dict(zip(names, units))

    def index(self, name: str) -> int:
        try:
            return self._index[name]
        except KeyError:
            from ironbird.errors import close_match
            hint = close_match(name, self._index)
            raise KeyError(f"unknown signal {name!r}" + (f"; did you mean {hint!r}?" if hint else "")) from None

    def __getitem__(self, name: str) -> float:
        return float(self.array[self.index(name)])

    def __setitem__(self, name: str, value: float) -> None:
        self.array[self.index(name)] = value

    def names(self):
        return tuple(self._index)

    def as_dict(self) -> dict[str, float]:
        return {n: float(self.array[i]) for n, i in self._index.items()}


# ---- the model -------------------------------------------------------------------------------------------
class Model:
    """One actuator with preallocated arrays, advanced by the compiled step.

    >>> m = Model(level="full")
    >>> m.inputs["position_cmd_m"] = 0.001
    >>> m.step_n(240)                      # 20 ms inside compiled code
    >>> m.outputs["rod_position_m"]         # doctest: +SKIP
    """

    def __init__(self, params=None, level: str = "full", rod_position_m: float = 0.0,
                 fault_maps=FAULT_MAPS):
        from ironbird.params import load_params
        self.params = params if params is not None else load_params()
        self.level = get_level(level)
        self.coefficients = build_coefficients(self.params, self.level, fault_maps)
        self.flags = np.array(self.level.flags, dtype=np.int64)
        self.x = np.zeros(L.N_STATES)
        self.ks = np.zeros(L.N_KSTATES, dtype=np.int64)
        self.u = np.zeros(L.N_INPUTS)
        self.y = np.zeros(L.N_OUTPUTS)
        self.inputs = NamedView(self.u, L.INPUT_NAMES, L.INPUT_UNITS)
        self.outputs = NamedView(self.y, L.OUTPUT_NAMES, L.OUTPUT_UNITS)
        self.state = NamedView(self.x, L.STATE_NAMES, L.STATE_UNITS)
        self.reset(rod_position_m)

    @property
    def step_rate_hz(self) -> float:
        return 1.0 / self.coefficients[L.C_DT]

    def reset(self, rod_position_m: float = 0.0) -> None:
        """At rest at ``rod_position_m`` with the surface in equilibrium, brake released."""
        c = self.coefficients
        self.x[:] = 0.0
        self.ks[:] = 0
        self.ks[L.K_PRBS] = int(self.params["sensors.noise_seed"])
        beta = self._surface_angle_for(rod_position_m)
        self.x[L.S_THETA_M] = rod_position_m / c[L.C_LEADK]
        self.x[L.S_BETA_S] = beta
        self.x[L.S_XS] = rod_position_m
        self.x[L.S_POS_SP] = rod_position_m
        self.x[L.S_BACKLASH] = self.params["kinematics.rod_end_backlash_m"]
        self.x[L.S_EL_PREV] = 0.0          # at rest: the attachment is unloaded
        for s in (L.S_TW, L.S_TH, L.S_TP):
            self.x[s] = self.params["thermal.ambient_temperature_k"]
        self.u[:] = 0.0
        self.u[L.IN_POSITION_CMD] = rod_position_m
        for name, value in L.INPUT_DEFAULTS.items():
            self.u[L.INPUT_NAMES.index(name)] = value
        for name, value in self.level.fault_inputs:
            self.u[L.INPUT_NAMES.index(name)] = value
        self.x[L.S_U0:L.S_U0 + L.N_INPUTS] = self.u
        self.y[:] = 0.0

    def _surface_angle_for(self, x_r: float) -> float:
        c = self.coefficients
        lo, hi = self.params["kinematics.min_surface_angle_rad"], self.params["kinematics.max_surface_angle_rad"]
        if self.level.flags[L.F_POLY]:
            f = lambda b: rod_position_poly(b, c[L.C_P1], c[L.C_P2], c[L.C_P3], c[L.C_P4]) - x_r
        else:
            f = lambda b: float(exact_rod_position(b, c[L.C_ES], c[L.C_RS], c[L.C_BETA0])[0]) - x_r
        if f(lo) * f(hi) > 0:
            raise ValueError(f"initial rod position {x_r!r} m is outside the linkage range")
        return brentq(f, lo, hi, xtol=1e-15)

    def step_n(self, n: int) -> None:
        """Advance n steps (n/12000 s) inside compiled code with the current inputs held."""
        kernel.step_n(self.x, self.ks, self.u, self.coefficients, self.flags, self.y, int(n))

    def run(self, inputs: np.ndarray) -> np.ndarray:
        """Run one step per row of ``inputs`` (n, N_INPUTS); returns the (n, N_OUTPUTS) record."""
        out = np.empty((inputs.shape[0], L.N_OUTPUTS))
        kernel.run(self.x, self.ks, np.ascontiguousarray(inputs, dtype=np.float64),
                   self.coefficients, self.flags, out)
        return out

    def stored_energy(self) -> float:
        return float(kernel.stored_energy(self.x, self.coefficients, self.flags))

    def status_counts(self) -> dict[str, int]:
        """Event counters of the run (steps, rejected inputs, saturations, contacts)."""
        return {n: int(self.ks[i]) for i, n in enumerate(L.KSTATE_NAMES)
                if n != "prbs" and not n.endswith("_countdown")}

    def energy_breakdown(self) -> dict[str, float]:
        return {n: float(self.x[i]) for i, n in enumerate(L.STATE_NAMES)
                if L.S_E_DC <= i <= L.S_E_LOAD}


def energy_balance(e_dc, losses, stored_start, stored_end, load_work, dc_throughput) -> float:
    """Relative closing error of E_dc = losses + delta(stored) + W_load, over the DC throughput."""
    residual = e_dc - (losses + (stored_end - stored_start) + load_work)
    return abs(residual) / max(dc_throughput, 1e-12)


def simulate(scenario, params=None, level: str = "full", overrides=()):
    """Run a scenario (name, path or Scenario) on the real-time model; returns Results."""
    from ironbird.params import load_params
    from ironbird.results import Results
    from ironbird.scenarios import Scenario, load_scenario

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if params is None or isinstance(params, (str, bytes)) or hasattr(params, "__fspath__"):
        params = load_params(params, overrides)
    elif overrides:
        params = params.with_overrides(list(overrides))
    model = Model(params, level, rod_position_m=float(scenario.initial.get("rod_position_m", 0.0)))
    inputs = scenario.inputs(model.step_rate_hz)
    for name, value in model.level.fault_inputs:      # V15-V22: the level's fault, held on
        inputs[:, L.INPUT_NAMES.index(name)] = value
    stored0 = model.stored_energy()
    t0 = time.perf_counter()
    out = model.run(inputs)
    wall = time.perf_counter() - t0
    n = inputs.shape[0]
    dt = 1.0 / model.step_rate_hz
    breakdown = model.energy_breakdown()
    stored1 = model.stored_energy()
    losses = sum(v for k, v in breakdown.items() if k not in ("e_dc", "e_load"))
    balance = energy_balance(breakdown["e_dc"], losses, stored0, stored1, breakdown["e_load"],
                             float(np.sum(np.abs(out[:, L.Y_PDC])) * dt))
    fit = lever_arm_fit(params)
    signals = {name: out[:, i] for i, name in enumerate(L.OUTPUT_NAMES)}
    units = dict(zip(L.OUTPUT_NAMES, L.OUTPUT_UNITS))
    for i, (name, unit) in enumerate(zip(L.INPUT_NAMES, L.INPUT_UNITS)):
        signals["input_" + name] = inputs[:, i]
        units["input_" + name] = unit
    metadata = {
        "scenario": scenario.to_dict(), "scenario_name": scenario.name,
        "key_signals": list(scenario.key_signals),
        "level": model.level.name, "version": model.level.version,
        "states": len(model.level.states), "state_names": list(model.level.states),
        "step_rate_hz": model.step_rate_hz, "steps": n,
        "parameters": params.to_nested(), "parameter_source": str(params.source),
        "parameter_overrides": list(params.overrides),
        "status_counts": model.status_counts(),
        "energy_j": {**breakdown, "stored_start": stored0, "stored_end": stored1},
        "energy_balance_relative_error": balance, "wall_s": wall,
        "lever_arm_fit": {"max_relative_error": fit.max_relative_error,
                          "rms_error_m": fit.rms_error_m, "ratio": fit.lever_arm_ratio},
        "ironbird_version": __version__,
    }
    return Results(np.arange(n) * dt, signals, units, metadata)
