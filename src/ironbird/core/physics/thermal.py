"""Lumped thermal network (Table 2 thermal rows): windings, motor housing, power drive unit.

    C_w dT_w/dt = P_cu - (T_w - T_h)/R_wh
    C_h dT_h/dt = (T_w - T_h)/R_wh + P_fe - (T_h - T_ext)/R_ha
    C_p dT_p/dt = P_cond - (T_p - T_ext)/R_pa

Heat sources are the loss powers [W] of the step; temperatures in K.  The real-time model is
isothermal as in the paper (no temperature feeds back on parameters); the temperatures are outputs
for the rig and for the thermal fault models.
"""

from ironbird.core.jit import kernel


@kernel
def thermal_derivatives(t_w, t_h, t_p, p_cu, p_fe, p_cond, t_ext, inv_cw, g_wh, inv_ch, g_ha, inv_cp, g_pa):
    """Temperature derivatives [K/s]; inv_c* = 1/C [K/J], g_* = 1/R thermal conductances [W/K]."""
    q_wh = (t_w - t_h) * g_wh
    dtw = (p_cu - q_wh) * inv_cw
    dth = (q_wh + p_fe - (t_h - t_ext) * g_ha) * inv_ch
    dtp = (p_cond - (t_p - t_ext) * g_pa) * inv_cp
    return dtw, dth, dtp
