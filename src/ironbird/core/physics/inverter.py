"""Power drive unit: ideal three-phase inverter from a constant DC source (sections 3.4, V10, V12).

Averaged (perfectly modulated) voltage source.  Voltage limit with space-vector modulation: the
reachable phase-voltage vectors form a hexagon whose inscribed circle has radius V_dc/sqrt(3).

* ``limit_circle``: the dq demand is scaled to |v_dq| <= m V_dc / sqrt(3) (lean levels).
* ``limit_hexagon``: abc level (full level): the phase voltages of the demand with min-max
  zero-sequence injection must span at most m V_dc; otherwise the vector is scaled down along its
  own direction (the same vector the modulator would produce at the hexagon edge).

Losses (Figure 5): conduction losses of the switches, a resistance R_c in series with each phase
(1.5 R_c |i_dq|^2), and iron losses drawn as a share k_fe of the motor current magnitude from the
DC bus, P_fe = V_dc k_fe |i_dq| (nonlinearity 1: always dissipative).  DC power:

    P_dc = 1.5 (v_d i_d + v_q i_q) + P_fe,   I_dc = P_dc / V_dc,

where v_dq is the inverter terminal voltage (switch drops included), so P_dc covers the
conduction losses too.
"""

import math

from ironbird.core.jit import kernel

INV_SQRT3 = 0.5773502691896258


@kernel
def limit_circle(v_d, v_q, v_max):
    """Scale (v_d, v_q) into the circle of radius v_max. Returns (v_d, v_q, saturated)."""
    mag2 = v_d * v_d + v_q * v_q
    sat = mag2 > v_max * v_max
    if sat:
        k = v_max / math.sqrt(mag2)
        v_d = v_d * k
        v_q = v_q * k
    return v_d, v_q, sat


@kernel
def limit_hexagon(v_a, v_b, v_c, span_max):
    """Scale the phase voltages so that max - min <= span_max. Returns (k, saturated)."""
    hi = max(v_a, max(v_b, v_c))
    lo = min(v_a, min(v_b, v_c))
    span = hi - lo
    sat = span > span_max
    k = 1.0
    if sat:
        k = span_max / span
    return k, sat


@kernel
def dc_power(v_d, v_q, i_d, i_q, v_dc, k_fe):
    """DC power [W] and iron-loss power [W] drawn by the inverter."""
    p_fe = v_dc * k_fe * math.sqrt(i_d * i_d + i_q * i_q)
    return 1.5 * (v_d * i_d + v_q * i_q) + p_fe, p_fe
