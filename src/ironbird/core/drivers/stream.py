"""The chunked driver of long runs: N steps in one compiled call, handing back a decimated chunk.

A long run (``sim.simulate.simulate_stream``, ``ironbird simulate --record-rate``) calls
:func:`record_chunk` once per chunk of input rows; the state, the anti-alias filter state ``z``
and the step counter ``st`` carry over from one call to the next, so the record of a run does not
depend on how it is cut into chunks, and memory holds one chunk whatever the duration.

Each step is the step of ``core.drivers.run.run`` (energies at the start of the step, then the
step and the non-finite guard), so that the record at ``n_dec = 1`` is the full-rate record of
``run``.  A recorded signal is entry ``sig[j]`` of the step's output vector ``y`` when
``sig[j] < len(y)``, else input column ``sig[j] - len(y)`` of the step's input row.  Continuous
signals (``flt[j] != 0``) go through the campaigns' anti-alias filter
(``core.drivers.record.sos_filter``, a cascade of second-order sections) at the step rate; whole
valued ones (modes, flags, status words) are sampled.  The filter starts in steady state at the
first step's value (:func:`sos_steady`), so a run that starts at rest records no start-up
transient of the filter.  Steps ``0, n_dec, 2 n_dec, ...`` of the run (counted in ``st[0]``) are
recorded: record ``r`` is at ``t = r n_dec dt``.
"""

from ironbird.core import layout as L
from ironbird.core.drivers.record import sos_filter, sos_steady
from ironbird.core.jit import kernel
from ironbird.core.step import energy_outputs, guard, step


@kernel
def record_chunk(x, ks, inputs, c, fl, y, sig, flt, sos, z, out, n_dec, st, acc):
    """One step per row of ``inputs``; every step whose run index ``st[0]`` is a multiple of
    ``n_dec`` writes its (filtered) signals to the next row of ``out``.  ``acc[0]`` accumulates the
    DC energy throughput sum |p_dc| dt [J].  Returns the number of rows written (``out`` must have
    at least ceil(rows / n_dec) rows)."""
    dt = c[L.C_DT]
    ny = y.shape[0]
    r = 0
    for k in range(inputs.shape[0]):
        u = inputs[k]
        energy_outputs(x, c, fl, y)
        th0 = x[L.S_THETA_M]
        b0 = x[L.S_BETA_S]
        xs0 = x[L.S_XS]
        step(x, ks, u, c, fl, y)
        guard(x, ks, y, c, th0, b0, xs0)
        acc[0] += abs(y[L.Y_PDC]) * dt
        first = st[0] == 0
        rec = st[0] % n_dec == 0
        for j in range(sig.shape[0]):
            s = sig[j]
            v = y[s] if s < ny else u[s - ny]
            if flt[j] != 0:
                if first:
                    sos_steady(v, sos, z, j)
                v = sos_filter(v, sos, z, j)
            if rec:
                out[r, j] = v
        if rec:
            r += 1
        st[0] += 1
    return r
