"""Control surface: inertia J_s about the hinge and simplified pivot friction (section 3.4, V8).

    J_s dw_s/dt = l_a F_r - M_load - T_pivot

Pivot friction: viscous plus Coulomb, the Coulomb part linearised inside a small speed window so
that it is always dissipative and never drives the surface:

    T_pivot = b_p w_s + T_c * clip(w_s / w_0, -1, 1)
"""

from ironbird.core.jit import kernel


@kernel
def pivot_friction(omega_s, b_visc, t_coulomb, omega0):
    """Pivot friction torque [N*m], same sign as omega_s."""
    r = omega_s / omega0
    if r > 1.0:
        r = 1.0
    elif r < -1.0:
        r = -1.0
    return b_visc * omega_s + t_coulomb * r
