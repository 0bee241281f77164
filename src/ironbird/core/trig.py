"""Inline sine/cosine for the step: Cody-Waite range reduction and minimax polynomials.

libm calls cost more than the rest of a dq step; the step needs sin and cos of the electrical
angle and of the cogging angle.  ``sincos(a)`` reduces a to r in [-pi/4, pi/4] with
a = r + k pi/2 (pi/2 split in three parts, exact for |a| < 1e6 rad) and evaluates the
Taylor polynomials of degree 15 (sin) and 16 (cos) on r: truncation error < 1e-16 there,
checked against math.sin/cos in tests/core/test_trig.py.
"""

import numpy as np

from ironbird.core.jit import kernel

_TWO_OVER_PI = 0.6366197723675814
_PIO2_1 = 1.5707963267341256  # pi/2 split: first 33 bits
_PIO2_2 = 6.077100506506192e-11  # next 33 bits
_PIO2_3 = 2.0222662487959506e-21  # remainder

_S3 = -1.0 / 6.0
_S5 = 1.0 / 120.0
_S7 = -1.0 / 5040.0
_S9 = 1.0 / 362880.0
_S11 = -1.0 / 39916800.0
_S13 = 1.0 / 6227020800.0
_S15 = -1.0 / 1307674368000.0
_C2 = -0.5
_C4 = 1.0 / 24.0
_C6 = -1.0 / 720.0
_C8 = 1.0 / 40320.0
_C10 = -1.0 / 3628800.0
_C12 = 1.0 / 479001600.0
_C14 = -1.0 / 87178291200.0
_C16 = 1.0 / 20922789888000.0


@kernel
def sincos(a):
    """(sin a, cos a) for |a| < 1e6 rad without a library call.

    Branch-free: the quadrant q = k mod 4 (k = nearest integer to 2a/pi, kept as a float) picks
    and negates the polynomials through selects, so a loop over many angles vectorises
    (``core.soa``); the values are those of the textbook quadrant table."""
    k = np.floor(a * _TWO_OVER_PI + 0.5)
    r = ((a - k * _PIO2_1) - k * _PIO2_2) - k * _PIO2_3
    r2 = r * r
    s = r + r * r2 * (_S3 + r2 * (_S5 + r2 * (_S7 + r2 * (_S9 + r2 * (_S11 + r2 * (_S13 + r2 * _S15))))))
    c = 1.0 + r2 * (
        _C2 + r2 * (_C4 + r2 * (_C6 + r2 * (_C8 + r2 * (_C10 + r2 * (_C12 + r2 * (_C14 + r2 * _C16))))))
    )
    q = k - 4.0 * np.floor(0.25 * k)  # 0, 1, 2 or 3 exactly
    odd = q == 1.0 or q == 3.0
    sn = c if odd else s  # q: 0 (s, c)  1 (c, -s)  2 (-s, -c)  3 (-c, s)
    cs = s if odd else c
    sn = -sn if q >= 2.0 else sn
    cs = -cs if (q == 1.0 or q == 2.0) else cs
    return sn, cs
