"""EACU controller blocks: P-I with anti-windup and output limits, discrete filters (section 3.4, 5.4).

The cascade is position -> speed -> current.  Each P-I has output saturation and conditional
integration (the integrator freezes while the output is saturated and the error pushes it further
into saturation), and its integrator is additionally clamped to the output range.  Filters are
designed offline with scipy.signal (``ironbird.sim.coefficients``) and arrive here as coefficients.
"""

from ironbird.core.jit import kernel


@kernel
def pi_step(err, integ, kp, ki, dt, u_max):
    """One P-I update at sample period dt [s]. Returns (u, new integrator, saturated)."""
    u = kp * err + integ
    sat = True
    if u > u_max:
        if err < 0.0:
            integ += ki * err * dt
        u = u_max
        integ = min(integ, u_max)
    elif u < -u_max:
        if err > 0.0:
            integ += ki * err * dt
        u = -u_max
        integ = max(integ, -u_max)
    else:
        sat = False
        integ += ki * err * dt
        if integ > u_max:
            integ = u_max
        elif integ < -u_max:
            integ = -u_max
    return u, integ, sat


@kernel
def biquad(u, z1, z2, b0, b1, b2, a1, a2):
    """Second-order section, transposed direct form II. Returns (y, z1, z2)."""
    y = b0 * u + z1
    return y, b1 * u - a1 * y + z2, b2 * u - a2 * y


@kernel
def first_order(u, z1, b0, b1, a1):
    """First-order section, transposed direct form II. Returns (y, z1)."""
    y = b0 * u + z1
    return y, b1 * u - a1 * y
