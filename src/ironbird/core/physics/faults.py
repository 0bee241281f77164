"""Run-time effects of the failure modes of section 5.6 (maps built offline by ironbird.faults).

* EMDMD  magnet degradation: flux linkage scaled by (1 - severity)          (in step.py)
* MTEL   efficiency loss: direct and indirect screw efficiencies scaled       (in step.py)
* EMSE   static eccentricity: dq flux-linkage perturbation dpsi_d, dpsi_q (and their derivatives
         with the electrical angle) from the (severity, angle) map, in its exact Fourier form;
         they enter the back-EMF and the torque, so the ripple on i_d/i_q comes out of the motor
         and current-loop dynamics
* EMTTS  turn-to-turn short in phase a: the shorted-turn fraction W grows at an Arrhenius rate of
         the winding temperature,  dW/dt = k_ref exp(-E_a/k_B (1/T_w - 1/T_ref)),  from
         W_init at onset up to W_max; a (W, w_e) map gives the common-node current phasor
         I_0 = G_I I_dq + G_E E and the extra dissipation; i_0 is added to the phase currents
         (inverse Clarke/Park with the zero-sequence component, Figure 14)
* MBDO   MOSFET base-drive open circuit: the leg of the open switch cannot source (upper) or
         sink (lower) current; averaged over the step, the leg is moved towards the opposite
         rail just far enough that the current predicted at the end of the step does not cross
         zero in the forbidden direction (diode off, floating leg), or onto that rail when the
         freewheeling diode conducts (a complementarity on the predicted current, one linear
         solve)
* MTBCKL / REBCKL  backlash wear: d(backlash)/dt = k_w |v_rod| |F_rod| up to a maximum; the LVDT
         reads downstream of the backlash for MTBCKL, upstream for REBCKL (Figure 15)

Map layout in the coefficient vector: row-major (severity or fraction, angle or speed, value).
"""

import math

from ironbird.core.jit import kernel
from ironbird.core.physics.motor import dq_trapezoid_rates
from ironbird.core.trig import sincos

K_BOLTZMANN_EV = 8.617333262e-5  # eV/K

TTS_NF = 16  # shorted-fraction grid points (ironbird.faults.tts_map.N_FRACTION)
TTS_NW = 32  # electrical-speed grid points
TTS_NV = 8
ECC_NE = 10  # severity grid points (ironbird.faults.eccentricity_map.N_SEVERITY)
ECC_NC = 6  # Fourier coefficients per severity (mean and 2nd harmonic of dpsi_d, dpsi_q)
ECC_EMAX = 0.9
TWO_PI = 6.283185307179586
SQRT3_2 = 0.8660254037844386


@kernel
def _cell(value, vmax, n):
    """Index and fraction of ``value`` on a uniform grid of n points over [0, vmax] (clamped)."""
    s = value / vmax * (n - 1)
    if s <= 0.0:
        return 0, 0.0
    if s >= n - 1:
        return n - 2, 1.0
    i = int(s)
    return i, s - i


@kernel
def tts_gains(c, base, w_frac, w_max, omega_e, omega_max):
    """Bilinear interpolation of the EMTTS map (conjugated for negative speed): 8 values
    (Re G_I, Im G_I, Re G_E, Im G_E, P_II, P_EE, Re P_IE, Im P_IE)."""
    i, fi = _cell(w_frac, w_max, TTS_NF)
    j, fj = _cell(abs(omega_e), omega_max, TTS_NW)
    r00 = base + (i * TTS_NW + j) * TTS_NV
    r01 = r00 + TTS_NV
    r10 = r00 + TTS_NW * TTS_NV
    r11 = r10 + TTS_NV
    w00 = (1.0 - fi) * (1.0 - fj)
    w01 = (1.0 - fi) * fj
    w10 = fi * (1.0 - fj)
    w11 = fi * fj
    g0 = w00 * c[r00] + w01 * c[r01] + w10 * c[r10] + w11 * c[r11]
    g1 = w00 * c[r00 + 1] + w01 * c[r01 + 1] + w10 * c[r10 + 1] + w11 * c[r11 + 1]
    g2 = w00 * c[r00 + 2] + w01 * c[r01 + 2] + w10 * c[r10 + 2] + w11 * c[r11 + 2]
    g3 = w00 * c[r00 + 3] + w01 * c[r01 + 3] + w10 * c[r10 + 3] + w11 * c[r11 + 3]
    g4 = w00 * c[r00 + 4] + w01 * c[r01 + 4] + w10 * c[r10 + 4] + w11 * c[r11 + 4]
    g5 = w00 * c[r00 + 5] + w01 * c[r01 + 5] + w10 * c[r10 + 5] + w11 * c[r11 + 5]
    g6 = w00 * c[r00 + 6] + w01 * c[r01 + 6] + w10 * c[r10 + 6] + w11 * c[r11 + 6]
    g7 = w00 * c[r00 + 7] + w01 * c[r01 + 7] + w10 * c[r10 + 7] + w11 * c[r11 + 7]
    if omega_e < 0.0:  # G(-w) = conj(G(w))
        return g0, -g1, g2, -g3, g4, g5, g6, -g7
    return g0, g1, g2, g3, g4, g5, g6, g7


@kernel
def common_node_current(g0, g1, g2, g3, g4, g5, g6, g7, i_d, i_q, e_q, cos_e, sin_e):
    """i_0(t) [A] and extra dissipation [W] from the map gains, dq current and q-axis EMF e_q.

    Phasors relative to the d axis: I = i_d + j i_q, E = j e_q; x_a(t) = Re{X e^(j theta_e)}."""
    # I_0 = G_I I + G_E E
    re = g0 * i_d - g1 * i_q - g3 * e_q
    im = g0 * i_q + g1 * i_d + g2 * e_q
    i0 = re * cos_e - im * sin_e
    # dP = P_II |I|^2 + P_EE |E|^2 + Re(P_IE I conj(E)),  I conj(E) = (i_d + j i_q)(-j e_q)
    x_re = i_q * e_q
    x_im = -i_d * e_q
    dp = g4 * (i_d * i_d + i_q * i_q) + g5 * e_q * e_q + g6 * x_re - g7 * x_im
    return i0, dp


@kernel
def tts_growth_rate(t_winding, k_ref, ea_ev, t_ref):
    """Arrhenius growth rate [1/s] of the shorted-turn fraction at winding temperature [K]."""
    return k_ref * math.exp(-ea_ev / K_BOLTZMANN_EV * (1.0 / t_winding - 1.0 / t_ref))


@kernel
def eccentricity_flux(c, base, severity, cos_e, sin_e):
    """(dpsi_d, dpsi_q, d dpsi_d/d theta_e, d dpsi_q/d theta_e) [Wb, Wb/rad] of the EMSE map.

    The map of a static eccentricity holds only a mean and a second electrical harmonic (the
    phase back-EMFs are unbalanced by fixed factors: a negative sequence), so the step evaluates
    its exact Fourier form, row k = (a0, a2c, a2s, b0, b2c, b2s) for dpsi_d and dpsi_q,
    interpolated linearly in severity."""
    i, fi = _cell(severity, ECC_EMAX, ECC_NE)
    r0 = base + i * ECC_NC
    r1 = r0 + ECC_NC
    w0 = 1.0 - fi
    a0 = w0 * c[r0] + fi * c[r1]
    ac = w0 * c[r0 + 1] + fi * c[r1 + 1]
    a_s = w0 * c[r0 + 2] + fi * c[r1 + 2]
    b0 = w0 * c[r0 + 3] + fi * c[r1 + 3]
    bc = w0 * c[r0 + 4] + fi * c[r1 + 4]
    b_s = w0 * c[r0 + 5] + fi * c[r1 + 5]
    c2 = cos_e * cos_e - sin_e * sin_e
    s2 = 2.0 * sin_e * cos_e
    return (
        a0 + ac * c2 + a_s * s2,
        b0 + bc * c2 + b_s * s2,
        2.0 * (a_s * c2 - ac * s2),
        2.0 * (b_s * c2 - bc * s2),
    )


@kernel
def eccentricity_zero_flux_rate(c, base, severity, cos_e, sin_e):
    """d psi_0 / d theta_e [Wb/rad] of the EMSE zero-sequence magnet flux.

    psi_0 = z_c cos theta_e + z_s sin theta_e [Wb] (``faults.eccentricity_map.zero_sequence_flux``,
    rows (z_c, z_s) per severity, linear in severity as ``eccentricity_flux``), so
    d psi_0/d theta_e = z_s cos theta_e - z_c sin theta_e.  Its EMF p w d psi_0/d theta_e [V] acts
    in the zero-sequence circuit, which exists only with the common node connected (EMTTS)."""
    i, fi = _cell(severity, ECC_EMAX, ECC_NE)
    r0 = base + 2 * i
    zc = (1.0 - fi) * c[r0] + fi * c[r0 + 2]
    zs = (1.0 - fi) * c[r0 + 1] + fi * c[r0 + 3]
    return zs * cos_e - zc * sin_e


@kernel
def open_switch_correction(
    v_a,
    v_b,
    v_c,
    i_a,
    i_b,
    i_c,
    switch,
    v_dc,
    cos_e,
    sin_e,
    i_d,
    i_q,
    did,
    diq,
    trap,
    w_e,
    r,
    l_d,
    l_q,
    inv_ld,
    inv_lq,
    dt,
    node,
    diz,
    g0,
    h_a,
    h_b,
):
    """dq voltage correction [V] of an open switch: 1/2 phase a upper/lower, 3/4 b, 5/6 c.

    Averaged legs: leg = phase voltage + min-max zero sequence + V_dc/2.  An open upper switch
    cannot source current: a positive phase current flows through the lower freewheeling diode
    (leg at 0); at zero current both devices of the leg may be off and the leg floats, so the
    phase current cannot cross zero upwards.  An open lower switch likewise (leg at V_dc, current
    not below zero).  Averaged over one step this is a complementarity on the current predicted
    at the END of the step, i_k1(l) (linear in the leg voltage l, from the step's own dq
    integration: forward-Euler rates (did, diq) [A/s] at the uncorrected voltages, trapezoidal
    if ``trap``, rotated by w_e dt):

        upper open:  l = l*                      if i_k1(l*) <= 0   (normal PWM, negative current)
                     l = max(l_0, 0)             otherwise,  i_k1(l_0) = 0
        lower open:  l = l*                      if i_k1(l*) >= 0
                     l = min(l_0, V_dc)          otherwise,

    l* the commanded leg voltage: the leg is lowered (raised) only as far as keeps the current
    at zero (the diode-off, floating leg), or to the rail when even the rail drives the
    current the switch cannot carry (diode conduction).  One linear solve, no iteration.  A
    change dl of one leg k moves the star-point-referred phase voltages by dl (e_k - 1/3), i.e.
    in dq by (2/3) dl (cos(theta_e - 2 pi k/3), -sin(theta_e - 2 pi k/3)).  Any zero-sequence
    part of i_k (EMTTS common-node current) is held over the step, plus diz [A], the change of
    the zero-sequence current state over the step at the uncorrected voltages.

    With the common node connected (``node``, EMTTS) the star point no longer takes a third of the
    leg change: phase k sees all of dl, its dq part as above and the zero sequence dl/3, which
    drives the zero-sequence current (d i_k1 / d l grows by g0 = dt / (3 L_0) [A/V]).
    (h_a, h_b): the stator-frame hold of the step (``inverter.stator_hold``; 1, 0 without): the
    step integrates the mean (h_a v_d + h_b v_q, h_a v_q - h_b v_d) of the dq voltage, so the
    rates (did, diq) are those of that mean and a leg change acts through it too.
    Returns (dv_d, dv_q, dv_a, dv_b, dv_c, dv_0), dv_0 the zero-sequence voltage (0 when the
    node floats)."""
    k = (switch - 1) // 2
    upper = (switch & 1) == 1
    if k == 0:
        v_k, i_k, ck, sk = v_a, i_a, cos_e, sin_e
    elif k == 1:  # theta - 2 pi/3
        v_k, i_k = v_b, i_b
        ck = -0.5 * cos_e + SQRT3_2 * sin_e
        sk = -0.5 * sin_e - SQRT3_2 * cos_e
    else:  # theta + 2 pi/3
        v_k, i_k = v_c, i_c
        ck = -0.5 * cos_e - SQRT3_2 * sin_e
        sk = -0.5 * sin_e + SQRT3_2 * cos_e
    # rates per volt of leg k, (2/3)(ck, -sk) / L
    gd = 2.0 / 3.0 * (h_a * ck - h_b * sk) * inv_ld
    gq = -2.0 / 3.0 * (h_a * sk + h_b * ck) * inv_lq
    if trap:
        did, diq = dq_trapezoid_rates(did, diq, w_e, r, l_d, l_q, inv_ld, inv_lq, dt)
        gd, gq = dq_trapezoid_rates(gd, gq, w_e, r, l_d, l_q, inv_ld, inv_lq, dt)
    # phase k's axis at the end of the step
    s_d, c_d = sincos(w_e * dt)
    ck1 = ck * c_d - sk * s_d
    sk1 = sk * c_d + ck * s_d
    i_zero = i_k - (i_d * ck - i_q * sk)
    i_k1 = (i_d + dt * did) * ck1 - (i_q + dt * diq) * sk1 + i_zero + diz
    g = dt * (gd * ck1 - gq * sk1) + g0  # d i_k1 / d l  [A/V], (2/3) dt/L cos(w_e dt) for L_d = L_q
    v_0 = 0.5 * v_dc - 0.5 * (max(v_a, max(v_b, v_c)) + min(v_a, min(v_b, v_c)))
    leg = v_k + v_0
    if upper:
        if i_k1 <= 0.0:
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        dl = -leg  # the lower diode: leg at 0
        if g > 0.0:
            dl = max(dl, -i_k1 / g)
    else:
        if i_k1 >= 0.0:
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        dl = v_dc - leg  # the upper diode: leg at V_dc
        if g > 0.0:
            dl = min(dl, -i_k1 / g)
    third = dl / 3.0
    star = 0.0 if node else third  # what the floating star point takes from each phase
    dva = (dl if k == 0 else 0.0) - star
    dvb = (dl if k == 1 else 0.0) - star
    dvc = (dl if k == 2 else 0.0) - star
    return 2.0 / 3.0 * dl * ck, -2.0 / 3.0 * dl * sk, dva, dvb, dvc, third - star
