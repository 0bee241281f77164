"""Iron-bird loading actuator (section 5.1): second-order dynamics hinge-moment setpoint -> moment.

    M'' + 2 zeta w_n M' + w_n^2 M = w_n^2 M_sp

discretised offline with zero-order hold (scipy.signal.cont2discrete in ``ironbird.sim.design``) into
z[k+1] = A z[k] + B M_sp[k], M = z_1 (states z_1 = M, z_2 = M'/w_n).
"""

from ironbird.core.jit import kernel


@kernel
def loader_step(m_sp, z1, z2, a11, a12, a21, a22, b1, b2):
    """One discrete step. Returns the new (z1, z2); z1 is the applied moment [N*m]."""
    return a11 * z1 + a12 * z2 + b1 * m_sp, a21 * z1 + a22 * z2 + b2 * m_sp
