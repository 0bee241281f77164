"""EMSE map generator: static eccentricity as a dq flux-linkage perturbation vs severity and angle.

Static eccentricity shifts the rotor off the stator bore centre by a fixed vector: the air gap
g(a) = g0 (1 - e cos a) varies with the stator angle a (measured from the narrowest gap), e being
the relative eccentricity (severity, 0..0.9).  The magnet flux a coil collects scales with the gap
permeance, 1/g, over the coil's span; with a leakage (gap-independent) share, the flux linkage of
the magnets in a coil centred at a is

    psi_coil(a) = psi [(1 - k) + k <1 / (1 - e cos)>_span(a)]

where k is ``faults.eccentricity_harmonic_gain`` and <.>_span the average over the coil span.
For a winding whose phases sit in different sectors (concentrated / fractional-slot, as in
compact EMA motors), each phase's coils see a different mean gap: the phase back-EMFs become
unbalanced, which in the rotor frame is a dq flux-linkage perturbation periodic in the electrical
angle theta_e:

    psi_a,b,c(theta_e) = s_k psi cos(theta_e - 2 pi k / 3),   s_k = scale of phase k
    [dpsi_d, dpsi_q] = Park([s_k - 1] psi cos(theta_e - 2 pi k/3))

The table holds dpsi_d, dpsi_q and their derivatives with respect to theta_e on a grid of
severities and angles; the step adds them to the magnet flux (back-EMF and the torque that goes
with it), so the i_d/i_q ripple arises through the motor and current-loop dynamics.
"""

from __future__ import annotations

import numpy as np

N_SEVERITY = 10  # e in [0, E_MAX]
N_ANGLE = 64  # theta_e in [0, 2 pi)
N_VALUES = 4  # dpsi_d, dpsi_q, d(dpsi_d)/dtheta_e, d(dpsi_q)/dtheta_e
E_MAX = 0.9
SPAN_RAD = 2.0 * np.pi / 3.0  # each phase's coils fill a third of the bore
PHASE_CENTRES = (0.0, 2.0 * np.pi / 3.0, 4.0 * np.pi / 3.0)


def phase_scales(e, gain, n_quad=512):
    """Flux scale s_k of each phase for relative eccentricity e (coil-span average of 1/g)."""
    scales = []
    for centre in PHASE_CENTRES:
        a = centre + np.linspace(-SPAN_RAD / 2, SPAN_RAD / 2, n_quad)
        scales.append((1.0 - gain) + gain * np.mean(1.0 / (1.0 - e * np.cos(a))))
    return np.array(scales)


def dq_perturbation(e, gain, psi, theta_e):
    """(dpsi_d, dpsi_q) [Wb] at electrical angles theta_e for severity e."""
    s = phase_scales(e, gain) - phase_scales(0.0, gain)
    # healthy scale is 1 by construction (e = 0), so s holds s_k - 1
    th = np.asarray(theta_e)
    shifts = (0.0, 2.0 * np.pi / 3.0, -2.0 * np.pi / 3.0)
    dpa, dpb, dpc = (s[k] * psi * np.cos(th - shifts[k]) for k in range(3))
    alpha = (2.0 * dpa - dpb - dpc) / 3.0
    beta = (dpb - dpc) / np.sqrt(3.0)
    return alpha * np.cos(th) + beta * np.sin(th), -alpha * np.sin(th) + beta * np.cos(th)


def build_eccentricity_map(psi, gain):
    """Table of shape (N_SEVERITY, N_ANGLE, N_VALUES); derivatives by spectral differentiation."""
    theta = np.arange(N_ANGLE) * 2.0 * np.pi / N_ANGLE
    table = np.zeros((N_SEVERITY, N_ANGLE, N_VALUES))
    freqs = np.fft.fftfreq(N_ANGLE, d=1.0 / N_ANGLE)
    for i, e in enumerate(np.linspace(0.0, E_MAX, N_SEVERITY)):
        dd, dq = dq_perturbation(e, gain, psi, theta)
        deriv = [np.real(np.fft.ifft(1j * freqs * np.fft.fft(v))) for v in (dd, dq)]
        table[i] = np.stack([dd, dq, deriv[0], deriv[1]], axis=1)
    return table


def eccentricity_map_for(params):
    return build_eccentricity_map(
        params["motor.flux_linkage_wb"], params["faults.eccentricity_harmonic_gain"]
    )


def zero_sequence_flux(e, gain, psi):
    """(z_c, z_s) [Wb]: the zero-sequence magnet flux linkage of severity e,

        psi_0(theta_e) = (psi_a + psi_b + psi_c) / 3 = z_c cos theta_e + z_s sin theta_e,
        z_c = (psi / 3) sum_k (s_k - 1) cos phi_k,   z_s = (psi / 3) sum_k (s_k - 1) sin phi_k,

    phi_k = 0, 2 pi/3, -2 pi/3 the phase axes.  The dq map (Park, amplitude-invariant) drops this
    part; with the common node connected (EMTTS) its EMF e_0 = d psi_0/dt drives the zero-sequence
    current L_0 di_0/dt = v_0 - R i_0 - e_0 and its power 3 e_0 i_0 is a torque 3 p i_0 d psi_0/d theta_e.
    For the symmetric static eccentricity here (s_b = s_c) it is (psi/3)(s_a - s_b) cos theta_e."""
    s = phase_scales(e, gain) - phase_scales(0.0, gain)
    phi = np.array((0.0, 2.0 * np.pi / 3.0, -2.0 * np.pi / 3.0))
    return psi / 3.0 * float(np.sum(s * np.cos(phi))), psi / 3.0 * float(np.sum(s * np.sin(phi)))


def eccentricity_zero_sequence_for(params):
    """Per severity of the map's grid (N_SEVERITY rows) the zero-sequence flux (z_c, z_s) [Wb]."""
    psi, gain = params["motor.flux_linkage_wb"], params["faults.eccentricity_harmonic_gain"]
    return np.array([zero_sequence_flux(e, gain, psi) for e in np.linspace(0.0, E_MAX, N_SEVERITY)])


def eccentricity_fourier(table):
    """The map's exact Fourier form for the step: per severity (a0, a2c, a2s, b0, b2c, b2s) with
    dpsi_d = a0 + a2c cos 2 theta + a2s sin 2 theta (dpsi_q likewise with b).  Raises if the map
    has content at any other harmonic (it cannot, for fixed per-phase flux scales)."""
    n = table.shape[1]
    out = np.zeros((table.shape[0], 6))
    for i in range(table.shape[0]):
        for k in range(2):
            spec = np.fft.rfft(table[i, :, k]) / n
            rest = np.delete(np.abs(spec), [0, 2])
            if rest.size and rest.max() > 1e-12 * max(1.0, np.abs(spec).max()):
                raise ValueError("eccentricity map has harmonics beyond the second")
            out[i, 3 * k : 3 * k + 3] = (spec[0].real, 2 * spec[2].real, -2 * spec[2].imag)
    return out
