"""The digital EACU, sampled at its true rates with zero-order hold (section 3.4, 5.4).

The controller is digital in reality, so it is the real-time model's own EACU
(``ironbird.core.physics.eacu``, called here on this model's state arrays, full level): setpoint
sampling at 200 Hz, position P-I at 500 Hz, speed P-I at 1.5 kHz behind the anti-alias biquad (run
every current-loop sample) and the smoothing filter, dq current P-I at 12 kHz with
back-EMF/decoupling feedforward and field weakening, the hard current limit on the measured speed,
conditional integration while a limit is active, the voltage limit |v_dq| <= m V_dc/sqrt(3), the
brake inhibit. It reuses the pure kernels of
``ironbird.core.physics.controller``/``sensors``/``motor``/``inverter``. What differs is its input:
the ADC samples the *sensor outputs* (LVDT demodulator, resolver tracking loop, current sensors),
not the true states, with the same quantisation and PRBS noise (drawn in the same order, so a hifi
and a real-time run with the same seed see the same noise sequence).
"""

import math

from ironbird.core import layout as L
from ironbird.core.jit import python_error_kernel
from ironbird.core.physics.eacu import (
    cascade,
    current_demand,
    current_integrate,
    limit_current,
    sample_clock,
    speed_feedback,
)
from ironbird.core.physics.inverter import limit_circle
from ironbird.core.physics.motor import inverse_park, park
from ironbird.core.physics.sensors import prbs_next, quantize
from ironbird.hifi import layout as H

# positions of the inputs in the index array ``ii`` (built from layout.INPUT_NAMES by name)
(
    I_MODE,
    I_POS,
    I_SPD,
    I_CUR,
    I_BRAKE,
    I_HINGE,
    I_TLOAD,
    I_ROTOR,
    I_WIMP,
    I_MAGDEG,
    I_EFF,
    I_ECC,
    I_TTS,
    I_SWITCH,
    I_BKF,
) = range(15)
INPUT_KEYS = (
    "mode",
    "position_cmd_m",
    "speed_cmd_rad_s",
    "current_cmd_a",
    "brake_release",
    "hinge_moment_nm",
    "motor_load_torque_nm",
    "rotor_condition",
    "imposed_speed_rad_s",
    "magnet_degradation",
    "efficiency_loss",
    "eccentricity",
    "tts_onset",
    "switch_open",
    "backlash_fault",
)


@python_error_kernel
def eacu_sample(y, u, ii, c, cs, ks, q, ideal):
    """One current-loop sample at the start of a period: read the ADCs, run the cascade, write
    the held phase-voltage demand into q.  Returns the status bits of the sample.  ``ideal``:
    the ADCs sample the true states (no sensor dynamics), as the real-time model does."""
    status = 0
    p = c[L.C_P]
    lead_k = c[L.C_LEADK]
    mode = int(u[ii[I_MODE]] + 0.5)
    brake = u[ii[I_BRAKE]] < 0.5

    # ---- ADC: sensor outputs, PRBS noise, quantisation -----------------------------------------
    amp = c[L.C_NOISE]
    n_l = 0.0
    n_s = 0.0
    n_a = 0.0
    n_b = 0.0
    if amp > 0.0:
        reg = ks[H.KS_PRBS]
        reg, n_l = prbs_next(reg)
        reg, n_s = prbs_next(reg)
        reg, n_a = prbs_next(reg)
        reg, n_b = prbs_next(reg)
        ks[H.KS_PRBS] = reg
    theta_m = y[H.Y_THN] + y[H.Y_PHI]
    if ideal:
        x_s, w_s, th_s = y[H.Y_THN] * lead_k, y[H.Y_W], theta_m
        ia_s, ib_s, ic_s = y[H.Y_IA], y[H.Y_IB], y[H.Y_IC]
    else:
        x_s, w_s, th_s = y[H.Y_XL], y[H.Y_WR], theta_m - y[H.Y_EPS]
        ia_s, ib_s, ic_s = y[H.Y_ISA], y[H.Y_ISB], y[H.Y_ISC]
    lsb = c[L.C_LVDT_LSB]
    x_meas = quantize(x_s + amp * n_l * lsb, lsb)
    lsb = c[L.C_SPD_LSB]
    w_meas = quantize(w_s + amp * n_s * lsb, lsb)
    th_meas = quantize(th_s, c[L.C_RES_LSB])
    cos_m = math.cos(p * th_meas)
    sin_m = math.sin(p * th_meas)
    lsb = c[L.C_CUR_LSB]
    ia_m = quantize(ia_s + amp * n_a * lsb, lsb)
    ib_m = quantize(ib_s + amp * n_b * lsb, lsb)
    # a floating star: two sensors suffice (i_c = -i_a - i_b); with the common node connected
    # (EMTTS) the third phase sensor is read, so the zero sequence stays out of dq control
    ic_m = quantize(ic_s, lsb) if y[H.Y_TTS] > 0.0 else -ia_m - ib_m
    id_m, iq_m, _ = park(ia_m, ib_m, ic_m, cos_m, sin_m)
    cs[H.CS_X_MEAS] = x_meas
    cs[H.CS_W_MEAS] = w_meas
    cs[H.CS_ID_M] = id_m
    cs[H.CS_IQ_M] = iq_m

    # ---- the EACU of the real-time model, on this model's state arrays (core.physics.eacu) ------------
    pos_tick, spd_tick = sample_clock(cs, H.CS_EACU, ks, H.KS_EACU, c, u[ii[I_POS]], True)
    w_fb = speed_feedback(cs, H.CS_EACU, c, w_meas, True)
    if brake:
        status |= L.ST_BRAKE
    if cascade(
        cs, H.CS_EACU, c, mode, brake, True, pos_tick, spd_tick, u[ii[I_SPD]], u[ii[I_CUR]], x_meas, w_fb
    ):
        ks[H.KS_ISAT] += 1
        status |= L.ST_ISAT
    vd_c, vq_c, e_d, e_q = current_demand(cs, H.CS_EACU, c, id_m, iq_m, w_fb, True)
    vd_c, vq_c, ilim = limit_current(c, vd_c, vq_c, id_m, iq_m, w_meas, True, True)
    if ilim:
        status |= L.ST_ISAT
    vd_c, vq_c, vsat = limit_circle(vd_c, vq_c, c[L.C_VMAX])
    q[H.Q_VA], q[H.Q_VB], q[H.Q_VC] = inverse_park(vd_c, vq_c, cos_m, sin_m)
    if vsat:
        ks[H.KS_VSAT] += 1
        status |= L.ST_VSAT
    elif not ilim:
        current_integrate(cs, H.CS_EACU, c, e_d, e_q, True)
    ks[H.KS_STEPS] += 1
    return status
