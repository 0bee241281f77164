"""3-bar linkage between rod and surface, and the rod/surface compliance (section 4.1, eqs. 1-6).

Geometry (Fig. 7): hinge C, airframe attachment A at distance E_s, rod-end attachment B at R_s
from C, beta_s0 the angle ACB at zero deflection.  Rod length (eq. 3)

    L(beta) = sqrt(E_s^2 + R_s^2 - 2 E_s R_s cos(beta + beta_s0))                      [m]

the kinematic rod position is x_s = L(beta) - L(0), and the lever arm (eq. 2), the distance from
C to line AB, is

    l_a(beta) = sqrt(E_s^2 - ((E_s^2 - R_s^2 + L^2) / (2 L))^2) = dL/dbeta             [m]

so that (eq. 1) dx_s/dt = l_a dbeta/dt and the hinge torque is T_s = l_a F_r.  As dL/dbeta the
lever arm carries the sign of sin(beta + beta_s0): past the toggle point (the linkage straight,
beta + beta_s0 = 0 or pi) the rod shortens as the surface turns on.  The real-time levels replace
eq. 2 by a cubic fitted offline over the working range [beta_lo, beta_hi] (eq. 5) and x_s by its
exact integral (eq. 6):

    l_a(beta) ~ p1 + p2 beta + p3 beta^2 + p4 beta^3
    x_s(beta) = p1 beta + p2 beta^2/2 + p3 beta^3/3 + p4 beta^4/4

Outside the working range the cubic is not extrapolated (it was fitted there only, and far out
it changes sign): ``linkage_poly`` holds the lever arm at its value at the nearest edge and
continues x_s linearly with it, x_s = x_s,poly(edge) + l_a(edge) (beta - edge), so that x_s stays
continuous, dx_s/dbeta = l_a still holds and the lever arm keeps its sign.  (The exact geometry
there would cost libm calls in every step's hot path, about 10 % of the step; the status bit
``ST_LINKAGE`` says when a run is outside the range where either is accurate.)
"""

import math

from ironbird.core.jit import kernel


@kernel
def rod_length(beta, es, rs, beta0):
    """Eq. 3: actuator length between A and B [m]."""
    return math.sqrt(es * es + rs * rs - 2.0 * es * rs * math.cos(beta + beta0))


@kernel
def lever_arm_exact(beta, es, rs, beta0):
    """Eq. 2: exact lever arm [m] at surface deflection ``beta`` [rad]."""
    l0 = rod_length(beta, es, rs, beta0)
    proj = (es * es - rs * rs + l0 * l0) / (2.0 * l0)
    return math.copysign(math.sqrt(max(es * es - proj * proj, 0.0)), math.sin(beta + beta0))


@kernel
def lever_arm_poly(beta, p1, p2, p3, p4):
    """Eq. 5 (n = 3): cubic lever arm [m]."""
    return p1 + beta * (p2 + beta * (p3 + beta * p4))


@kernel
def rod_position_poly(beta, p1, p2, p3, p4):
    """Eq. 6: kinematic rod position [m], the integral of the cubic lever arm from beta = 0."""
    return beta * (p1 + beta * (p2 * 0.5 + beta * (p3 / 3.0 + beta * p4 * 0.25)))


@kernel
def linkage_poly(beta, p1, p2, p3, p4, beta_lo, beta_hi):
    """Lever arm [m] and kinematic rod position [m] of the real-time levels: the cubic (eqs. 5-6)
    inside [beta_lo, beta_hi]; outside, the lever arm of the nearest edge and the rod position
    continued linearly from that edge."""
    b = min(max(beta, beta_lo), beta_hi)
    la = lever_arm_poly(b, p1, p2, p3, p4)
    xs = rod_position_poly(b, p1, p2, p3, p4)
    if b != beta:
        xs += la * (beta - b)
    return la, xs


@kernel
def compliance_force(delta, ddelta, half_gap, k, b):
    """Rod/surface attachment force [N] with an optional dead band (backlash).

    delta = x_r - x_s [m] (rod ahead of the surface attachment), ddelta its rate [m/s];
    half_gap = backlash/2 [m].  Outside the gap: F = k (delta -+ half_gap) + b ddelta; inside: 0.
    Positive F pushes the surface towards positive deflection and resists rod extension.
    Returns (F, elastic deflection [m], damping force [N]).
    """
    e = 0.0
    f = 0.0
    fd = 0.0
    engaged = True
    if delta > half_gap:
        e = delta - half_gap
    elif delta < -half_gap:
        e = delta + half_gap
    else:
        engaged = False
    if engaged:
        fd = b * ddelta
        f = k * e + fd
    return f, e, fd
