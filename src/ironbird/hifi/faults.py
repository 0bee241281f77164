"""The failure modes of section 5.6 in the high-fidelity model's own continuous-time form.

The real-time model carries the faults as offline maps and averaged corrections
(``ironbird.faults``, ``ironbird.core.physics.faults``); here each fault is built from the same
physics directly in the continuous right-hand side (``ironbird.hifi.rhs``), so that a comparison
of the two is an independent check, not a copy:

* EMDMD  flux linkage psi (1 - s) (as the real-time model: a zero-order factor).
* EMSE   static eccentricity e: the air gap g(a) = g0 (1 - e cos a) evaluated in closed form
         over each phase's coil span (a third of the bore, centred at 0, 2 pi/3, 4 pi/3):

             s_k = (1 - k) + k <1 / (1 - e cos a)>_span(k)
             int da / (1 - e cos a) = 2 / sqrt(1 - e^2) atan(sqrt((1 + e)/(1 - e)) tan(a / 2))

         (k = faults.eccentricity_harmonic_gain, the gap-dependent share of the magnet flux);
         the phase flux linkages psi_k = s_k psi cos(theta_e - 2 pi k/3) give the phase back-EMFs
         and the torque sum_k e_k i_k / omega in abc (no dq map, no Fourier truncation).
* EMTTS  a fraction W of phase a's turns shorted through R_f: phase a becomes two circuits in
         series, the healthy part ((1 - W) R, (1 - W)^2 L, (1 - W) e_a) and the shorted section
         (W R, W^2 L, W e_a) shunted by R_f, with the section current i_s as its own state:

             (1 - W)^2 L di_a/dt = v_a - v_N - (1 - W) R i_a - (1 - W) e_a - R_f (i_a - i_s)
             W^2 L di_s/dt       = R_f (i_a - i_s) - W R i_s - W e_a

         with the common node connected (v_N = 0: the zero sequence returns through it, as in
         the real-time map's circuit), and the torque from the EMF power of both sections.
         W grows at the Arrhenius rate of the winding temperature (a continuous state).
* MBDO   an open switch as a switched topology: the leg of the open upper (lower) switch is
         held by the freewheeling diode at the negative (positive) rail while the phase current
         is positive (negative): the current cannot take the sign the open switch carried, so
         while the command would drive it there the phase slides at zero current.  The ideal
         diode is regularised over DIODE_WINDOW_A (the clamped phase settles within it).
* MTBCKL / REBCKL  backlash b = the dead band of the rod-end contact (stiffness k_c and the
         structure's damping in the continuous RHS), a continuous state growing with the wear
         law db/dt = k_w |v_rod F_rod| up to b_max; the LVDT reads the surface side of the
         dead band (MTBCKL) or the rod (REBCKL).
* MTEL   screw efficiencies (1 - s) in the smoothed Table 3 friction (as the real-time model).
"""

import math

from ironbird.core.jit import python_error_kernel

K_BOLTZMANN_EV = 8.617333262e-5  # eV/K
PI = 3.141592653589793
#: regularisation of the ideal freewheeling diode of an open switch [A]: the leg moves to its
#: rail over this current window (the sliding current at which the clamped phase settles is
#: below it); 5 mA against phase currents of amperes (0.05 A let +0.04 ... +0.065 A through the
#: "suppressed" half-wave; at 5 mA Radau's step count on fault_electrical did not grow, 2.3 s
#: wall for the switch-1 run, and the energy balance closes to 1.3e-10)
DIODE_WINDOW_A = 0.005
SPAN = 2.0943951023931953  # 2 pi / 3: each phase's coils fill a third of the bore


@python_error_kernel
def inverse_gap_integral(a, e):
    """Antiderivative of 1 / (1 - e cos a) on [-pi, pi] (0 <= e < 1), continuous at +-pi."""
    r = 1.0 / math.sqrt(1.0 - e * e)
    if a >= PI:
        return PI * r
    if a <= -PI:
        return -PI * r
    return 2.0 * r * math.atan(math.sqrt((1.0 + e) / (1.0 - e)) * math.tan(0.5 * a))


@python_error_kernel
def eccentric_phase_scales(e, gain):
    """Flux scales (s_a, s_b, s_c) of the three phases at relative static eccentricity e.

    Phase a's coils span [-pi/3, pi/3] around the narrowest gap, b [pi/3, pi], c [-pi, -pi/3]
    (centred at 4 pi/3 = -2 pi/3)."""
    if e <= 0.0:
        return 1.0, 1.0, 1.0
    third = PI / 3.0
    m_a = (inverse_gap_integral(third, e) - inverse_gap_integral(-third, e)) / SPAN
    m_b = (inverse_gap_integral(PI, e) - inverse_gap_integral(third, e)) / SPAN
    m_c = (inverse_gap_integral(-third, e) - inverse_gap_integral(-PI, e)) / SPAN
    k0 = 1.0 - gain
    return k0 + gain * m_a, k0 + gain * m_b, k0 + gain * m_c


@python_error_kernel
def diode_share(i, upper, i_window):
    """Share (0..1) in which the freewheeling diode of an open switch holds its leg at the
    opposite rail: current positive for an open upper switch, negative for an open lower one
    (the ideal diode smoothed over i_window)."""
    t = math.tanh(i / i_window)
    return 0.5 * (1.0 + t) if upper else 0.5 * (1.0 - t)


@python_error_kernel
def open_switch_voltages(v_a, v_b, v_c, i_a, i_b, i_c, switch, v_dc):
    """Phase voltages [V] (star-point referred, as the commanded ones) with switch 1..6 open
    (1/2 phase a upper/lower, 3/4 b, 5/6 c); v_k include the dead-time error.

    The legs are the commanded phase voltages plus the modulator's min-max zero sequence,
    referred to the DC midpoint; the open leg moves to its rail (-V_dc/2 upper, +V_dc/2 lower)
    for the diode's share of the period."""
    k = (switch - 1) // 2
    upper = (switch & 1) == 1
    v_0 = -0.5 * (max(v_a, max(v_b, v_c)) + min(v_a, min(v_b, v_c)))
    rail = -0.5 * v_dc if upper else 0.5 * v_dc
    i_window = DIODE_WINDOW_A
    if k == 0:
        v_a += diode_share(i_a, upper, i_window) * (rail - (v_a + v_0))
    elif k == 1:
        v_b += diode_share(i_b, upper, i_window) * (rail - (v_b + v_0))
    else:
        v_c += diode_share(i_c, upper, i_window) * (rail - (v_c + v_0))
    return v_a, v_b, v_c


@python_error_kernel
def short_growth_rate(t_winding, k_ref, ea_ev, t_ref):
    """dW/dt [1/s]: Arrhenius rate of the shorted-turn fraction at winding temperature [K]."""
    return k_ref * math.exp(-ea_ev / K_BOLTZMANN_EV * (1.0 / t_winding - 1.0 / t_ref))


@python_error_kernel
def wear_rate(v_rod, f_rod, k_w, b, b_max):
    """db/dt [m/s] of the backlash: k_w |v_rod F_rod| while b < b_max."""
    if b >= b_max:
        return 0.0
    return k_w * abs(v_rod * f_rod)
