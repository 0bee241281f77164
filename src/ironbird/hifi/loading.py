"""Iron-bird loading actuator as its continuous 2nd-order ODE (section 5.1):

    M'' + 2 zeta w_n M' + w_n^2 M = w_n^2 M_sp,    states (M, M'/w_n)

(the real-time model integrates the ZOH discretisation of the same system).
"""

from ironbird.core.jit import python_error_kernel


@python_error_kernel
def loader_derivatives(m_sp, m, m_d, w_n, zeta):
    """(dM/dt, d(M'/w_n)/dt)."""
    return w_n * m_d, w_n * (m_sp - m) - 2.0 * zeta * w_n * m_d
