"""Sensors: sampling, ADC quantisation and seeded PRBS noise (sections 5.4, 6.2).

Sensor dynamics are neglected (zero-order, section 5.4); what remains is quantisation to the ADC
least significant bit and, optionally, a pseudo-random binary sequence of +/- n LSB added before
quantisation (section 6.2).  The PRBS is a 31-bit Fibonacci LFSR (taps 31, 28), one bit per draw,
so two runs with the same seed are bit-identical.
"""

import math

from ironbird.core.jit import kernel


@kernel
def quantize(value, lsb):
    """Round ``value`` to the nearest multiple of ``lsb``."""
    return lsb * math.floor(value / lsb + 0.5)


@kernel
def prbs_next(reg):
    """Advance the LFSR. Returns (new register, +1.0 or -1.0)."""
    bit = ((reg >> 30) ^ (reg >> 27)) & 1
    reg = ((reg << 1) | bit) & 0x7FFFFFFF
    return reg, 1.0 if bit else -1.0
