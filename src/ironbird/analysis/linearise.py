"""A small-signal linear model of the actuator, built by hand from the parameter set (not from the
compiled step), analysed with python-control (``control``).

The operating point is the actuator at rest at a rod position x_r0 (surface angle beta0), no load,
zero speed and current, brake released.  There the model is linear except for what cannot be
linearised at rest (Coulomb and load-dependent screw friction, the pivot's Coulomb friction,
cogging, stick, quantisation, the current and speed limits, backlash), which it leaves out.  The
frequency response of the real-time model matches it where those are small against the signals
(docs/frequency-response.md shows where they are not).

Equations (SI; lead_k = lead / 2 pi; l_a the exact lever arm at beta0, dL/dbeta of the 3-bar
linkage L(beta) = sqrt(e^2 + r^2 - 2 e r cos(beta_n + beta)), l_a = e r sin(beta_n + beta) / L)::

    motor (q axis, i_d = 0):  L_q di/dt = v - R_e i - p psi w,       T_m = 1.5 p psi i
    rotor:                    J_e dw/dt = T_m - lead_k F,            d theta/dt = w
    rod:                      F = k_r (lead_k theta - l_a beta) + b_r (lead_k w - l_a nu)
    surface:                  J_s dnu/dt = l_a F - c_p nu - M,       d beta/dt = nu
    current loop (12 kHz):    v = [k_pi (i* - i) + k_ii/s (i* - i) + p psi w_fb] e^(-s dt/2)
    speed loop (1.5 kHz):     i* = [k_pw (w_ref - w_fb) + k_iw/s (w_ref - w_fb)] e^(-s T_w/2)
                              w_ref = w_cmd / (1 + s / w_sm)      (command smoothing, 100 Hz)
                              w_fb = H_aa(s) H_rdc(s) w           (anti-alias biquad, resolver)
    position loop (500 Hz):   w_cmd = k_x (x_sp - x_r) / lead_k e^(-s T_x/2)
    FCC setpoint (200 Hz):    x_sp = x_cmd e^(-s T_sp/2)

* R_e = R + R_c + (V_dc t_dead f_pwm + V_f) / i_band: the winding, the device on-resistance and
  the dead-time/device-drop voltage error, which near zero current acts as a resistance (its
  tanh(i / i_band) linearised; abc levels only).
* k_r, b_r: the rod compliance (kinematics.*) in series with the ball screw's axial compliance
  (hifi.screw_*; full level and above): k_r = 1/(1/k_t + 1/k_a), b_r = k_r^2 (b_t/k_t^2 + c_a/k_a^2),
  c_a = 2 zeta_a sqrt(k_a m_r m_n / (m_r + m_n)), m = J_e lead_k^-2 split by hifi.rotor_inertia_share.
* A sample-and-hold at period T is e^(-sT/2) sinc(wT/2) for the fundamental of a sinusoid; the
  model keeps the delay (third-order Pade) and drops the sinc (-0.14 dB at 20 Hz for the 200 Hz
  setpoint, less for the faster loops).  The discrete filters are their analog prototypes
  (Butterworth, 2nd order at controller.speed_filter_cutoff_hz; 1st order at
  controller.command_filter_cutoff_hz), the resolver-to-digital converter its type-II loop
  w_n^2 / (s^2 + 2 zeta w_n s + w_n^2).
* Below V9 the loops are continuous (no delays, no filters, w_fb = w); below V12 no resolver
  dynamics and no dead-time resistance; below full the rod compliance alone.

Conditions: ``closed`` (position loop closed), ``brake`` (brake engaged: rotor held, drive
inhibited; theta = w = 0), ``unpowered`` (current mode at 0 A, the current loop ideal: i = 0,
rotor free).  The position loop's open-loop transfer function (cut at the position error) gives
the Nyquist plot and the gain and phase margins (``control.stability_margins``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ironbird.core import layout as L

CONDITIONS = ("closed", "brake", "unpowered")
PADE_ORDER = 3


# ---- state-space blocks and their interconnection ---------------------------------------------------
@dataclass
class Block:
    """A linear block: dx/dt = A x + B u, y = C x + D u, with named inputs and outputs; each input
    is a weighted sum of signals (block outputs or external inputs): {signal: gain}."""

    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    d: np.ndarray
    inputs: list[dict[str, float]]
    outputs: list[str]


def _tf_block(num, den, source: dict[str, float], output: str) -> Block:
    from scipy.signal import tf2ss

    num = np.atleast_1d(np.asarray(num, dtype=float))
    den = np.atleast_1d(np.asarray(den, dtype=float))
    if den.size == 1:
        z = np.zeros((0, 0))
        return Block(
            z, np.zeros((0, 1)), np.zeros((1, 0)), np.array([[num[-1] / den[0]]]), [source], [output]
        )
    a, b, c, d = tf2ss(num, den)
    return Block(a, b, c, d, [source], [output])


def _gain(k: float, source: dict[str, float], output: str) -> Block:
    return _tf_block([k], [1.0], source, output)


def _delay(t: float, source: dict[str, float], output: str) -> Block:
    if t <= 0.0:
        return _gain(1.0, source, output)
    import control as ct

    num, den = ct.pade(t, PADE_ORDER)
    return _tf_block(num, den, source, output)


def connect(blocks: list[Block], ext: list[str], outs: list[str]):
    """The state space (A, B, C, D) from the external inputs ``ext`` to the signals ``outs``."""
    names = [o for blk in blocks for o in blk.outputs]
    if len(set(names)) != len(names):
        raise ValueError("connect: a signal is the output of two blocks")
    n_x = sum(blk.a.shape[0] for blk in blocks)
    n_u = sum(len(blk.inputs) for blk in blocks)
    n_y = len(names)
    A = np.zeros((n_x, n_x))
    B = np.zeros((n_x, n_u))
    C = np.zeros((n_y, n_x))
    D = np.zeros((n_y, n_u))
    K = np.zeros((n_u, n_y))  # block inputs from block outputs
    E = np.zeros((n_u, len(ext)))  # block inputs from external inputs
    ix = iu = iy = 0
    for blk in blocks:
        nx, nu, ny = blk.a.shape[0], len(blk.inputs), len(blk.outputs)
        A[ix : ix + nx, ix : ix + nx] = blk.a
        B[ix : ix + nx, iu : iu + nu] = blk.b
        C[iy : iy + ny, ix : ix + nx] = blk.c
        D[iy : iy + ny, iu : iu + nu] = blk.d
        for k, src in enumerate(blk.inputs):
            for sig, g in src.items():
                if sig in ext:
                    E[iu + k, ext.index(sig)] += g
                elif sig in names:
                    K[iu + k, names.index(sig)] += g
                else:
                    raise ValueError(f"connect: unknown signal {sig!r}")
        ix, iu, iy = ix + nx, iu + nu, iy + ny
    M = np.linalg.inv(np.eye(n_u) - K @ D)  # u = M (K C x + E w): the algebraic loops solved
    Bu = B @ M
    A_cl = A + Bu @ K @ C
    B_cl = Bu @ E
    Y = C + D @ M @ K @ C  # all block outputs
    YD = D @ M @ E
    sel = [names.index(o) for o in outs]
    return A_cl, B_cl, Y[sel], YD[sel]


# ---- the actuator --------------------------------------------------------------------------------------
def lever_arm(params, beta: float) -> float:
    """Exact lever arm dL/dbeta [m] of the 3-bar linkage at the surface angle beta [rad]."""
    e = params["kinematics.hinge_to_airframe_m"]
    r = params["kinematics.hinge_to_rod_end_m"]
    b0 = params["kinematics.neutral_angle_rad"]
    length = math.sqrt(e * e + r * r - 2.0 * e * r * math.cos(b0 + beta))
    return e * r * math.sin(b0 + beta) / length


def _series(k1: float, b1: float, k2: float, b2: float) -> tuple[float, float]:
    k = 1.0 / (1.0 / k1 + 1.0 / k2)
    return k, k * k * (b1 / k1**2 + b2 / k2**2)


@dataclass
class LinearModel:
    """The linearised actuator at one operating point: the parameters it was built from and the
    state spaces of each condition (``systems``: condition -> (A, B, C, D), inputs
    ``INPUTS``, outputs ``OUTPUTS``) and the position loop's open-loop transfer ``loop``."""

    params_used: dict
    systems: dict
    loop: tuple

    INPUTS = ("x_cmd", "m_h")
    OUTPUTS = ("x_r", "beta", "i")

    def response(self, condition: str, inp: str, out: str, f_hz) -> np.ndarray:
        """Complex frequency response of ``out`` over ``inp`` at the frequencies f_hz [Hz]."""
        a, b, c, d = self.systems[condition]
        i, o = self.INPUTS.index(inp), self.OUTPUTS.index(out)
        return _freqresp(a, b[:, [i]], c[[o]], d[o, i], f_hz)

    def loop_response(self, f_hz) -> np.ndarray:
        """The position loop's open-loop transfer L(j w) (cut at the position error)."""
        a, b, c, d = self.loop
        return _freqresp(a, b, c, d[0, 0], f_hz)

    def margins(self) -> dict:
        """Gain margin [dB] and its phase-crossover frequency [Hz], phase margin [deg] and its
        gain-crossover frequency [Hz], stability margin (least distance of L to -1), closed-loop
        poles' largest real part [1/s] (negative: stable), from ``control.stability_margins``."""
        import control as ct

        # on the frequency response (the loop's order, with the Pade delays, is too high for the
        # polynomial method): a dense grid from 0.01 Hz to 2 kHz
        f = np.logspace(-2, math.log10(2000.0), 4000)
        frd = ct.frd(self.loop_response(f), 2.0 * math.pi * f)
        gm, pm, sm, wpc, wgc, _wms = ct.stability_margins(frd)
        a_cl = self.systems["closed"][0]
        return {
            "gain_margin_db": float(20.0 * math.log10(gm)) if np.isfinite(gm) and gm > 0 else float("inf"),
            "phase_crossover_hz": float(wpc / (2.0 * math.pi)) if np.isfinite(wpc) else float("nan"),
            "phase_margin_deg": float(pm),
            "gain_crossover_hz": float(wgc / (2.0 * math.pi)) if np.isfinite(wgc) else float("nan"),
            "stability_margin": float(sm),
            "closed_loop_max_real_pole_per_s": float(np.max(np.linalg.eigvals(a_cl).real)),
        }


def _freqresp(a, b, c, d, f_hz) -> np.ndarray:
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    n = a.shape[0]
    out = np.empty(f.size, dtype=complex)
    for k, fk in enumerate(f):
        s = 2j * math.pi * fk
        out[k] = (c @ np.linalg.solve(s * np.eye(n) - a, b))[0, 0] + d if n else d
    return out


def dead_time_resistance(v_err: float, i_band: float, current_amplitude_a: float = 0.0) -> float:
    """Equivalent resistance [ohm] of the dead-time/device-drop voltage error v_err tanh(i / i_band):
    its slope v_err / i_band at zero current (the small-signal value), or, for a sinusoidal current
    of amplitude I > 0, its describing function (2 / (pi I)) int_0^pi v_err tanh(I sin(t) / i_band)
    sin(t) dt (the quasi-linear value at that amplitude, tending to 4 v_err / (pi I) for I >> i_band)."""
    if current_amplitude_a <= 0.0:
        return v_err / i_band
    t = np.linspace(0.0, math.pi, 2001)
    y = v_err * np.tanh(current_amplitude_a * np.sin(t) / i_band) * np.sin(t)
    integral = float(np.sum((y[1:] + y[:-1]) * 0.5 * np.diff(t)))
    return 2.0 / (math.pi * current_amplitude_a) * integral


def linearise(
    params, level: str = "full", rod_position_m: float = 0.0, current_amplitude_a: float = 0.0
) -> LinearModel:
    """The linear model of ``params`` at ``level`` around rest at ``rod_position_m``; with
    ``current_amplitude_a`` > 0 the dead-time resistance is its describing function at that
    q-current amplitude [A] (``dead_time_resistance``) instead of its slope at zero current."""
    from ironbird.sim.levels import get_level

    lev = get_level(level)
    flags = lev.flags
    g = params.__getitem__
    sampled = bool(flags[L.F_SAMPLED])
    abc = bool(flags[L.F_ABC])
    lead_k = g("screw.lead_m") / (2.0 * math.pi)
    # the surface angle at the operating point: x_s(beta) = L(beta) - L(0) = x_r0 (Newton, exact linkage)
    e, r, b0 = (
        g("kinematics.hinge_to_airframe_m"),
        g("kinematics.hinge_to_rod_end_m"),
        g("kinematics.neutral_angle_rad"),
    )

    def rod(beta: float) -> float:
        return math.sqrt(e * e + r * r - 2.0 * e * r * math.cos(b0 + beta))

    beta = 0.0
    for _ in range(50):
        beta -= (rod(beta) - rod(0.0) - rod_position_m) / lever_arm(params, beta)
    l_a = lever_arm(params, beta)
    p = g("motor.pole_pairs")
    psi = g("motor.flux_linkage_wb")
    lq = g("motor.q_inductance_h")
    k_t = 1.5 * p * psi
    r_e = g("motor.resistance_ohm") + g("inverter.conduction_resistance_ohm")
    if abc:
        v_err = g("supply.voltage_v") * g("inverter.dead_time_s") * g("inverter.pwm_frequency_hz")
        r_e += dead_time_resistance(
            v_err + g("inverter.device_drop_v"), g("inverter.sign_smoothing_current_a"), current_amplitude_a
        )
    j_e = g("motor.ema_inertia_kg_m2")
    j_s = g("surface.inertia_kg_m2")
    c_p = g("surface.pivot_viscous_nm_s_per_rad") if flags[L.F_STOPS] else 0.0
    k_r, b_r = g("kinematics.stiffness_n_per_m"), g("kinematics.damping_n_s_per_m")
    if flags[L.F_ELASTIC]:
        share = g("hifi.rotor_inertia_share")
        m_r, m_n = share * j_e / lead_k**2, (1.0 - share) * j_e / lead_k**2
        k_a = g("hifi.screw_stiffness_n_per_m")
        c_a = 2.0 * g("hifi.screw_damping_ratio") * math.sqrt(k_a * m_r * m_n / (m_r + m_n))
        k_r, b_r = _series(k_r, b_r, k_a, c_a)
    dt = 1.0 / g("controller.step_rate_hz")
    t_sp = 1.0 / g("controller.setpoint_rate_hz") if sampled else 0.0
    t_x = 1.0 / g("controller.position_loop_rate_hz") if sampled else 0.0
    t_w = 1.0 / g("controller.speed_loop_rate_hz") if sampled else 0.0
    t_i = dt if sampled else 0.0
    k_x = g("controller.position_gain_per_s")
    kp_w, ki_w = g("controller.speed_kp_a_s_per_rad"), g("controller.speed_ki_a_per_rad")
    kp_i, ki_i = g("controller.current_kp_v_per_a"), g("controller.current_ki_v_per_a_s")
    ff = 1.0 if g("controller.back_emf_feedforward") else 0.0
    used = {
        "rod_position_m": rod_position_m,
        "surface_angle_rad": beta,
        "lever_arm_m": l_a,
        "lead_k_m_per_rad": lead_k,
        "torque_constant_nm_per_a": k_t,
        "effective_resistance_ohm": r_e,
        "current_amplitude_a": current_amplitude_a,
        "rod_stiffness_n_per_m": k_r,
        "rod_damping_n_s_per_m": b_r,
        "setpoint_hold_s": t_sp,
        "position_hold_s": t_x,
        "speed_hold_s": t_w,
        "current_hold_s": t_i,
    }

    def mechanics(condition: str) -> Block:
        # states [i, theta, w, beta, nu]; inputs v, M; outputs i, w, x_r, beta
        a = np.zeros((5, 5))
        b = np.zeros((5, 2))
        powered = condition == "closed"
        held = condition == "brake"
        if powered:
            a[0, 0] = -r_e / lq
            a[0, 2] = -p * psi / lq
            b[0, 0] = 1.0 / lq
        # F = k_r (lead_k th - l_a be) + b_r (lead_k w - l_a nu)
        f_row = np.array([0.0, k_r * lead_k, b_r * lead_k, -k_r * l_a, -b_r * l_a])
        if not held:
            a[1, 2] = 1.0
            a[2] = -lead_k * f_row / j_e
            a[2, 0] += k_t / j_e if powered else 0.0
        else:
            f_row[1:3] = 0.0  # the rotor does not move
        a[3, 4] = 1.0
        a[4] = l_a * f_row / j_s
        a[4, 4] -= c_p / j_s
        b[4, 1] = -1.0 / j_s
        c = np.zeros((4, 5))
        c[0, 0], c[1, 2], c[2, 1], c[3, 3] = 1.0, 1.0, lead_k, 1.0
        return Block(a, b, c, np.zeros((4, 2)), [{"v": 1.0}, {"m_h": 1.0}], ["i", "w", "x_r", "beta"])

    def feedback_chain() -> list[Block]:
        """w -> w_fb: resolver-to-digital tracking loop (abc levels), anti-alias biquad (sampled)."""
        out = []
        src = "w"
        if abc:
            wn = 2.0 * math.pi * g("sensors.resolver_bandwidth_hz")
            z = g("sensors.resolver_damping_ratio")
            out.append(_tf_block([wn * wn], [1.0, 2.0 * z * wn, wn * wn], {src: 1.0}, "w_res"))
            src = "w_res"
        if sampled:
            wc = 2.0 * math.pi * g("controller.speed_filter_cutoff_hz")
            out.append(_tf_block([wc * wc], [1.0, math.sqrt(2.0) * wc, wc * wc], {src: 1.0}, "w_fb"))
        else:
            out.append(_gain(1.0, {src: 1.0}, "w_fb"))
        return out

    def drive(cut: bool) -> list[Block]:
        """Setpoint, position, speed and current loops (cut: the position feedback from ``x_fb``)."""
        blocks = [
            _delay(t_sp / 2.0, {"x_cmd": 1.0}, "x_sp"),
            _gain(k_x / lead_k, {"x_sp": 1.0, ("x_fb" if cut else "x_r"): -1.0}, "w_cmd0"),
            _delay(t_x / 2.0, {"w_cmd0": 1.0}, "w_cmd"),
        ]
        if sampled:
            ws = 2.0 * math.pi * g("controller.command_filter_cutoff_hz")
            blocks.append(_tf_block([ws], [1.0, ws], {"w_cmd": 1.0}, "w_ref"))
        else:
            blocks.append(_gain(1.0, {"w_cmd": 1.0}, "w_ref"))
        blocks += [
            _tf_block([kp_w, ki_w], [1.0, 0.0], {"w_ref": 1.0, "w_fb": -1.0}, "i_cmd0"),
            _delay(t_w / 2.0, {"i_cmd0": 1.0}, "i_cmd"),
            _tf_block([kp_i, ki_i], [1.0, 0.0], {"i_cmd": 1.0, "i": -1.0}, "v_pi"),
            _delay(t_i / 2.0, {"v_pi": 1.0, "w_fb": ff * p * psi}, "v"),
        ]
        return blocks

    systems = {}
    ext = ["x_cmd", "m_h"]
    outs = list(LinearModel.OUTPUTS)
    systems["closed"] = connect([mechanics("closed"), *feedback_chain(), *drive(False)], ext, outs)
    for cond in ("brake", "unpowered"):
        systems[cond] = connect([mechanics(cond), _gain(0.0, {"x_cmd": 1.0}, "v")], ext, outs)
    # the open loop: the position feedback cut (input x_fb, output x_r, sign so that L = -x_r/x_fb)
    a, b, c, d = connect(
        [mechanics("closed"), *feedback_chain(), *drive(True)], ["x_cmd", "m_h", "x_fb"], ["x_r"]
    )
    loop = (a, -b[:, [2]], c, -d[:, [2]])
    return LinearModel(used, systems, loop)


def quasi_linear_command(params, level: str, rod_position_m: float, amplitude_m: float, f_hz) -> np.ndarray:
    """x_r / x_cmd of the quasi-linear model at a command amplitude [m]: at each frequency the
    dead-time resistance is its describing function at the q-current amplitude the model itself
    predicts there (two fixed-point passes from the small-signal value)."""
    out = []
    for f in np.atleast_1d(np.asarray(f_hz, dtype=float)):
        i_amp = 0.0
        for _ in range(3):
            lm = linearise(params, level, rod_position_m, i_amp)
            i_amp = float(abs(lm.response("closed", "x_cmd", "i", [f])[0]) * amplitude_m)
        out.append(lm.response("closed", "x_cmd", "x_r", [f])[0])
    return np.array(out)
