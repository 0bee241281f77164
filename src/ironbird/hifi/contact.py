"""Smooth unilateral contacts: elastic endstops and the rod-end dead band (backlash).

r_w(x) = (x + sqrt(x^2 + w^2)) / 2 is a smooth ramp max(x, 0) (width w) with r_w(x) - r_w(-x) = x
exactly, and potential R_w(x) = (x^2 + x sqrt(x^2 + w^2) + w^2 asinh(x/w)) / 4, R_w' = r_w.
Its slope s_w(x) = r_w'(x) in (0, 1) gates the contact damping.

* Endstop: penetration d, force k r_w(d) + b v s_w(d), energy k R_w(d), dissipation b v^2 s_w(d).
* Dead band of half width h on the deflection g: F = k [r_w(g - h) - r_w(-g - h)], energy
  k [R_w(g - h) + R_w(-g - h)]; for h = 0 this is exactly k g and k g^2 / 2.
"""

import math

from ironbird.core.jit import python_error_kernel


@python_error_kernel
def ramp(x, w):
    """Smooth max(x, 0)."""
    return 0.5 * (x + math.sqrt(x * x + w * w))


@python_error_kernel
def ramp_slope(x, w):
    """d ramp / dx in (0, 1): the smooth contact indicator."""
    return 0.5 * (1.0 + x / math.sqrt(x * x + w * w))


@python_error_kernel
def ramp_potential(x, w):
    """Integral of ``ramp`` (an additive constant aside)."""
    q = math.sqrt(x * x + w * w)
    return 0.25 * (x * x + x * q + w * w * math.asinh(x / w))


@python_error_kernel
def endstop(pos, vel, lo, hi, k, b, w):
    """Force of two elastic endstops at lo/hi on a body at pos moving at vel.
    Returns (force, elastic energy, damping power, contact indicator -1/0/+1)."""
    d_hi = pos - hi
    d_lo = lo - pos
    s_hi = ramp_slope(d_hi, w)
    s_lo = ramp_slope(d_lo, w)
    f = -k * ramp(d_hi, w) - b * vel * s_hi + k * ramp(d_lo, w) - b * vel * s_lo
    e = k * (ramp_potential(d_hi, w) + ramp_potential(d_lo, w))
    p_d = b * vel * vel * (s_hi + s_lo)
    contact = 1 if d_hi > 0.0 else (-1 if d_lo > 0.0 else 0)
    return f, e, p_d, contact


@python_error_kernel
def dead_band(g, half_gap, k, w):
    """Force and energy of a contact spring k with free play +-half_gap on deflection g."""
    f = k * (ramp(g - half_gap, w) - ramp(-g - half_gap, w))
    e = k * (ramp_potential(g - half_gap, w) + ramp_potential(-g - half_gap, w))
    return f, e
