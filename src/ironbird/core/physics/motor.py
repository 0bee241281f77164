"""PMSM in dq axes (section 5.5, Fig. 13), its DC-equivalent (section 3.4) and Clarke/Park.

Amplitude-invariant transforms (the dq quantities have the amplitude of the phase quantities).
With R the phase resistance plus any series resistance, p the pole pairs, omega the rotor speed
[rad/s] and psi the magnet flux linkage [Wb]:

    L_d di_d/dt = v_d - R i_d + p omega L_q i_q
    L_q di_q/dt = v_q - R i_q - p omega (L_d i_d + psi)
    T_em = 1.5 p (psi i_q + (L_d - L_q) i_d i_q)                                       [N*m]

(``dq_derivatives``/``torque`` take the magnet flux as a dq pair with its angle derivatives, so
that a static eccentricity (EMSE) perturbs it consistently in the back-EMF and the torque.)

Power into the windings is 1.5 (v_d i_d + v_q i_q), copper loss 1.5 R (i_d^2 + i_q^2), magnetic
energy 0.75 (L_d i_d^2 + L_q i_q^2).  The DC-equivalent motor of the reference model is the q axis
alone with i_d = 0: L di/dt = v - R i - K_e omega with K_e = p psi and torque 1.5 p psi i.
Cogging torque: T_cog = T_c sin(N_c theta_m), a conservative torque with potential
U = (T_c / N_c) cos(N_c theta_m).
"""

from ironbird.core.jit import kernel
from ironbird.core.trig import sincos

SQRT3_2 = 0.8660254037844386
INV_SQRT3 = 0.5773502691896258


@kernel
def dq_derivatives(v_d, v_q, i_d, i_q, omega, r, l_d, l_q, psi_d, psi_q, dpsi_d, dpsi_q, p,
                   inv_ld, inv_lq):
    """Current derivatives [A/s] of the dq model.

    psi_d, psi_q: magnet flux linkage in dq (healthy: psi, 0); dpsi_d, dpsi_q their derivatives
    with respect to the electrical angle (non-zero only with static eccentricity); inv_ld, inv_lq
    = 1/L_d, 1/L_q precomputed so that the step multiplies."""
    we = p * omega
    did = (v_d - r * i_d + we * (l_q * i_q + psi_q) - we * dpsi_d) * inv_ld
    diq = (v_q - r * i_q - we * (l_d * i_d + psi_d) - we * dpsi_q) * inv_lq
    return did, diq


@kernel
def torque(i_d, i_q, l_d, l_q, psi_d, psi_q, dpsi_d, dpsi_q, p):
    """Electromagnetic torque [N*m]: the back-EMF power of the dq equations over the speed,
    1.5 p [i_q (psi_d + dpsi_q) + i_d (dpsi_d - psi_q) + (L_d - L_q) i_d i_q]."""
    return 1.5 * p * (i_q * (psi_d + dpsi_q) + i_d * (dpsi_d - psi_q) + (l_d - l_q) * i_d * i_q)


@kernel
def cogging(theta_m, t_cog, n_cog):
    """Cogging torque [N*m] and its potential energy [J] at rotor angle theta_m [rad]."""
    s, c = sincos(n_cog * theta_m)
    return t_cog * s, t_cog / n_cog * c


@kernel
def inverse_park(d, q, cos_e, sin_e):
    """dq -> abc (amplitude invariant, zero homopolar component)."""
    alpha = d * cos_e - q * sin_e
    beta = d * sin_e + q * cos_e
    a = alpha
    b = -0.5 * alpha + SQRT3_2 * beta
    c = -0.5 * alpha - SQRT3_2 * beta
    return a, b, c


@kernel
def park(a, b, c, cos_e, sin_e):
    """abc -> dq0 (Clarke then Park, amplitude invariant). Returns (d, q, zero)."""
    alpha = (2.0 * a - b - c) / 3.0
    beta = (b - c) * INV_SQRT3
    zero = (a + b + c) / 3.0
    d = alpha * cos_e + beta * sin_e
    q = -alpha * sin_e + beta * cos_e
    return d, q, zero
