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
* dq current P-I with i_d = 0 (90 degree torque angle), decoupling and back-EMF feedforward from
  the anti-aliased speed and the nominal flux; conditional integration while the inverter's
  voltage limit is active (``current_integrate`` is called only when it is not).
* An engaged brake inhibits the drive: no torque demand, position and speed integrators reset.
"""

from ironbird.core import layout as L
from ironbird.core.jit import inline_kernel, kernel
from ironbird.core.physics.controller import biquad, first_order, pi_step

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


@kernel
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


@kernel
def voltage_demand(iq_cmd, int_iq, int_id, id_m, iq_m, w_fb, dq, kp_i, ff, p, psi, l_d, l_q):
    """dq voltage demand [V] of the current loop on scalar state: (v_d, v_q, error_d, error_q)."""
    e_q = iq_cmd - iq_m
    vq_c = kp_i * e_q + int_iq
    e_d = -id_m
    vd_c = kp_i * e_d + int_id if dq else 0.0
    if ff > 0.0:
        we_m = p * w_fb
        vq_c += we_m * (psi + l_d * id_m)
        if dq:
            vd_c -= we_m * l_q * iq_m
    return vd_c, vq_c, e_d, e_q


@kernel
def current_demand(e, e0, c, id_m, iq_m, w_fb, dq):
    """dq voltage demand [V] of the current loop: (v_d, v_q, error_d, error_q)."""
    return voltage_demand(
        e[e0 + E_IQ_CMD],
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


@kernel
def current_integrate(e, e0, c, e_d, e_q, dq):
    """Integrate the current-loop errors (call only while the voltage limit is not active)."""
    e[e0 + E_INT_IQ] += c[L.C_KII] * e_q * c[L.C_DT]
    if dq:
        e[e0 + E_INT_ID] += c[L.C_KII] * e_d * c[L.C_DT]
