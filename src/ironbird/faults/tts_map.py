"""EMTTS map generator: turn-to-turn short in phase a from a three-phase circuit model.

Three-phase star winding with its common node (star point) connected, phase a faulty: a fraction
W of its turns is shorted through the insulation-breakdown resistance R_f.  Per phase (peak
phasors at the electrical frequency w, back-EMF E aligned with the q axis):

    healthy phase k:     V_k = (R + j w L) I_k + E_k
    faulty phase a:      V_a = (1-W)(R + j w (1-W) L) I_a + (1-W) E_a + U
    shorted section:     U = (W R + j w W^2 L) I_s + W E_a = R_f I_f,    I_a = I_s + I_f

The inverter applies the voltages that give the commanded (healthy) currents I_nom in the healthy
machine, V_k = (R + j w L) I_nom,k + E_k.  With the fault, phase a draws I_a != I_nom,a; the
difference flows back through the common node, whose current per phase is
i_0 = (I_a - I_nom,a) / 3 (the common-node current the dq model lacks, Figure 14).  Everything is
linear in (I_nom, E), so the map stores, for each (W, w):

    I_0 = G_I I_nom + G_E E                                  (complex gains, 1 and A/V)
    dP  = P_II |I_nom|^2 + P_EE |E|^2 + Re(P_IE I_nom conj(E))  (extra dissipation, W)

The dissipation is the cycle-average copper loss of the faulty phase (healthy part, shorted turns,
breakdown path) minus that of a healthy phase at I_nom.  ``solve_phase_a`` is the circuit;
``build_tts_map`` evaluates it on the grid.  ``simulate_three_phase`` integrates the same
three-phase circuit in the time domain (used by the tests to confirm the phasor solution).
"""

from __future__ import annotations

import numpy as np

N_FRACTION = 16  # grid points in the shorted-turn fraction W, [0, W_max]
N_SPEED = 32  # grid points in electrical speed w, [0, w_max]
N_VALUES = 8  # Re G_I, Im G_I, Re G_E, Im G_E, P_II, P_EE, Re P_IE, Im P_IE


def solve_phase_a(w_frac, omega_e, r, l, r_f, i_nom, e):
    """Faulty phase-a terminal current I_a, shorted-section current I_s and fault current I_f
    (peak phasors) for commanded current phasor ``i_nom`` and back-EMF phasor ``e``."""
    z = r + 1j * omega_e * l
    v = z * i_nom + e
    z_h = (1.0 - w_frac) * (r + 1j * omega_e * (1.0 - w_frac) * l)
    z_s = w_frac * r + 1j * omega_e * w_frac**2 * l
    # shorted section in parallel with R_f, driven by its EMF W e:  U = (z_s I_a + W e) r_f/(z_s + r_f)
    k = r_f / (z_s + r_f)
    i_a = (v - (1.0 - w_frac) * e - w_frac * e * k) / (z_h + z_s * k)
    u = (z_s * i_a + w_frac * e) * k
    i_f = u / r_f
    i_s = i_a - i_f
    return i_a, i_s, i_f


def phase_dissipation(w_frac, r, r_f, i_a, i_s, i_f):
    """Cycle-average copper loss [W] of the faulty phase (peak phasors)."""
    return 0.5 * ((1.0 - w_frac) * r * abs(i_a) ** 2 + w_frac * r * abs(i_s) ** 2 + r_f * abs(i_f) ** 2)


def build_tts_map(r, l, r_f, w_max, omega_e_max):
    """Table of shape (N_FRACTION, N_SPEED, N_VALUES) over W in [0, w_max], w in [0, omega_e_max].

    The scalar formulas are evaluated on the whole grid at once with ``faults.pygrid`` (the
    scalars' own arithmetic on arrays): the same bits as :func:`build_tts_map_pointwise`, in about
    a millisecond instead of twenty."""
    from ironbird.faults import pygrid as G

    shape = (N_FRACTION, N_SPEED)
    wf, we = np.meshgrid(
        np.linspace(0.0, w_max, N_FRACTION), np.linspace(0.0, omega_e_max, N_SPEED), indexing="ij"
    )
    try:
        vals = _tts_values(G.Real(wf), G.Real(we), r, l, r_f)
        return np.stack([G.values(v, shape) for v in vals], axis=-1)
    except G.Unsupported:  # a case the array form leaves to the scalars (a zero divisor, ...)
        return build_tts_map_pointwise(r, l, r_f, w_max, omega_e_max)


def build_tts_map_pointwise(r, l, r_f, w_max, omega_e_max):
    """:func:`build_tts_map`, one grid point after the other (the reference)."""
    table = np.zeros((N_FRACTION, N_SPEED, N_VALUES))
    for i, wf in enumerate(np.linspace(0.0, w_max, N_FRACTION)):
        for j, we in enumerate(np.linspace(0.0, omega_e_max, N_SPEED)):
            table[i, j] = _tts_values(wf, we, r, l, r_f)
    return table


def _tts_values(wf, we, r, l, r_f):
    """The N_VALUES map entries at (W, w): float64 scalars, or ``faults.pygrid`` arrays of them."""
    # linearity: unit current (E = 0), unit EMF (I = 0), and both for the cross term
    ia_i, is_i, if_i = solve_phase_a(wf, we, r, l, r_f, 1.0 + 0j, 0j)
    ia_e, is_e, if_e = solve_phase_a(wf, we, r, l, r_f, 0j, 1.0 + 0j)
    ia_b, is_b, if_b = solve_phase_a(wf, we, r, l, r_f, 1.0 + 0j, 1.0 + 0j)
    ia_c, is_c, if_c = solve_phase_a(wf, we, r, l, r_f, 1.0 + 0j, -1j)
    g_i = (ia_i - 1.0) / 3.0
    g_e = ia_e / 3.0
    p_ii = phase_dissipation(wf, r, r_f, ia_i, is_i, if_i) - 0.5 * r
    p_ee = phase_dissipation(wf, r, r_f, ia_e, is_e, if_e)
    # Re(P_IE * 1 * conj(1)) and Re(P_IE * 1 * conj(-j)) = -Im(P_IE)
    re_x = phase_dissipation(wf, r, r_f, ia_b, is_b, if_b) - 0.5 * r - p_ii - p_ee
    im_x = -(phase_dissipation(wf, r, r_f, ia_c, is_c, if_c) - 0.5 * r - p_ii - p_ee)
    return (g_i.real, g_i.imag, g_e.real, g_e.imag, p_ii, p_ee, re_x, im_x)


def tts_map_for(params):
    """The map of a parameter set, with its grid limits (W_max, w_max) [1, rad/s]."""
    w_max = params["faults.tts_max_fraction"]
    omega_e_max = 1.25 * params["motor.pole_pairs"] * params["motor.max_speed_rad_s"]
    r = params["motor.resistance_ohm"]
    l = 0.5 * (params["motor.d_inductance_h"] + params["motor.q_inductance_h"])
    return (
        build_tts_map(r, l, params["faults.tts_short_resistance_ohm"], w_max, omega_e_max),
        w_max,
        omega_e_max,
    )


def simulate_three_phase(w_frac, omega_e, r, l, r_f, i_nom, e, periods=40, steps_per_period=400):
    """Time-domain three-phase model (common node connected) driven by the healthy-machine
    voltages; returns the steady-state phase-a current phasor extracted over the last period.

    States: phase currents i_b, i_c (healthy, R-L-EMF), and for phase a the terminal current
    i_a and the shorted-section current i_s (the breakdown path carries i_a - i_s).  Integrated
    with scipy's Radau at tight tolerance."""
    from scipy.integrate import solve_ivp

    z = r + 1j * omega_e * l
    v = z * i_nom + e

    def phasor_t(ph, t, shift):
        return (ph * np.exp(1j * (omega_e * t - shift))).real

    lh = (1.0 - w_frac) ** 2 * l
    ls = w_frac**2 * l
    rh = (1.0 - w_frac) * r
    rs = w_frac * r

    def rhs(t, y):
        i_a, i_s = y
        va = phasor_t(v, t, 0.0)
        ea = phasor_t(e, t, 0.0)
        i_f = i_a - i_s
        # shorted section: ls di_s/dt = r_f i_f - rs i_s - W ea
        dis = (r_f * i_f - rs * i_s - w_frac * ea) / ls if ls > 0 else 0.0
        # healthy part carries i_a: lh di_a/dt = va - rh i_a - (1-W) ea - r_f i_f
        dia = (va - rh * i_a - (1.0 - w_frac) * ea - r_f * i_f) / lh
        return [dia, dis]

    period = 2.0 * np.pi / omega_e
    t_end = periods * period
    t_eval = np.linspace(t_end - period, t_end, steps_per_period, endpoint=False)
    sol = solve_ivp(rhs, (0.0, t_end), [0.0, 0.0], method="Radau", rtol=1e-10, atol=1e-12, t_eval=t_eval)
    ia = sol.y[0]
    # phasor by Fourier projection over one period
    return 2.0 * np.mean(ia * np.exp(-1j * omega_e * t_eval))
