"""Timed compiled loops and allocation-free statistics (section 6.1 TET measurements).

Each step is bracketed by two readings of the CPU cycle counter (``core.clock.read_cycles``,
~10 ns for the pair); ``cyc[k]`` receives the ticks of step k.  The bracket itself costs
``clock.empty_timed_loop`` ticks, which every reading includes (report it or subtract it).

Statistics kernels (``hist_*``) keep a log-linear histogram and an accumulator without allocating,
so that the real-time loop can update them every frame:

* values are in ns (float), negative values count in bin 0;
* bins 0..127 are 1 ns wide; above 128 ns each octave [2^(e-1), 2^e) has 64 bins (relative width
  1/128 .. 1/64, i.e. a quantile read from the histogram is within 1.6 % of the exact one);
* ``acc`` = [count, sum, max, min, sum of squares]: mean, max and min are exact.
"""

import math

import numpy as np

from ironbird.core import layout as L
from ironbird.core.clock import read_cycles
from ironbird.core.jit import kernel
from ironbird.core.step import guard, step

HIST_LINEAR = 128  # 1 ns bins below this
HIST_SUB = 64  # bins per octave above it
HIST_OCTAVES = 40  # up to 2^47 ns (~39 h); larger values land in the last bin
N_HIST_BINS = HIST_LINEAR + HIST_SUB * HIST_OCTAVES
A_COUNT, A_SUM, A_MAX, A_MIN, A_SUMSQ = 0, 1, 2, 3, 4
N_ACC = 5


def new_histogram():
    """(bins, acc) ready for ``hist_add`` (allocate once, before the loop)."""
    acc = np.zeros(N_ACC)
    acc[A_MAX] = -math.inf
    acc[A_MIN] = math.inf
    return np.zeros(N_HIST_BINS, dtype=np.int64), acc


@kernel
def hist_index(v):
    """Bin of value v [ns]."""
    if v < HIST_LINEAR:
        if v < 0.0:
            return 0
        return int(v)
    m, e = math.frexp(v)  # v = m 2^e, 0.5 <= m < 1, e >= 8
    i = HIST_LINEAR + (e - 8) * HIST_SUB + int((2.0 * m - 1.0) * HIST_SUB)
    if i >= N_HIST_BINS:
        return N_HIST_BINS - 1
    return i


@kernel
def hist_bin_edges(i):
    """(lower edge, width) of bin i [ns]."""
    if i < HIST_LINEAR:
        return float(i), 1.0
    o = (i - HIST_LINEAR) // HIST_SUB
    s = (i - HIST_LINEAR) % HIST_SUB
    base = 2.0 ** (o + 7)
    w = base / HIST_SUB
    return base + s * w, w


@kernel
def hist_add(h, acc, v):
    """Add one value [ns] (NaN is ignored)."""
    if v != v:
        return
    h[hist_index(v)] += 1
    acc[A_COUNT] += 1.0
    acc[A_SUM] += v
    acc[A_SUMSQ] += v * v
    if v > acc[A_MAX]:
        acc[A_MAX] = v
    if v < acc[A_MIN]:
        acc[A_MIN] = v


@kernel
def hist_add_cycles(h, acc, cyc, rows, n, ns_per_tick):
    """Add the first n entries of the first ``rows`` rows of a 2-D int64 cycle array, in ns."""
    for a in range(rows):
        for k in range(n):
            hist_add(h, acc, cyc[a, k] * ns_per_tick)


@kernel
def hist_add_array(h, acc, values):
    """Add every value of a 1-D float array [ns]."""
    for k in range(values.shape[0]):
        hist_add(h, acc, values[k])


@kernel
def hist_quantile(h, acc, q):
    """Quantile q (0..1) from the histogram, interpolated inside its bin and clipped to the exact
    min/max; NaN when empty."""
    n = 0
    for i in range(h.shape[0]):
        n += h[i]
    if n == 0:
        return math.nan
    if q <= 0.0:
        return acc[A_MIN]
    if q >= 1.0:
        return acc[A_MAX]
    target = q * n
    cum = 0
    for i in range(h.shape[0]):
        c = h[i]
        if c > 0 and cum + c >= target:
            lo, w = hist_bin_edges(i)
            v = lo + w * (target - cum) / c
            if v > acc[A_MAX]:
                v = acc[A_MAX]
            if v < acc[A_MIN]:
                v = acc[A_MIN]
            return v
        cum += c
    return acc[A_MAX]


# ---- timed stepping ----------------------------------------------------------------------------------
@kernel
def timed_run(x, ks, inputs, c, fl, y, cyc):
    """Like ``drivers.run.run_silent`` (row k of inputs drives step k) with cyc[k] = ticks of step k."""
    for k in range(inputs.shape[0]):
        t0 = read_cycles()
        step(x, ks, inputs[k], c, fl, y)
        t1 = read_cycles()
        cyc[k] = t1 - t0


@kernel
def timed_batch_step_n(X, KS, U, C, FL, Y, n, cyc):
    """Batch of actuators (rows of the 2-D arrays, see ``core.drivers.batch``), n steps each with held
    inputs; cyc[a, k] = ticks of step k of actuator a.  Returns the total ticks of the call."""
    t_start = read_cycles()
    for a in range(X.shape[0]):
        x = X[a]
        ks = KS[a]
        u = U[a]
        c = C[a]
        fl = FL[a]
        y = Y[a]
        th0 = x[L.S_THETA_M]
        b0 = x[L.S_BETA_S]
        xs0 = x[L.S_XS]
        for k in range(n):
            t0 = read_cycles()
            step(x, ks, u, c, fl, y)
            t1 = read_cycles()
            cyc[a, k] = t1 - t0
        guard(x, ks, y, c, th0, b0, xs0)  # once per frame, outside the per-step TET
    return read_cycles() - t_start


@kernel
def timed_batch_frames(X, KS, trace, offsets, C, FL, Y, n, cyc_frames):
    """Capacity measurement: ``cyc_frames.shape[0]`` frames of n steps for every actuator of the
    batch; actuator a at global step g is driven by ``trace[(offsets[a] + g) % len(trace)]``
    (one recorded input trace, phase-shifted per actuator).  cyc_frames[f] = ticks of frame f."""
    n_trace = trace.shape[0]
    for f in range(cyc_frames.shape[0]):
        t0 = read_cycles()
        g0 = f * n
        for a in range(X.shape[0]):
            x = X[a]
            ks = KS[a]
            c = C[a]
            fl = FL[a]
            y = Y[a]
            k = (offsets[a] + g0) % n_trace
            for _ in range(n):
                step(x, ks, trace[k], c, fl, y)
                k += 1
                if k == n_trace:
                    k = 0
        cyc_frames[f] = read_cycles() - t0
