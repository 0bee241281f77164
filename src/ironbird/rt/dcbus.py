"""The rig's DC network in use: the simultaneous reversal of every EMA, and the rig energy balance.

``reversal(rig)`` runs a rig with a ``[dc_network]`` (default ``half_wing_dc``) offline, step by
step on the rig's kernel, through the scenario

    0 .. t_hold            every EMA holds rod_position_m + command_amplitude_m (a step command
                           at t = 0 it reaches and settles on), each with its constant hinge
                           moment hinge_moment_amplitude_nm
    t_hold .. t_end        every EMA at once is commanded to rod_position_m - command_amplitude_m

and records, every step, the bus voltage, the source current and power, the chopper power and the
total DC power of the EMAs.  The report gives the peak power drawn and regenerated, the bus sag
and rise, the regenerated energy and where it went (chopper, capacitor, feeders), and the rig
energy balance ``E_source = sum E_dc,actuators + E_feeders + E_chopper + dE_capacitor``.
"""

from __future__ import annotations

import math

import numpy as np

from ironbird.core import layout as L
from ironbird.core.physics import dc_network as DC
from ironbird.errors import InputError


def energy_balance(rt, e_dc0: np.ndarray) -> dict:
    """Rig-level energies of a runtime with a DC network since its ``reset_network`` (``e_dc0``:
    every EMA's ``e_dc`` state then).  The actuators' side is read from their own ``e_dc`` states,
    the network's from its accumulators; ``residual`` = source - (actuators + feeders + chopper
    + capacitor change), relative to the source energy throughput (``throughput``)."""
    s = rt.net_s
    e_act = float(np.sum(rt.batch.X[:, L.S_E_DC] - e_dc0))
    e_cap = 0.5 * rt.net_p[DC.NP_C] * s[DC.NS_V] ** 2 - s[DC.NS_E_CAP0]
    out = {
        "source_j": float(s[DC.NS_E_SRC]),
        "actuators_dc_j": e_act,
        "feeders_j": float(s[DC.NS_E_FEED]),
        "chopper_j": float(s[DC.NS_E_CH]),
        "capacitor_change_j": float(e_cap),
        "source_resistance_j": float(s[DC.NS_E_RS]),
        "source_emf_j": float(s[DC.NS_E_EMF]),
        "regenerated_j": float(s[DC.NS_E_REGEN]),
        "network_load_j": float(s[DC.NS_E_LOAD]),
    }
    rhs = e_act + out["feeders_j"] + out["chopper_j"] + e_cap
    out["residual_j"] = out["source_j"] - rhs
    scale = max(abs(out["source_j"]), e_act + out["regenerated_j"], 1e-300)
    out["residual_relative"] = out["residual_j"] / scale
    return out


def reversal(
    rig="half_wing_dc",
    t_hold_s: float = 0.6,
    t_end_s: float = 1.2,
    kernel: str = "lanes",
    progress=None,
) -> dict:
    """Run the simultaneous reversal (module text); returns the figures and the step records."""
    from ironbird.rt.rig import Rig, load_rig

    if not isinstance(rig, Rig):
        rig = load_rig(rig)
    if rig.dc_network is None:
        raise InputError(
            rig.source, "dc_network", "the reversal needs a rig with a [dc_network] section", value=None
        )
    if not (0.0 < t_hold_s < t_end_s <= 60.0):
        raise InputError(
            "reversal",
            "t_hold_s/t_end_s",
            "need 0 < t_hold_s < t_end_s <= 60",
            value=(t_hold_s, t_end_s),
            unit="s",
        )
    rt = rig.build(kernel=kernel)
    rt.drive = False
    b = rt.batch
    n_act = len(b)
    x0 = rt.man[:, 0].copy()
    amp = rt.man[:, 1].copy()
    load = rt.man[:, 2].copy()
    b.U[:, L.IN_POSITION_CMD] = x0 + amp
    b.U[:, L.IN_HINGE_MOMENT] = load
    rt.servos.U[:, :] = 0.0
    rt.servos.U[:, 0] = rt.sman[:, 0]
    rt.load_lanes()
    rt.reset_network()
    e_dc0 = b.X[:, L.S_E_DC].copy()
    dt = rt.dt
    spf = rt.steps_per_frame
    n_hold = int(round(t_hold_s / dt / spf)) * spf  # the reversal at a frame boundary
    n_total = int(round(t_end_s / dt / spf)) * spf
    rec = np.zeros((n_total, 6))
    cols = [DC.NY_V, DC.NY_IS, DC.NY_PS, DC.NY_PCH, DC.NY_PLOAD, DC.NY_ILOAD]
    for f in range(n_total // spf):
        k = f * spf
        if k == n_hold:
            b.U[:, L.IN_POSITION_CMD] = x0 - amp
        rt.frame(k * dt)
        rec[k : k + spf] = rt.net_rec[:, cols]
        if progress is not None and f % 100 == 0:
            progress.write(f"[dc-reversal] {k * dt:.2f}/{t_end_s:.2f} s, bus {rt.net_y[DC.NY_V]:.1f} V\n")
    t = np.arange(n_total) * dt
    net = rig.dc_network
    after = slice(n_hold, n_total)
    v = rec[:, 0]
    p_load = rec[:, 4]
    s = rt.net_s
    bal = energy_balance(rt, e_dc0)
    regen_after = float(np.sum(np.clip(-p_load[after], 0.0, None)) * dt)
    out = {
        "rig": rig.name,
        "actuators": n_act,
        "kernel": kernel,
        "t_hold_s": n_hold * dt,
        "t_end_s": n_total * dt,
        "source_voltage_v": net.source_voltage_v,
        "peak_power_w": float(p_load.max()),
        "peak_power_after_reversal_w": float(p_load[after].max()),
        "peak_regenerated_power_w": float(max(0.0, -p_load.min())),
        "peak_source_current_a": float(rec[:, 1].max()),
        "peak_source_power_w": float(s[DC.NS_P_SRC_MAX]),
        "peak_chopper_power_w": float(rec[:, 3].max()),
        "min_bus_voltage_v": float(v.min()),
        "max_bus_voltage_v": float(v.max()),
        "bus_sag_v": float(net.source_voltage_v - v.min()),
        "bus_rise_v": float(v.max() - net.source_voltage_v),
        "regenerated_energy_j": bal["regenerated_j"],
        "regenerated_energy_after_reversal_j": regen_after,
        "chopper_energy_j": bal["chopper_j"],
        "source_limited_steps": int(s[DC.NS_LIMIT_STEPS]),
        "source_blocking_steps": int(s[DC.NS_SINK_STEPS]),
        "chopper_on_steps": int(s[DC.NS_CH_STEPS]),
        "floor_steps": int(s[DC.NS_FLOOR_STEPS]),
        "energy_balance": bal,
        "final_rod_position_m": b.Y[:, L.Y_XR].tolist(),
        "commanded_final_m": (x0 - amp).tolist(),
        "t": t,
        "bus_voltage_v": v,
        "source_current_a": rec[:, 1],
        "source_power_w": rec[:, 2],
        "chopper_power_w": rec[:, 3],
        "actuator_power_w": p_load,
    }
    return out


def format_reversal(r: dict) -> str:
    bal = r["energy_balance"]
    return "\n".join(
        [
            f"rig {r['rig']}: {r['actuators']} EMAs reverse at once at t = {r['t_hold_s']:g} s "
            f"(kernel {r['kernel']}, {r['t_end_s']:g} s at 12 kHz)",
            f"  peak power drawn {r['peak_power_w'] / 1e3:.2f} kW (after the reversal "
            f"{r['peak_power_after_reversal_w'] / 1e3:.2f} kW), peak regenerated "
            f"{r['peak_regenerated_power_w'] / 1e3:.2f} kW",
            f"  bus: {r['source_voltage_v']:g} V source, min {r['min_bus_voltage_v']:.2f} V "
            f"(sag {r['bus_sag_v']:.2f} V), max {r['max_bus_voltage_v']:.2f} V "
            f"(rise {r['bus_rise_v']:.2f} V)",
            f"  source: peak {r['peak_source_current_a']:.1f} A, {r['peak_source_power_w'] / 1e3:.2f} kW, "
            f"{r['source_limited_steps']} steps at its current limit, {r['source_blocking_steps']} "
            "steps at its lowest current (blocking regeneration)",
            f"  regenerated {r['regenerated_energy_j']:.2f} J "
            f"({r['regenerated_energy_after_reversal_j']:.2f} J after the reversal); chopper "
            f"{r['chopper_energy_j']:.2f} J, peak {r['peak_chopper_power_w']:.0f} W, "
            f"on for {r['chopper_on_steps']} steps",
            f"  energy balance: source {bal['source_j']:.3f} J = actuators {bal['actuators_dc_j']:.3f} + "
            f"feeders {bal['feeders_j']:.3f} + chopper {bal['chopper_j']:.3f} + capacitor "
            f"{bal['capacitor_change_j']:+.3f} J; residual {bal['residual_j']:+.4f} J "
            f"({bal['residual_relative'] * 100:+.4f} %)",
        ]
    )


def plot_reversal(r: dict, path: str) -> str:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = r["t"]
    fig, ax = plt.subplots(4, 1, figsize=(8, 9), sharex=True)
    ax[0].plot(t, r["bus_voltage_v"], lw=0.8)
    ax[0].axhline(r["source_voltage_v"], color="0.6", lw=0.6, ls="--")
    ax[0].set_ylabel("bus voltage [V]")
    ax[1].plot(t, r["source_current_a"], lw=0.8, color="C1")
    ax[1].set_ylabel("source current [A]")
    ax[2].plot(t, r["chopper_power_w"] / 1e3, lw=0.8, color="C3")
    ax[2].set_ylabel("chopper power [kW]")
    ax[3].plot(t, r["actuator_power_w"] / 1e3, lw=0.8, color="C2")
    ax[3].axhline(0.0, color="0.6", lw=0.6)
    ax[3].set_ylabel("sum of EMA DC power [kW]")
    ax[3].set_xlabel("time [s]")
    for a in ax:
        a.axvline(r["t_hold_s"], color="0.7", lw=0.6, ls=":")
        a.grid(alpha=0.3)
    fig.suptitle(
        f"{r['rig']}: {r['actuators']} EMAs reverse at once at t = {r['t_hold_s']:g} s "
        f"(sag {r['bus_sag_v']:.1f} V, rise {r['bus_rise_v']:.1f} V, "
        f"regenerated {r['regenerated_energy_j']:.1f} J)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def reversal_json(r: dict) -> dict:
    return {
        k: v
        for k, v in r.items()
        if not isinstance(v, np.ndarray) and not (isinstance(v, float) and math.isnan(v))
    }
