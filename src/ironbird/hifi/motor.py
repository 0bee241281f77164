"""Three-phase star-connected PMSM in abc (phase variables), sinusoidal back-EMF, cogging.

Each phase k (a, b, c = 0, 1, 2) has its own resistance R_k(T) and cyclic inductance L_k, so an
unbalanced phase is possible; the star point is floating:

    L_k di_k/dt = v_k - v_n - R_k i_k - e_k,      sum_k i_k = 0
    e_k = d psi_k/dt,   psi_k = psi cos(theta_e - 2 pi k / 3),   theta_e = p theta_m

The neutral voltage v_n follows from sum_k di_k/dt = 0 (three current states, the constraint
holds on their derivatives; Runge-Kutta methods keep a linear invariant).  Torque
T_em = sum_k e_k i_k / omega = -p psi sum_k sin(theta_e - 2 pi k/3) i_k; with balanced phases
this is exactly the dq model of ``ironbird.core.physics.motor`` (1.5 p psi i_q, amplitude-invariant
Park with i_a = i_d cos theta_e - i_q sin theta_e).  Magnetic energy 0.5 sum L_k i_k^2.
Copper resistance R_k(T_w) = R_k (1 + alpha (T_w - T_ref)).
"""

import math

from ironbird.core.jit import python_error_kernel

TWO_PI_3 = 2.0943951023931953


@python_error_kernel
def emf_shapes(theta_e):
    """sin(theta_e - 2 pi k/3), k = 0, 1, 2."""
    return math.sin(theta_e), math.sin(theta_e - TWO_PI_3), math.sin(theta_e + TWO_PI_3)


@python_error_kernel
def winding_resistance(r0, alpha, t_w, t_ref):
    """Copper resistance at winding temperature t_w [K]."""
    return r0 * (1.0 + alpha * (t_w - t_ref))


@python_error_kernel
def star_derivatives(u_a, u_b, u_c, l_a, l_b, l_c):
    """Phase current derivatives for the driving voltages u_k = v_k - R_k i_k - e_k of a floating
    star; returns (di_a, di_b, di_c, v_n)."""
    ga = 1.0 / l_a
    gb = 1.0 / l_b
    gc = 1.0 / l_c
    v_n = (u_a * ga + u_b * gb + u_c * gc) / (ga + gb + gc)
    return (u_a - v_n) * ga, (u_b - v_n) * gb, (u_c - v_n) * gc, v_n


@python_error_kernel
def electromagnetic_torque(s_a, s_b, s_c, i_a, i_b, i_c, psi, p):
    """T_em = -p psi sum sin(theta_e - 2 pi k/3) i_k [N*m]."""
    return -p * psi * (s_a * i_a + s_b * i_b + s_c * i_c)
