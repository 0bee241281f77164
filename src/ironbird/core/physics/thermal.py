"""Lumped thermal network (Table 2 thermal rows) and its feedback on the physics.

Nodes: windings (w), motor housing (h), power drive unit (p), rotor with its magnets (m), ball
screw and nut (s).  Temperatures in K, heat flows in W, ``g_*`` conductances [W/K]:

    C_w dT_w/dt = P_cu - (T_w - T_h) g_wh + (T_m - T_w) g_mw
    C_h dT_h/dt = (T_w - T_h) g_wh + (1 - s_r) P_fe - (T_h - T_ext) g_ha + (T_m - T_h) g_mh
    C_m dT_m/dt = s_r P_fe - (T_m - T_w) g_mw - (T_m - T_h) g_mh
    C_p dT_p/dt = P_cond - (T_p - T_ext) g_pa
    C_s dT_s/dt = P_screw - (T_s - T_ext) g_sa

The rotor node is heated by the share s_r of the iron losses that the rotor dissipates (magnet and
rotor-yoke eddy currents) and exchanges heat with the stator across the air gap (g_mw) and with the
housing through shaft and bearings (g_mh); with g_mw = g_mh = s_r = 0 it is disconnected and the
first three rows are the paper's network bit for bit (every added term is an exact +0).  The screw
node is heated by the nut/screw friction losses.

Feedback, each with its coefficient (0: the isothermal model, bit for bit, since ``1 + 0 * d`` is
exactly 1 and ``x * 1.0`` is exactly x; with every coefficient and rotor coupling 0, coefficient
``C_TFB`` = 0, the single step skips the factors and integrates ``stator_derivatives`` instead, and
the lane kernel, which computes them anyway, holds the magnet and screw nodes at their start
value as the single step does):

* copper resistance      R(T_w)   = R_ref (1 + alpha_Cu (T_w - T_ref))
* magnet flux linkage    psi(T_m) = psi_ref (1 + alpha_Br (T_m - T_ref))
* screw lubricant        nu(T_s)  = nu_ref exp(-b (T_s - T_ref))   (Reynolds' exponential law)
  scales the no-load driving and back-driving torques T_NLD, T_NDB of the Karnopp/Table 3
  friction (the drag of the lubricant and seals; the load-dependent efficiencies are the rolling
  contacts' Coulomb friction and stay).  The ratio nu/nu_ref is a state integrated along the
  screw temperature, d(nu)/dt = -b nu dT_s/dt, by a second-order Taylor step (five flops instead
  of an exp per step); its error, sum (b dT)^3 / 6 over the steps, is below 1e-12 for any thermal
  transient of the model at 12 kHz (a step changes T_s by micro-kelvins;
  tests/core/test_thermal_feedback.py checks a random walk of milli-kelvin steps to 1e-8).
"""

from ironbird.core.jit import inline_kernel, kernel


@kernel
def stator_derivatives(t_w, t_h, t_p, p_cu, p_fe, p_cond, t_ext, inv_cw, g_wh, inv_ch, g_ha, inv_cp, g_pa):
    """The paper's three-node network (winding, housing, PDU) [K/s]: ``thermal_derivatives`` with
    the rotor node disconnected, bit for bit; the real-time step's path while the feedback is off."""
    q_wh = (t_w - t_h) * g_wh
    dtw = (p_cu - q_wh) * inv_cw
    dth = (q_wh + p_fe - (t_h - t_ext) * g_ha) * inv_ch
    dtp = (p_cond - (t_p - t_ext) * g_pa) * inv_cp
    return dtw, dth, dtp


@kernel
def thermal_derivatives(
    t_w,
    t_h,
    t_p,
    t_m,
    t_s,
    p_cu,
    p_fe,
    p_cond,
    p_screw,
    t_ext,
    inv_cw,
    g_wh,
    inv_ch,
    g_ha,
    inv_cp,
    g_pa,
    inv_cm,
    g_mw,
    g_mh,
    rotor_share,
    inv_cs,
    g_sa,
):
    """Temperature derivatives [K/s] of the five nodes (winding, housing, PDU, magnet, screw);
    inv_c* = 1/C [K/J], g_* = 1/R thermal conductances [W/K]."""
    q_wh = (t_w - t_h) * g_wh
    q_mw = (t_m - t_w) * g_mw
    q_mh = (t_m - t_h) * g_mh
    p_rot = rotor_share * p_fe
    dtw = (p_cu - q_wh + q_mw) * inv_cw
    dth = (q_wh + (p_fe - p_rot) - (t_h - t_ext) * g_ha + q_mh) * inv_ch
    dtp = (p_cond - (t_p - t_ext) * g_pa) * inv_cp
    dtm = (p_rot - q_mw - q_mh) * inv_cm
    dts = (p_screw - (t_s - t_ext) * g_sa) * inv_cs
    return dtw, dth, dtp, dtm, dts


@inline_kernel
def temperature_factor(alpha, t, t_ref):
    """1 + alpha (T - T_ref): the copper-resistance and magnet-flux factors (exactly 1 at
    alpha = 0)."""
    return 1.0 + alpha * (t - t_ref)


@inline_kernel
def viscosity_step(nu, b, d_t):
    """The lubricant viscosity ratio after a screw temperature change d_t [K]: nu exp(-b d_t) to
    second order, nu (1 - k (1 - k/2)) with k = b d_t (error k^3/6 per step; exactly nu at b = 0)."""
    k = b * d_t
    return nu * (1.0 - k * (1.0 - 0.5 * k))
