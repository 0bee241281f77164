"""The paper's Table 2: time constants and periods of the EMA dynamics, from a parameter set.

Each row is expressed in seconds and as a ratio to the position closed-loop time constant
``tau_position_s`` (the one row that is not a parameter formula; it comes from a simulated small
step response, 63 % time).  Paper ratios are the 3-significant-figure values of Table 2.  Each
row is the quantity of the model as simulated: the winding's electric time constant of the
circuit L_q / (R + R_c) (the inverter's conduction resistance is in series), the thermal rows
the time constants of the coupled network (``thermal_time_constants``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

from ironbird.errors import InputError
from ironbird.params.paramset import ParameterSet


def thermal_time_constants(ps: ParameterSet) -> tuple[float, float, float]:
    """Time constants [s] of the thermal network as simulated (``core.physics.thermal``):
    the winding-housing pair is coupled through R_wh, so its two time constants are the
    eigenvalues of

        d/dt [T_w, T_h] = [[-g_wh/C_w, g_wh/C_w], [g_wh/C_h, -(g_wh + g_ha)/C_h]] [T_w, T_h]

    (g = 1/R), not the products C_w R_wh and C_h R_ha; the PDU node is on its own: C_p R_pa.
    Returns (fast: the winding, slow: the housing, the PDU)."""
    g_wh = 1.0 / ps["thermal.winding_to_housing_k_per_w"]
    g_ha = 1.0 / ps["thermal.housing_to_ambient_k_per_w"]
    c_w = ps["thermal.winding_capacitance_j_per_k"]
    c_h = ps["thermal.housing_capacitance_j_per_k"]
    a, b = g_wh / c_w, (g_wh + g_ha) / c_h
    # eigenvalues -l of [[-a, a], [g_wh/c_h, -b]]: l^2 - (a + b) l + a b - a g_wh/c_h = 0
    mean, det = 0.5 * (a + b), a * b - a * g_wh / c_h
    root = math.sqrt(mean * mean - det)
    return (
        1.0 / (mean + root),
        1.0 / (mean - root),
        ps["thermal.pdu_capacitance_j_per_k"] * ps["thermal.pdu_to_ambient_k_per_w"],
    )


def _mechanical_time_constant(ps: ParameterSet) -> float:
    """J_e R_m / K_m^2 of the DC-equivalent motor, K_m = 1.5 p psi, R_m = 1.5 R: J R / (1.5 p^2 psi^2) [s]."""
    p = ps["motor.pole_pairs"]
    psi = ps["motor.flux_linkage_wb"]
    return ps["motor.ema_inertia_kg_m2"] * ps["motor.resistance_ohm"] / (1.5 * p * p * psi * psi)


# (effect, paper ratio, source, seconds(ps, tau_position_s)) in the paper's order (slowest first)
TABLE2: tuple[tuple[str, float, str, Callable[[ParameterSet, float], float]], ...] = (
    (
        "Motor housing thermal time constant",
        8797.0,
        "parameters",
        lambda ps, t: thermal_time_constants(ps)[1],
    ),
    (
        "Power drive unit thermal time constant",
        5278.0,
        "parameters",
        lambda ps, t: thermal_time_constants(ps)[2],
    ),
    ("Motor winding thermal time constant", 88.0, "parameters", lambda ps, t: thermal_time_constants(ps)[0]),
    ("Position closed loop (time constant or equivalent first order)", 1.0, "simulation", lambda ps, t: t),
    (
        "Time constant of P-I speed controller",
        0.601,
        "parameters",
        lambda ps, t: ps["controller.speed_kp_a_s_per_rad"] / ps["controller.speed_ki_a_per_rad"],
    ),
    (
        "Mechanical time constant at motor Je*Rm/Km^2",
        0.327,
        "parameters",
        lambda ps, t: _mechanical_time_constant(ps),
    ),
    (
        "Motor electric period at max speed",
        0.320,
        "parameters",
        lambda ps, t: 2.0 * math.pi / (ps["motor.pole_pairs"] * ps["motor.max_speed_rad_s"]),
    ),
    (
        "Sampling of position setpoint from FCC",
        0.220,
        "parameters",
        lambda ps, t: 1.0 / ps["controller.setpoint_rate_hz"],
    ),
    (
        "Time constant of P-I current controller",
        0.123,
        "parameters",
        lambda ps, t: ps["controller.current_kp_v_per_a"] / ps["controller.current_ki_v_per_a_s"],
    ),
    (
        "Electric time constant of motor windings",
        0.096,
        "parameters",  # the circuit simulated
        lambda ps, t: (
            ps["motor.q_inductance_h"]
            / (ps["motor.resistance_ohm"] + ps["inverter.conduction_resistance_ohm"])
        ),
    ),
    (
        "Sampling period of the position control loop",
        0.088,
        "parameters",
        lambda ps, t: 1.0 / ps["controller.position_loop_rate_hz"],
    ),
    (
        "Sampling period of the speed control loop",
        0.029,
        "parameters",
        lambda ps, t: 1.0 / ps["controller.speed_loop_rate_hz"],
    ),
    (
        "Period of cogging torque at max motor speed",
        0.027,
        "parameters",
        lambda ps, t: 2.0 * math.pi / (ps["motor.cogging_periods_per_rev"] * ps["motor.max_speed_rad_s"]),
    ),
    (
        "Period of the excitation carrier for the rod LVDT position sensor",
        0.022,
        "hardware",
        lambda ps, t: 1.0 / ps["sensors.lvdt_carrier_frequency_hz"],
    ),
    (
        "Sampling period of the current control loop",
        3.65e-3,
        "parameters",
        lambda ps, t: 1.0 / ps["controller.step_rate_hz"],
    ),
    (
        "Sampling period of the duty cycle driving the inverter",
        7.35e-6,
        "hardware",
        lambda ps, t: ps["inverter.pwm_timer_resolution_s"],
    ),
)


def table2_rows(ps: ParameterSet, tau_position_s: float) -> list[dict]:
    """The 16 rows of Table 2 for ``ps``, in the paper's order.

    ``tau_position_s`` [s]: position closed-loop time constant (simulated 63 % time of a small step).
    Each row: ``{"effect", "seconds", "ratio" (= seconds / tau_position_s), "paper_ratio",
    "source" ("parameters" | "simulation" | "hardware")}``.
    """
    if (
        isinstance(tau_position_s, bool)
        or not isinstance(tau_position_s, (int, float))
        or not math.isfinite(tau_position_s)
        or tau_position_s <= 0.0
    ):
        raise InputError(
            "table2_rows",
            "tau_position_s",
            "must be a positive finite number",
            value=tau_position_s,
            unit="s",
            allowed="> 0",
        )
    tau = float(tau_position_s)
    rows = []
    for effect, paper_ratio, source, seconds in TABLE2:
        s = float(seconds(ps, tau))
        rows.append(
            {"effect": effect, "seconds": s, "ratio": s / tau, "paper_ratio": paper_ratio, "source": source}
        )
    return rows


def format_table2(rows: list[dict]) -> str:
    """Markdown table of :func:`table2_rows` output, with the deviation from the paper ratio."""
    lines = [
        "| effect (Table 2) | seconds | ratio | paper ratio | deviation | from |",
        "|---|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        dev = 100.0 * (r["ratio"] / r["paper_ratio"] - 1.0)
        lines.append(
            f"| {r['effect']} | {r['seconds']:.4g} | {r['ratio']:.4g} | {r['paper_ratio']:g} "
            f"| {dev:+.1f} % | {r['source']} |"
        )
    return "\n".join(lines) + "\n"
