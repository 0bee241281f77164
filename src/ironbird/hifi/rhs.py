"""The assembled continuous right-hand side dy/dt = f(y; held inputs), its finite-difference
Jacobian and the stored energy, compiled with numba.

Reading order follows the power flow: inverter (dead time) -> abc motor (star point, back-EMF,
thermal resistance) -> rotor (cogging, brake, shaft load) -> screw compliance -> nut (friction,
elastic endstops) -> rod -> structure / rod-end dead band (massless pin node) -> exact 3-bar
linkage -> surface (pivot friction, elastic surface endstops, loading actuator) -> sensors ->
thermal -> energy.  ``aux`` receives the algebraic signals for recording.

Energy: the integrator states take the powers exactly (at the solver tolerance), so

    E_dc = copper + conduction + iron + screw friction + screw damping + brake + pivot
           + structural damping + endstop damping + (stored(end) - stored(start)) + W_load

where stored = kinetic (rotor, nut side, surface) + magnetic 0.5 sum L_k i_k^2 + elastic (screw
compliance, structure, rod-end contact, endstops) + cogging potential.  W_load is the work done on
the shaft load, the hinge moment and the speed-imposing rig.
"""

import math

import numpy as np

from ironbird.core import layout as L
from ironbird.core.jit import python_error_kernel
from ironbird.hifi import layout as H
from ironbird.hifi.contact import dead_band, endstop, ramp
from ironbird.hifi.faults import open_switch_voltages, short_growth_rate, wear_rate
from ironbird.hifi.inverter import current_magnitude, dead_time_error
from ironbird.hifi.kinematics import linkage
from ironbird.hifi.loading import loader_derivatives
from ironbird.hifi.motor import electromagnetic_torque, emf_shapes, star_derivatives, winding_resistance
from ironbird.hifi.screw import brake_torque, compliance_torque, screw_friction
from ironbird.hifi.sensors import resolver_rates
from ironbird.hifi.thermal import lubricant_viscosity_ratio, thermal_derivatives

(
    A_TEM,
    A_TF,
    A_FMODE,
    A_FROD,
    A_LA,
    A_XR,
    A_XS,
    A_PDC,
    A_PFE,
    A_PCU,
    A_PCOND,
    A_VA,
    A_VB,
    A_VC,
    A_VN,
    A_DVA,
    A_FSTOP,
    A_CSTOP,
    A_CSURF,
    A_TBRAKE,
    A_RA,
    A_MAPP,
    A_TSP,
    A_PRIG,
    A_PF,
) = range(25)
N_A = 25


@python_error_kernel
def evaluate(y, c, h, q, dy, aux):
    """Fill dy with dy/dt and aux with the algebraic signals at state y, held inputs q."""
    i_a = y[H.Y_IA]
    i_b = y[H.Y_IB]
    i_c = y[H.Y_IC]
    phi = y[H.Y_PHI]
    w = y[H.Y_W]
    th_n = y[H.Y_THN]
    w_n = y[H.Y_WN]
    th = th_n + phi
    beta = y[H.Y_BETA]
    ws = y[H.Y_WS]
    p = c[L.C_P]
    # thermal feedback (core.physics.thermal): flux linkage at the magnet temperature
    psi = c[L.C_PSI] * (1.0 - q[H.Q_MAGDEG]) * (1.0 + c[L.C_ALPHA_BR] * (y[H.Y_TMAG] - c[L.C_TREF]))
    eff = 1.0 - q[H.Q_EFFLOSS]
    lead_k = c[L.C_LEADK]

    # ---- inverter and abc motor (EMSE flux scales, MBDO open leg, EMTTS shorted section) -------
    s_a, s_b, s_c = emf_shapes(p * th)
    k_e = -p * w * psi
    e_a = k_e * q[H.Q_SA] * s_a
    e_b = k_e * q[H.Q_SB] * s_b
    e_c = k_e * q[H.Q_SC] * s_c
    r0 = winding_resistance(c[L.C_R], c[L.C_ALPHA_CU], y[H.Y_TW], c[L.C_TREF])
    r_a = r0 * h[H.H_RFA]
    r_b = r0 * h[H.H_RFB]
    r_c = r0 * h[H.H_RFC]
    l0 = c[L.C_LQ]
    r_sw = c[L.C_RC]
    dv_a = dead_time_error(i_a, h[H.H_VDEAD], h[H.H_IDEAD])
    dv_b = dead_time_error(i_b, h[H.H_VDEAD], h[H.H_IDEAD])
    dv_c = dead_time_error(i_c, h[H.H_VDEAD], h[H.H_IDEAD])
    v_a = q[H.Q_VA] + dv_a
    v_b = q[H.Q_VB] + dv_b
    v_c = q[H.Q_VC] + dv_c
    sw = int(q[H.Q_SWITCH] + 0.5)
    if sw != 0:  # MBDO
        v_a, v_b, v_c = open_switch_voltages(v_a, v_b, v_c, i_a, i_b, i_c, sw, c[L.C_VDC])
    w_f = y[H.Y_TTS]
    i_s = y[H.Y_ISH]
    p_f = 0.0
    if w_f > 0.0:  # EMTTS: phase a in two sections, the common node connected (v_N = 0)
        i_f = i_a - i_s
        u_f = h[H.H_RF] * i_f
        l_a = l0 * h[H.H_LFA]
        g_h = 1.0 - w_f
        dy[H.Y_IA] = (v_a - (r_sw + g_h * r_a) * i_a - g_h * e_a - u_f) / (g_h * g_h * l_a)
        dy[H.Y_ISH] = (u_f - w_f * r_a * i_s - w_f * e_a) / (w_f * w_f * l_a)
        dy[H.Y_IB] = (v_b - (r_b + r_sw) * i_b - e_b) / (l0 * h[H.H_LFB])
        dy[H.Y_IC] = (v_c - (r_c + r_sw) * i_c - e_c) / (l0 * h[H.H_LFC])
        v_n = 0.0
        i_ea = g_h * i_a + w_f * i_s  # the current that links phase a's magnet flux
        p_cu = g_h * r_a * i_a * i_a + w_f * r_a * i_s * i_s + r_b * i_b * i_b + r_c * i_c * i_c
        p_f = u_f * i_f
        dy[H.Y_TTS] = (
            short_growth_rate(y[H.Y_TW], h[H.H_TTS_KREF], h[H.H_TTS_EA], h[H.H_TTS_TREF])
            if w_f < h[H.H_TTS_WMAX]
            else 0.0
        )
    else:
        u_a = v_a - (r_a + r_sw) * i_a - e_a
        u_b = v_b - (r_b + r_sw) * i_b - e_b
        u_c = v_c - (r_c + r_sw) * i_c - e_c
        dy[H.Y_IA], dy[H.Y_IB], dy[H.Y_IC], v_n = star_derivatives(
            u_a, u_b, u_c, l0 * h[H.H_LFA], l0 * h[H.H_LFB], l0 * h[H.H_LFC]
        )
        dy[H.Y_ISH] = 0.0
        dy[H.Y_TTS] = 0.0
        i_ea = i_a
        p_cu = r_a * i_a * i_a + r_b * i_b * i_b + r_c * i_c * i_c
    t_em = electromagnetic_torque(q[H.Q_SA] * s_a, q[H.Q_SB] * s_b, q[H.Q_SC] * s_c, i_ea, i_b, i_c, psi, p)
    t_cog = c[L.C_TCOG] * math.sin(c[L.C_NCOG] * th)

    # ---- rotor, screw compliance, nut --------------------------------------------------------------
    t_sp, _ = compliance_torque(phi, w - w_n, h[H.H_KTH], h[H.H_CTH])
    x_r = th_n * lead_k
    v_r = w_n * lead_k
    x_s, la = linkage(beta, c[L.C_ES], c[L.C_RS], c[L.C_BETA0], h[H.H_XS0])
    # structure (k_s, b_s) in series with the rod-end pin/bore contact (dead band) via the pin node
    d_s = y[H.Y_DS]
    b_gap = y[H.Y_BKL]
    g_pin = x_r - d_s - x_s
    f_rod, _ = dead_band(g_pin, 0.5 * b_gap, h[H.H_KC], h[H.H_WC])
    dd_s = (f_rod - h[H.H_KS] * d_s) / h[H.H_BS]
    f_stop, _, p_stop, c_stop = endstop(
        x_r, v_r, c[L.C_XRMIN], c[L.C_XRMAX], h[H.H_KSTOP], h[H.H_BSTOP], h[H.H_WC]
    )
    t_ds = (f_rod - f_stop) * lead_k
    # thermal feedback: the lubricant drags at the screw temperature (Reynolds' viscosity law)
    nu = lubricant_viscosity_ratio(c[L.C_VISC_B], y[H.Y_TSCR], c[L.C_TREF])
    t_f, fmode = screw_friction(
        w_n,
        t_ds,
        c[L.C_ETAD] * eff,
        c[L.C_ETAI] * eff,
        c[L.C_TNLD] * nu,
        c[L.C_TNDB] * nu,
        c[L.C_STICTION],
        h[H.H_WFRIC],
        h[H.H_WSTRIB],
    )
    t_b = brake_torque(w, y[H.Y_BRK], c[L.C_BRAKET], h[H.H_WBRAKE])
    t_load = q[H.Q_TLOAD]
    t_net = t_em + t_cog - t_sp - t_load - t_b
    free = q[H.Q_ROTOR] < 0.5
    dy[H.Y_W] = t_net * h[H.H_INV_JR] if free else 0.0
    dy[H.Y_PHI] = w - w_n
    dy[H.Y_THN] = w_n
    dy[H.Y_WN] = (t_sp - t_ds - t_f) * h[H.H_INV_JN]

    # ---- surface, loading actuator ------------------------------------------------------------------
    m_app = y[H.Y_ML]
    t_piv = c[L.C_PIVB] * ws + c[L.C_PIVC] * math.tanh(ws / h[H.H_PIVW])
    f_ss, _, p_ss, c_ss = endstop(
        beta, ws, c[L.C_BSMIN], c[L.C_BSMAX], h[H.H_KSTOP_S], h[H.H_BSTOP_S], h[H.H_WC_S]
    )
    dy[H.Y_BETA] = ws
    dy[H.Y_WS] = (la * f_rod - m_app - t_piv + f_ss) * c[L.C_INV_JS]
    dy[H.Y_DS] = dd_s
    dy[H.Y_ML], dy[H.Y_MLD] = loader_derivatives(q[H.Q_MSP], m_app, y[H.Y_MLD], h[H.H_WLD], h[H.H_ZLD])

    # ---- backlash wear (MTBCKL / REBCKL): the dead band grows; the elastic energy it releases
    # from a loaded contact, -dE_c/db db/dt = k_c (r(g - b/2) + r(-g - b/2)) / 2 db/dt, is lost
    p_wear = 0.0
    if q[H.Q_BKF] >= 0.5:
        db = wear_rate(v_r, f_rod, h[H.H_BK_RATE], b_gap, h[H.H_BK_MAX])
        dy[H.Y_BKL] = db
        hg = 0.5 * b_gap
        p_wear = 0.5 * db * h[H.H_KC] * (ramp(g_pin - hg, h[H.H_WC]) + ramp(-g_pin - hg, h[H.H_WC]))
    else:
        dy[H.Y_BKL] = 0.0

    # ---- losses and thermal network -------------------------------------------------------------------
    i2 = i_a * i_a + i_b * i_b + i_c * i_c
    # (p_cu above: with a turn short it includes the shorted section's copper loss)
    # the device-drop share of the leg errors is dissipated in the devices (the dead-time share
    # is a lossless voltage error): a conduction loss that the DC source supplies
    p_dev = -h[H.H_DEVSHARE] * (dv_a * i_a + dv_b * i_b + dv_c * i_c)
    p_cond = r_sw * i2 + p_dev
    p_fe = c[L.C_VDC] * c[L.C_KFE] * current_magnitude(i_a, i_b, i_c)
    dy[H.Y_TW], dy[H.Y_THH], dy[H.Y_TP], dy[H.Y_TMAG], dy[H.Y_TSCR] = thermal_derivatives(
        y[H.Y_TW],
        y[H.Y_THH],
        y[H.Y_TP],
        y[H.Y_TMAG],
        y[H.Y_TSCR],
        p_cu + p_f,
        p_fe,
        p_cond,
        t_f * w_n,  # the screw friction power heats the screw node
        c[L.C_TAMB],
        c[L.C_INV_CW],
        c[L.C_G_WH],
        c[L.C_INV_CH],
        c[L.C_G_HA],
        c[L.C_INV_CP],
        c[L.C_G_PA],
        c[L.C_INV_CM],
        c[L.C_G_MW],
        c[L.C_G_MH],
        c[L.C_ROTOR_SHARE],
        c[L.C_INV_CS],
        c[L.C_G_SA],
    )

    # ---- sensors, output filter, brake engagement --------------------------------------------------------
    # the LVDT reads the rod, or the surface side of the dead band with a ball-screw backlash
    x_lv = x_s if int(q[H.Q_BKF] + 0.5) == 1 else x_r
    dy[H.Y_XL] = h[H.H_WLVDT] * (x_lv - y[H.Y_XL])
    dy[H.Y_EPS], dy[H.Y_WR] = resolver_rates(y[H.Y_EPS], y[H.Y_WR], w, h[H.H_WNRES], h[H.H_ZRES])
    wc = h[H.H_WCUR]
    dy[H.Y_ISA] = wc * (i_a - y[H.Y_ISA])
    dy[H.Y_ISB] = wc * (i_b - y[H.Y_ISB])
    dy[H.Y_ISC] = wc * (i_c - y[H.Y_ISC])
    wo = h[H.H_WOF]
    dy[H.Y_IFA] = wo * (i_a - y[H.Y_IFA])
    dy[H.Y_IFB] = wo * (i_b - y[H.Y_IFB])
    dy[H.Y_IFC] = wo * (i_c - y[H.Y_IFC])
    dy[H.Y_BRK] = (q[H.Q_BRAKE] - y[H.Y_BRK]) * h[H.H_INV_TAUB]

    # ---- energy --------------------------------------------------------------------------------------------
    p_dc = v_a * i_a + v_b * i_b + v_c * i_c + p_dev + p_fe
    tw_rate = w - w_n
    p_rig = 0.0 if free else t_net * w
    dy[H.Y_EDC] = p_dc
    dy[H.Y_ECU] = p_cu
    dy[H.Y_ECOND] = p_cond
    dy[H.Y_EFE] = p_fe
    dy[H.Y_ESCREW] = t_f * w_n
    dy[H.Y_ESDAMP] = h[H.H_CTH] * tw_rate * tw_rate
    dy[H.Y_EBRAKE] = t_b * w
    dy[H.Y_EPIV] = t_piv * ws
    dy[H.Y_EDAMP] = h[H.H_BS] * dd_s * dd_s
    dy[H.Y_ESTOP] = p_stop + p_ss
    dy[H.Y_ELOAD] = t_load * w + m_app * ws + p_rig
    dy[H.Y_EFAULT] = p_f + p_wear

    aux[A_TEM] = t_em + t_cog
    aux[A_TF] = t_f
    aux[A_FMODE] = fmode
    aux[A_FROD] = f_rod
    aux[A_LA] = la
    aux[A_XR] = x_r
    aux[A_XS] = x_s
    aux[A_PDC] = p_dc
    aux[A_PFE] = p_fe
    aux[A_PCU] = p_cu
    aux[A_PCOND] = p_cond
    v_mean = (v_a + v_b + v_c) / 3.0
    aux[A_VA] = v_a - v_mean
    aux[A_VB] = v_b - v_mean
    aux[A_VC] = v_c - v_mean
    aux[A_VN] = v_n
    aux[A_DVA] = dv_a
    aux[A_FSTOP] = f_stop
    aux[A_CSTOP] = c_stop
    aux[A_CSURF] = c_ss
    aux[A_TBRAKE] = t_b
    aux[A_RA] = r_a
    aux[A_MAPP] = m_app
    aux[A_TSP] = t_sp
    aux[A_PRIG] = p_rig
    aux[A_PF] = p_f


@python_error_kernel
def rhs(y, c, h, q):
    dy = np.empty(y.size)
    aux = np.empty(N_A)
    evaluate(y, c, h, q, dy, aux)
    return dy


@python_error_kernel
def jacobian(y, c, h, q, scale):
    """Forward-difference Jacobian, one compiled call (the energy columns are zero)."""
    n = y.size
    dy0 = np.empty(n)
    dy1 = np.empty(n)
    aux = np.empty(N_A)
    evaluate(y, c, h, q, dy0, aux)
    jac = np.zeros((n, n))
    yp = y.copy()
    for j in range(H.Y_ENERGY_FIRST):
        if j == H.Y_TTS and y[j] <= 0.0:
            continue  # healthy winding: no short to perturb into (the branch would switch)
        d = 1.4901161193847656e-08 * max(abs(y[j]), scale[j])
        yp[j] = y[j] + d
        d = yp[j] - y[j]
        evaluate(yp, c, h, q, dy1, aux)
        for i in range(n):
            jac[i, j] = (dy1[i] - dy0[i]) / d
        yp[j] = y[j]
    return jac


@python_error_kernel
def stored_energy(y, c, h):
    """Kinetic + magnetic + elastic + cogging potential energy [J] of state y."""
    w = y[H.Y_W]
    w_n = y[H.Y_WN]
    ws = y[H.Y_WS]
    e = 0.5 * h[H.H_JR] * w * w + 0.5 * h[H.H_JN] * w_n * w_n + 0.5 * c[L.C_JS] * ws * ws
    l0 = c[L.C_LQ]
    w_f = y[H.Y_TTS]
    l_a = l0 * h[H.H_LFA]
    if w_f > 0.0:  # EMTTS: the two sections of phase a
        e += 0.5 * l_a * ((1.0 - w_f) ** 2 * y[H.Y_IA] ** 2 + w_f * w_f * y[H.Y_ISH] ** 2)
    else:
        e += 0.5 * l_a * y[H.Y_IA] ** 2
    e += 0.5 * l0 * (h[H.H_LFB] * y[H.Y_IB] ** 2 + h[H.H_LFC] * y[H.Y_IC] ** 2)
    _, e_sp = compliance_torque(y[H.Y_PHI], 0.0, h[H.H_KTH], 0.0)
    e += e_sp
    lead_k = c[L.C_LEADK]
    x_r = y[H.Y_THN] * lead_k
    x_s, _ = linkage(y[H.Y_BETA], c[L.C_ES], c[L.C_RS], c[L.C_BETA0], h[H.H_XS0])
    d_s = y[H.Y_DS]
    e += 0.5 * h[H.H_KS] * d_s * d_s
    _, e_c = dead_band(x_r - d_s - x_s, 0.5 * y[H.Y_BKL], h[H.H_KC], h[H.H_WC])
    e += e_c
    _, e_st, _, _ = endstop(x_r, 0.0, c[L.C_XRMIN], c[L.C_XRMAX], h[H.H_KSTOP], 0.0, h[H.H_WC])
    _, e_ss, _, _ = endstop(y[H.Y_BETA], 0.0, c[L.C_BSMIN], c[L.C_BSMAX], h[H.H_KSTOP_S], 0.0, h[H.H_WC_S])
    e += e_st + e_ss
    if c[L.C_TCOG] > 0.0:
        th = y[H.Y_THN] + y[H.Y_PHI]
        e += c[L.C_TCOG] / c[L.C_NCOG] * math.cos(c[L.C_NCOG] * th)
    return e
