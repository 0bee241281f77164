"""The digital EACU: position -> speed -> current cascade (sections 3.2, 3.4, 5.4; Table 5 V9).

One implementation for every model that contains the controller: the real-time step
(``core.step``) and the high-fidelity model (``ironbird.hifi``) call these functions, each on
its own state arrays.  The controller's float state is a block of ``N_E`` consecutive entries of
an array starting at ``e0`` (order: ``E_*``), its sampling countdowns a block of three integers
starting at ``k0`` (order: ``EK_*``).

* FCC setpoint sampled every n_sp steps (200 Hz), position loop every n_pos (500 Hz), speed loop
  every n_spd (1.5 kHz), current loop every step; ``sampled`` False runs every loop every step
  on the unfiltered speed (the continuous P-I of the reference model, V1-V8).
* Position P(-I): rod speed demand from the position error, limited to the speed limit.
* Speed P-I behind the discrete anti-aliasing biquad (run every step on the measured speed) and
  the first-order smoothing filter on the speed command; output the q-current demand.
* dq current P-I with i_d = 0 (90 degree torque angle) below the field-weakening speed and the
  field-weakening i_d < 0 above it (``field_weakening``), decoupling and back-EMF feedforward from
  the anti-aliased speed and the nominal flux; then the hard current limit (``current_limit``), which
  predicts the current of the step from the measured speed of the sample (the back-EMF the motor
  has now: the anti-aliased speed lags it by about a millisecond, which is what made the current
  overshoot its limit when an endstop stops the rotor in one step); conditional integration while
  the current limit or the inverter's voltage limit is active (``current_integrate`` is called only
  when neither is).
* An engaged brake inhibits the drive: no torque demand, position and speed integrators reset.
"""

import math

from ironbird.core import layout as L
from ironbird.core.jit import inline_kernel, kernel
from ironbird.core.physics.controller import biquad, first_order, pi_step
from ironbird.core.trig import sincos

(E_INT_POS, E_INT_SPD, E_INT_IQ, E_INT_ID, E_AA1, E_AA2, E_SM1, E_POS_SP, E_SPD_CMD, E_SPD_REF, E_IQ_CMD) = (
    range(11)
)
N_E = 11
EK_SP, EK_POS, EK_SPD = 0, 1, 2


@kernel
def countdown(count, period):
    """A sampling countdown: (tick this step, count after the step); reloads ``period`` on a tick."""
    tick = count <= 0
    if tick:
        count = period
    return tick, count - 1


@kernel
def sample_clock(e, e0, ks, k0, c, position_cmd, sampled):
    """Sample the FCC setpoint and tell which loops run this step: (position tick, speed tick)."""
    if not sampled:
        e[e0 + E_POS_SP] = position_cmd
        return True, True
    sp_tick, ks[k0 + EK_SP] = countdown(ks[k0 + EK_SP], int(c[L.C_NSP]))
    if sp_tick:
        e[e0 + E_POS_SP] = position_cmd
    pos_tick, ks[k0 + EK_POS] = countdown(ks[k0 + EK_POS], int(c[L.C_NPOS]))
    spd_tick, ks[k0 + EK_SPD] = countdown(ks[k0 + EK_SPD], int(c[L.C_NSPD]))
    return pos_tick, spd_tick


@kernel
def speed_feedback(e, e0, c, w_meas, sampled):
    """Anti-aliased speed feedback [rad/s] (the measured speed itself when not sampled)."""
    if not sampled:
        return w_meas
    w_fb, e[e0 + E_AA1], e[e0 + E_AA2] = biquad(
        w_meas,
        e[e0 + E_AA1],
        e[e0 + E_AA2],
        c[L.C_AA_B0],
        c[L.C_AA_B1],
        c[L.C_AA_B2],
        c[L.C_AA_A1],
        c[L.C_AA_A2],
    )
    return w_fb


@inline_kernel
def cascade_update(
    int_pos,
    int_spd,
    sm1,
    pos_sp,
    spd_cmd,
    spd_ref,
    iq_cmd,
    position_mode,
    current_mode,
    brake,
    sampled,
    pos_tick,
    spd_tick,
    speed_cmd,
    current_cmd,
    x_meas,
    w_fb,
    w_lim,
    i_lim,
    lead_k,
    k_x,
    ki_x,
    dt_pos,
    kp_w,
    ki_w,
    dt_spd,
    sm_b0,
    sm_b1,
    sm_a1,
):
    """Position and speed loops on scalar state (speed mode when neither position_mode nor
    current_mode): returns the new
    (int_pos, int_spd, sm1, spd_cmd, spd_ref, iq_cmd, speed loop saturated)."""
    isat = False
    if brake:
        int_pos = 0.0
        int_spd = 0.0
        spd_cmd = 0.0
        iq_cmd = 0.0
    elif current_mode:
        iq_cmd = min(max(current_cmd, -i_lim), i_lim)
    else:
        if position_mode:
            if pos_tick:
                v_cmd, int_pos, _ = pi_step(pos_sp - x_meas, int_pos, k_x, ki_x, dt_pos, w_lim * lead_k)
                spd_cmd = v_cmd / lead_k
        else:
            spd_cmd = min(max(speed_cmd, -w_lim), w_lim)
        if spd_tick:
            spd_ref = spd_cmd
            if sampled:
                spd_ref, sm1 = first_order(spd_ref, sm1, sm_b0, sm_b1, sm_a1)
            iq_cmd, int_spd, isat = pi_step(spd_ref - w_fb, int_spd, kp_w, ki_w, dt_spd, i_lim)
    return int_pos, int_spd, sm1, spd_cmd, spd_ref, iq_cmd, isat


@inline_kernel
def cascade(e, e0, c, mode, brake, sampled, pos_tick, spd_tick, speed_cmd, current_cmd, x_meas, w_fb):
    """Position and speed loops: update the held q-current demand. Returns True when the speed
    loop ran with its output saturated."""
    (
        e[e0 + E_INT_POS],
        e[e0 + E_INT_SPD],
        e[e0 + E_SM1],
        e[e0 + E_SPD_CMD],
        e[e0 + E_SPD_REF],
        e[e0 + E_IQ_CMD],
        isat,
    ) = cascade_update(
        e[e0 + E_INT_POS],
        e[e0 + E_INT_SPD],
        e[e0 + E_SM1],
        e[e0 + E_POS_SP],
        e[e0 + E_SPD_CMD],
        e[e0 + E_SPD_REF],
        e[e0 + E_IQ_CMD],
        mode == L.MODE_POSITION,
        mode == L.MODE_CURRENT,
        brake,
        sampled,
        pos_tick,
        spd_tick,
        speed_cmd,
        current_cmd,
        x_meas,
        w_fb,
        c[L.C_WLIM],
        c[L.C_ILIM],
        c[L.C_LEADK],
        c[L.C_KX],
        c[L.C_KIX],
        c[L.C_DTPOS],
        c[L.C_KPW],
        c[L.C_KIW],
        c[L.C_DTSPD],
        c[L.C_SM_B0],
        c[L.C_SM_B1],
        c[L.C_SM_A1],
    )
    return isat


@inline_kernel
def field_weakening(iq_cmd, w_fb, dq, i_max, v_fw, r, l_d, l_q, psi, p):
    """Current references (i_d*, i_q*) [A] of the current loop: i_d* = 0 (90 degree torque angle)
    while the steady-state voltage of (0, iq_cmd) at the speed w_fb [rad/s] fits in v_fw [V]
    (controller.field_weakening_voltage_share of the voltage limit); above that speed the least
    negative i_d* that brings it back to v_fw (field weakening), with |i_d*| <= i_max and
    |i_q*| <= sqrt(i_max^2 - i_d*^2) so that the current vector stays within the drive's limit.

    Steady state of the nominal dq equations (R = R + R_c, X_d = w_e L_d, X_q = w_e L_q,
    w_e = p w_fb):  v_d = R i_d - X_q i_q,  v_q = R i_q + X_d i_d + w_e psi,  so
    |v|^2 = v_fw^2 is  a i_d^2 + 2 b i_d + c = 0  with  a = R^2 + X_d^2,
    b = X_d (R i_q + w_e psi) - R X_q i_q,  c = (X_q i_q)^2 + (R i_q + w_e psi)^2 - v_fw^2.
    No real root (no i_d reaches v_fw with this i_q): i_d* = -b / a, the i_d of least voltage."""
    if not dq:
        return 0.0, iq_cmd
    we = p * w_fb
    xd = we * l_d
    xq = we * l_q
    e_q = r * iq_cmd + we * psi
    c = xq * xq * iq_cmd * iq_cmd + e_q * e_q - v_fw * v_fw
    if c <= 0.0:
        return 0.0, iq_cmd
    a = r * r + xd * xd
    b = xd * e_q - r * xq * iq_cmd
    disc = b * b - a * c
    i_d = (math.sqrt(disc) - b) / a if disc >= 0.0 else -b / a
    i_d = min(max(i_d, -i_max), 0.0)
    iq_max = math.sqrt(i_max * i_max - i_d * i_d)
    return i_d, min(max(iq_cmd, -iq_max), iq_max)


@inline_kernel
def voltage_demand(id_ref, iq_ref, int_iq, int_id, id_m, iq_m, w_fb, dq, kp_i, ff, p, psi, l_d, l_q):
    """dq voltage demand [V] of the current loop on scalar state: (v_d, v_q, error_d, error_q);
    w_fb [rad/s] the anti-aliased speed of the speed loop (back-EMF feedforward)."""
    e_q = iq_ref - iq_m
    vq_c = kp_i * e_q + int_iq
    e_d = id_ref - id_m
    vd_c = kp_i * e_d + int_id if dq else 0.0
    if ff > 0.0:
        we_m = p * w_fb
        vq_c += we_m * (psi + l_d * id_m)
        if dq:
            vd_c -= we_m * l_q * iq_m
    return vd_c, vq_c, e_d, e_q


@inline_kernel
def current_limit(
    vd_c, vq_c, id_m, iq_m, w_m, dq, i_max, v_max, r, l_d, l_q, inv_ld, inv_lq, psi, p, dt, hold
):
    """The drive's hard current limit, aware of the voltage limit.  Returns (v_d, v_q, limited).

    The voltage demand v* = (vd_c, vq_c) [V] is kept if the currents it predicts for the end of
    the step stay within |i_dq| <= i_max [A].  Prediction: one forward-Euler step dt [s] of the
    nominal dq equations (R = R + R_c [ohm], L_d, L_q [H], magnet flux psi [Wb], p pole pairs) from
    the measured currents i_m = (id_m, iq_m) [A] and speed w_m [rad/s]:

        i_1(v) = f + G v,   f = i_m + dt (A(p w_m) i_m - [0, p w_m psi / L_q]),
        G = dt diag(1/L_d, 1/L_q).

    Otherwise the target is a = i_max i_1(v*) / |i_1(v*)| (the same direction, on the limit
    circle), reached by v_a = G^-1 (a - f) if |v_a| <= v_max.  If the voltage limit v_max [V] cuts
    v_a: with the zero-current voltage v_0 = -G^-1 f inside the circle, the largest k in [0, 1]
    with |G^-1 (k a - f)| = v_max (the current stays in the demanded direction, below the limit);
    with v_0 outside (back-driven above the voltage-limited speed), v_max along v_0, the voltage
    of least current: the limit holds if any voltage can hold it (docs/model.md); with ``hold``
    (a PDU that holds the phase voltages over the step, ``inverter.stator_hold``) that voltage
    leads by p w_m dt / 2, so that its mean over the step is the one of least current.  The
    DC-equivalent motor (not dq) predicts i_q alone."""
    we = p * w_m
    gd = dt * inv_ld
    gq = dt * inv_lq
    fd = id_m + gd * (we * l_q * iq_m - r * id_m) if dq else 0.0
    fq = iq_m - gq * (r * iq_m + we * (l_d * id_m + psi))
    pd = fd + gd * vd_c if dq else 0.0
    pq = fq + gq * vq_c
    m2 = pd * pd + pq * pq
    if m2 <= i_max * i_max:
        return vd_c, vq_c, False
    k = i_max / math.sqrt(m2)
    ad = k * pd * l_d / dt
    aq = k * pq * l_q / dt
    f_d = fd * l_d / dt
    f_q = fq * l_q / dt
    v_d = ad - f_d
    v_q = aq - f_q
    v2 = v_max * v_max
    if v_d * v_d + v_q * v_q > v2:
        f2 = f_d * f_d + f_q * f_q
        if f2 > v2:
            if abs(we) * psi > v_max:
                # past the voltage-limited speed: the voltage of least steady-state current,
                # v_max against the back-EMF (|i_ss| = |v - j w_e psi| / |Z| is least there)
                v_d = 0.0
                v_q = v_max if we >= 0.0 else -v_max
                if hold:  # lead the stator-frame hold's lag of p w_m dt / 2
                    sn, cs = sincos(0.5 * we * dt)
                    v_d = -sn * v_q
                    v_q = cs * v_q
            else:
                # the voltage of least current at the end of the step
                s = v_max / math.sqrt(f2)
                v_d = -s * f_d
                v_q = -s * f_q
        else:
            a2 = ad * ad + aq * aq
            af = ad * f_d + aq * f_q
            k = (af + math.sqrt(max(af * af - a2 * (f2 - v2), 0.0))) / a2
            v_d = k * ad - f_d
            v_q = k * aq - f_q
    return v_d, v_q, True


@inline_kernel
def current_demand(e, e0, c, id_m, iq_m, w_fb, dq):
    """dq voltage demand [V] of the current loop: (v_d, v_q, error_d, error_q)."""
    id_ref, iq_ref = field_weakening(
        e[e0 + E_IQ_CMD],
        w_fb,
        dq,
        c[L.C_ILIM],
        c[L.C_VFW],
        c[L.C_R] + c[L.C_RC],
        c[L.C_LD],
        c[L.C_LQ],
        c[L.C_PSI],
        c[L.C_P],
    )
    return voltage_demand(
        id_ref,
        iq_ref,
        e[e0 + E_INT_IQ],
        e[e0 + E_INT_ID],
        id_m,
        iq_m,
        w_fb,
        dq,
        c[L.C_KPI],
        c[L.C_FF],
        c[L.C_P],
        c[L.C_PSI],
        c[L.C_LD],
        c[L.C_LQ],
    )


@inline_kernel
def limit_current(c, vd_c, vq_c, id_m, iq_m, w_m, dq, hold):
    """``current_limit`` with the drive's limit (controller.current_limit_a) and the nominal
    machine of the coefficient vector c."""
    return current_limit(
        vd_c,
        vq_c,
        id_m,
        iq_m,
        w_m,
        dq,
        c[L.C_ILIM],
        c[L.C_VMAX],
        c[L.C_R] + c[L.C_RC],
        c[L.C_LD],
        c[L.C_LQ],
        c[L.C_INV_LD],
        c[L.C_INV_LQ],
        c[L.C_PSI],
        c[L.C_P],
        c[L.C_DT],
        hold,
    )


@kernel
def current_integrate(e, e0, c, e_d, e_q, dq):
    """Integrate the current-loop errors (call only while the voltage limit is not active)."""
    e[e0 + E_INT_IQ] += c[L.C_KII] * e_q * c[L.C_DT]
    if dq:
        e[e0 + E_INT_ID] += c[L.C_KII] * e_d * c[L.C_DT]
