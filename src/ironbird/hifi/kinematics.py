"""Exact 3-bar linkage (paper eqs. 2-4), no polynomial fit, rod position from the angle.

x_s(beta) = L(beta) - L(0) with L from eq. 3, lever arm from eq. 2 (``ironbird.core.physics.kinematics``),
and its time derivative from eq. 4 (reported; the model uses dx_s/dt = l_a dbeta/dt, eq. 1).
"""

import math

from ironbird.core.jit import python_error_kernel
from ironbird.core.physics.kinematics import lever_arm_exact, rod_length


@python_error_kernel
def linkage(beta, es, rs, beta0, x0):
    """(x_s, l_a): kinematic rod position [m] relative to L(0) = x0 and lever arm [m]."""
    return rod_length(beta, es, rs, beta0) - x0, lever_arm_exact(beta, es, rs, beta0)


@python_error_kernel
def lever_arm_rate(beta, beta_rate, es, rs, beta0):
    """Eq. 4: d l_a / dt [m/s]."""
    cb = math.cos(beta0 + beta)
    s1 = es * es + rs * rs - 2.0 * es * rs * cb
    s2 = 2.0 * es * es - 2.0 * es * rs * cb
    den = 2.0 * math.sqrt(max(es * es - s2 * s2 / (4.0 * s1), 1e-30))
    return -es * rs * math.sin(beta0 + beta) * beta_rate * (s2 / s1 - s2 * s2 / (2.0 * s1 * s1)) / den
