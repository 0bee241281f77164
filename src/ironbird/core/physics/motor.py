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

Integration of the currents.  With the voltages, the speed and the flux held over a step h the dq
equations are linear, di/dt = A i + b with

    A = [[-R/L_d, w_e L_q/L_d], [-w_e L_d/L_q, -R/L_q]],   w_e = p omega,

a damped rotation at w_e.  Forward Euler (the paper's scheme, section 4.3) multiplies the error per
step by |1 + h A|, which is below 1 only while (w_e h)^2 < 2 a h - (a h)^2 (a = R/L, equal
inductances): a rotor driven fast enough (an imposed speed, a back-driven actuator) makes it
diverge.  Past ``w_e > sqrt(a / h)`` (FE keeps less than half its resistive damping there) the step
uses the trapezoidal rule instead (``dq_trapezoid_rates``): A-stable, it keeps the magnitude of the
discrete rotation at any w_e h and evaluates the derivative at the mean current of the step, so the
energy booked with that mean current closes exactly.
"""

from ironbird.core.jit import kernel
from ironbird.core.trig import sincos

SQRT3_2 = 0.8660254037844386
INV_SQRT3 = 0.5773502691896258


@kernel
def dq_derivatives(v_d, v_q, i_d, i_q, omega, r, l_d, l_q, psi_d, psi_q, dpsi_d, dpsi_q, p, inv_ld, inv_lq):
    """Current derivatives [A/s] of the dq model.

    psi_d, psi_q: magnet flux linkage in dq (healthy: psi, 0); dpsi_d, dpsi_q their derivatives
    with respect to the electrical angle (non-zero only with static eccentricity); inv_ld, inv_lq
    = 1/L_d, 1/L_q precomputed so that the step multiplies."""
    we = p * omega
    did = (v_d - r * i_d + we * (l_q * i_q + psi_q) - we * dpsi_d) * inv_ld
    diq = (v_q - r * i_q - we * (l_d * i_d + psi_d) - we * dpsi_q) * inv_lq
    return did, diq


@kernel
def dq_trapezoid_rates(did, diq, w_e, r, l_d, l_q, inv_ld, inv_lq, h):
    """Mean current rates [A/s] of a trapezoidal step of the dq equations from the forward-Euler
    rates (did, diq) = A i0 + b: the solution delta of (I - h A / 2) delta = A i0 + b, so that
    i1 = i0 + h delta.  The determinant is (1 + h a_d/2)(1 + h a_q/2) + (h w_e / 2)^2 >= 1."""
    a_d = 0.5 * h * r * inv_ld
    a_q = 0.5 * h * r * inv_lq
    beta = 0.5 * h * w_e * l_q * inv_ld
    gamma = -0.5 * h * w_e * l_d * inv_lq
    inv_det = 1.0 / ((1.0 + a_d) * (1.0 + a_q) - beta * gamma)
    return ((1.0 + a_q) * did + beta * diq) * inv_det, (gamma * did + (1.0 + a_d) * diq) * inv_det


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
