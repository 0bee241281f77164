"""Power drive unit: averaged three-phase inverter from a constant DC source (sections 3.4, V10, V12).

Averaged (perfectly modulated) voltage source with the voltage error of real devices.

Voltage limit.  Space-vector modulation reaches the phase-voltage vectors of a hexagon whose
inscribed circle has radius V_dc/sqrt(3) (the linear range: every direction reachable, no low-order
harmonics).  The EACU keeps its demand inside the circle of radius

    v_max = m V_dc / sqrt(3),     m = inverter.max_modulation <= 1,                        [V]

at every level (``limit_circle``): the dq levels limit the dq vector; the abc levels (V12+) limit
the same vector before the inverse Park transform, so that its phase voltages with min-max
zero-sequence injection span sqrt(3) |v_dq| <= m V_dc, inside the modulator's hexagon.  (The
hexagon's corners would allow 2/sqrt(3) = 1.155 times more along the phase axes; a drive that used
them would make the no-load speed depend on the rotor angle; m is the ceiling of |v_dq| instead.)

Dead time and device drops (abc levels, ``device_errors``).  During the dead time t_d of each
switching transition both switches of a leg are off and the freewheeling diode sets the leg
voltage by the sign of the phase current; the conducting device (switch or diode) drops its
threshold voltage V_f plus R_c i.  Averaged over a PWM period each leg voltage carries the error

    dv_k = -(V_dc t_d f_pwm + V_f) s(i_k) - R_c i_k,     s(i) = tanh(i / i_band),          [V]

(tanh evaluated as a rational function to within 1e-4, ``smooth_sign``)

the same expression as the high-fidelity inverter (``ironbird.hifi.inverter``), where s smooths the
sign over about half the peak-to-peak PWM current ripple (the ripple makes the averaged error change
sign gradually).  R_c i_k is part of the motor circuit (R_tot = R + R_c).  The star point removes
the zero sequence of the three errors, so the motor sees the Park transform of (dv_a, dv_b, dv_c).
The dead-time part is a lossless voltage error: during the dead time the diode connects the leg to
a rail, the DC source delivers (v* - V_dc t_d f_pwm s) i; the V_f part (and R_c i^2) is
dissipated in the devices (PDU heat).

Losses (Figure 5): conduction losses, 1.5 R_c |i_dq|^2 + V_f sum_k s(i_k) i_k, and iron losses
drawn as a share k_fe of the motor current magnitude from the DC bus, P_fe = V_dc k_fe |i_dq|
(nonlinearity 1: always dissipative).  DC power:

    P_dc = 1.5 (v_d i_d + v_q i_q) + P_dev + P_fe,   I_dc = P_dc / V_dc,

where v_dq is the inverter terminal voltage (dead time and device drops included; the R_c drop is
in the motor circuit), so P_dc covers the conduction and device losses too.

Zero-order hold in the stator frame (abc levels, ``stator_hold``).  The modulator holds the phase
voltages (the EACU's inverse Park at the sampling instant, plus the leg errors) over the step h; the
rotor turns on by w_e t meanwhile, so in the rotor's dq frame the held vector turns back:
v_dq(t) = v_dq(0) exp(-j w_e t).  The dq step uses its mean over the step,

    v_mean = v_dq(0) (1 - exp(-j psi)) / (j psi) = v_dq(0) (a - j b),   psi = w_e h,
    a = sin(psi) / psi,   b = (1 - cos(psi)) / psi,                                   [1]

a lag of psi / 2 and a gain sinc(psi / 2): at 1000 rpm (p = 3, 12 kHz) psi = 0.026, so with
v_q ~ 50 V the d axis sees -0.65 V, which a dq voltage held constant over the step would miss
(the high-fidelity model holds the phase voltages, ``ironbird.hifi.controller``).
"""

import math

from ironbird.core.jit import inline_kernel, kernel
from ironbird.core.trig import sincos

#: |psi| below which [1] is evaluated by its Taylor series (to psi^8 / 9!: truncation below 3e-14
#: there; |w_e h| reaches 0.1 only above 1200 rad/s electrical, past the no-load speed)
HOLD_SERIES_MAX = 0.1

INV_SQRT3 = 0.5773502691896258
SQRT3 = 1.7320508075688772
ONE_THIRD = 0.3333333333333333
#: Lambert's continued fraction of tanh cut after its 7th-order term (``smooth_sign``): numerator
#: x (135135 + 17325 x^2 + 378 x^4 + x^6), denominator 135135 + 62370 x^2 + 3150 x^4 + 28 x^6
TANH_NUM = (135135.0, 17325.0, 378.0, 1.0)
TANH_DEN = (135135.0, 62370.0, 3150.0, 28.0)
#: where that fraction reaches 1 (its one positive root of numerator = denominator); past it
#: the clamped fraction is +-1
TANH_SAT_X = 4.971786858527772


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


@inline_kernel
def smooth_sign(x):
    """tanh(x) to within 1e-4, without a library call: Lambert's continued fraction of tanh cut after
    its 7th-order term, x (135135 + 17325 x^2 + 378 x^4 + x^6) / (135135 + 62370 x^2 + 3150 x^4
    + 28 x^6), which reaches 1 at |x| = 4.97 and is clamped to [-1, 1] there (x clamped to
    [-5, 5] first, so that no power overflows).  |x| >= 5 returns +-1 at once: the clamped
    quotient there is 1.0000098 > 1, so the clamp gives exactly the same value."""
    if x >= 5.0:
        return 1.0
    if x <= -5.0:
        return -1.0
    if x != x:  # NaN: the clamp's own result
        x = min(max(x, -5.0), 5.0)
    x2 = x * x
    n = x * (135135.0 + x2 * (17325.0 + x2 * (378.0 + x2)))
    d = 135135.0 + x2 * (62370.0 + x2 * (3150.0 + 28.0 * x2))
    return min(max(n / d, -1.0), 1.0)


@inline_kernel
def device_errors(i_a, i_b, i_c, v_err, inv_band):
    """Averaged leg-voltage errors [V] of the dead time and the device drops of the three phases
    carrying i_a, i_b, i_c [A]: -v_err s(i_k / i_band), s = ``smooth_sign`` (tanh to 1e-4),
    v_err = V_dc t_d f_pwm + V_f [V], inv_band = 1 / i_band [1/A]."""
    return (
        -v_err * smooth_sign(i_a * inv_band),
        -v_err * smooth_sign(i_b * inv_band),
        -v_err * smooth_sign(i_c * inv_band),
    )


@inline_kernel
def leg_error_third(i, n0, n1, n2, n3, d0, d1, d2, d3, i_hi, i_lo, v3):
    """A third of the averaged leg-voltage error [V] of a phase carrying i [A], the step's form of
    -v_err smooth_sign(i / i_band) / 3 (``device_errors``): the same fraction with i_band and the
    sign folded into its coefficients (``sim.coefficients``: n_k = -TANH_NUM[k] / i_band^(2k+1),
    d_k = TANH_DEN[k] / i_band^(2k), i_hi = -i_lo = TANH_SAT_X i_band), the current clamped to
    [i_lo, i_hi] first: the fraction is -1 at i_hi, so no output clamp is needed, and the
    function has no branch (the three phases' fractions are the same arithmetic, which the
    compiler may evaluate side by side).  v3 = v_err / 3 [V]."""
    x = min(max(i, i_lo), i_hi)
    t = x * x
    return v3 * (x * (n0 + t * (n1 + t * (n2 + t * n3))) / (d0 + t * (d1 + t * (d2 + t * d3))))


@inline_kernel
def dead_time_dq(e_a, e_b, e_c, cos_e, sin_e):
    """Park transform of leg errors given as thirds e_k = dv_k / 3 [V]: (dv_d, dv_q) and the
    zero-sequence-free phase errors dv_k - dv_0 (what a floating star point leaves across each
    phase), without a division: dv_a - dv_0 = 2 e_a - e_b - e_c (the Clarke alpha),
    beta = (dv_b - dv_c) / sqrt(3) = sqrt(3) (e_b - e_c).  Returns (dv_d, dv_q, da, db, dc)."""
    al = 2.0 * e_a - e_b - e_c
    bb = 2.0 * e_b - e_a - e_c
    beta = SQRT3 * (e_b - e_c)
    return al * cos_e + beta * sin_e, beta * cos_e - al * sin_e, al, bb, 2.0 * e_c - e_a - e_b


@kernel
def dc_power(v_d, v_q, i_d, i_q, v_dc, k_fe):
    """DC power [W] and iron-loss power [W] drawn by the inverter."""
    p_fe = v_dc * k_fe * math.sqrt(i_d * i_d + i_q * i_q)
    return 1.5 * (v_d * i_d + v_q * i_q) + p_fe, p_fe


@inline_kernel
def stator_hold(psi):
    """(a, b) of the mean rotor-frame voltage of a stator-frame zero-order hold over a step of
    electrical angle psi = w_e h [rad] (module docstring [1]): v_mean = (a v_d + b v_q,
    a v_q - b v_d).  Taylor series for |psi| < HOLD_SERIES_MAX = 0.1 (truncation below 3e-14; a term
    fewer each than to 0.5, which every step pays for), exact otherwise."""
    s2 = psi * psi
    a = 1.0 - s2 * (1.0 / 6.0 - s2 * (1.0 / 120.0 - s2 * (1.0 / 5040.0)))
    b = psi * (0.5 - s2 * (1.0 / 24.0 - s2 * (1.0 / 720.0 - s2 * (1.0 / 40320.0))))
    if abs(psi) >= HOLD_SERIES_MAX:
        sn, cs = sincos(psi)
        a = sn / psi
        b = (1.0 - cs) / psi
    return a, b
