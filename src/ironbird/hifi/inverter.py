"""Averaged two-level inverter with dead time, from a constant DC source.

The modulator realises the EACU's phase-voltage demand v_k* (inside the circle |v_dq| <= m V_dc/sqrt(3),
the limit of the real-time PDU, ``ironbird.core.physics.inverter``).  During the
dead time of each switching transition both switches of a leg are off and the freewheeling diode
sets the leg voltage by the sign of the phase current, so each averaged leg voltage carries the
error

    dV_k = -(V_dc t_dead f_pwm + V_f) sign(i_k),     sign(i) ~ tanh(i / i_band)

(the current ripple makes the averaged error change sign gradually over about half the
peak-to-peak ripple), V_f the forward drop of the conducting device (inverter.device_drop_v; the
parameters of the real-time PDU, ``ironbird.core.physics.inverter``).  Each phase has the device
on-resistance R_c in series.  Averaged switch: the dead-time part is lossless, the V_f part is
dissipated, so P_dc = sum_k (v_k* + dV_k) i_k + V_f sum_k sign(i_k) i_k + P_fe; the star point
removes the common mode of the leg voltages.  Iron losses as in the real-time model: P_fe = V_dc k_fe |i|,
|i| = sqrt(2/3 sum i_k^2) (the dq current magnitude).
"""

import math

from ironbird.core.jit import python_error_kernel


@python_error_kernel
def dead_time_error(i, v_dead, i_window):
    """Averaged leg-voltage error [V] of one phase carrying current i [A]."""
    if v_dead == 0.0:
        return 0.0
    return -v_dead * math.tanh(i / i_window)


@python_error_kernel
def current_magnitude(i_a, i_b, i_c):
    """dq current magnitude sqrt(2/3 sum i_k^2), smoothed at zero (1 uA) for the solver."""
    return math.sqrt((i_a * i_a + i_b * i_b + i_c * i_c) * (2.0 / 3.0) + 1e-12)
