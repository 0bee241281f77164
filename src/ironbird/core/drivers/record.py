"""Recording for data campaigns: anti-alias filter and decimation.

A campaign run feeds one input row per frame (``n_frame`` steps, the 500 Hz exchange rate of the
rig), filters the recorded outputs at the step rate with a cascade of second-order sections and
keeps every ``n_dec``-th filtered sample.

Filter (direct form II transposed, one section, coefficients normalised to a0 = 1)::

    y  = b0 u + z1
    z1 = b1 u - a1 y + z2
    z2 = b2 u - a2 y

``sos`` rows are ``(b0, b1, b2, a1, a2)``; the filter state ``z`` is ``(n_sig, n_sec, 2)``.
The filter starts in steady state at each signal's first step value (:func:`sos_steady`, the
``scipy.signal.sosfilt_zi`` start scaled by that value), so a signal that does not start at zero
(a temperature, the healthy backlash, a fault label) records no start-up transient of the filter.
A state that turns non-finite never reaches a record: ``core.step.guard`` after every step puts
the actuator in its safe state and counts the reset (``ks[K_RESET]``, the run's
``nonfinite_resets``), so every run writes all its records.
"""

from ironbird.core import layout as L
from ironbird.core.jit import kernel
from ironbird.core.step import guard, step


@kernel
def sos_filter(u, sos, z, j):
    """One sample of signal j through the section cascade; returns the filtered value."""
    v = u
    for s in range(sos.shape[0]):
        y = sos[s, 0] * v + z[j, s, 0]
        z[j, s, 0] = sos[s, 1] * v - sos[s, 3] * y + z[j, s, 1]
        z[j, s, 1] = sos[s, 2] * v - sos[s, 4] * y
        v = y
    return v


@kernel
def sos_steady(v, sos, z, j):
    """Set signal j's section states to the steady state of a constant input ``v`` (each section
    at its DC gain (b0 + b1 + b2) / (1 + a1 + a2), the next section fed with its output)."""
    for s in range(sos.shape[0]):
        g = (sos[s, 0] + sos[s, 1] + sos[s, 2]) / (1.0 + sos[s, 3] + sos[s, 4])
        yv = g * v
        z[j, s, 1] = sos[s, 2] * v - sos[s, 4] * yv
        z[j, s, 0] = yv - sos[s, 0] * v
        v = yv


@kernel
def record_run(x, ks, frames, c, fl, y, sig, flt, sos, z, out, n_frame, n_dec, acc):
    """Run one actuator: frame f's input row ``frames[f]`` drives steps ``f*n_frame ..``; signal
    ``y[sig[j]]``, filtered through ``sos`` where ``flt[j] != 0`` (continuous signals) and sampled
    otherwise (status words), is written to ``out[r, j]`` at every ``n_dec``-th step.
    ``acc[0]`` accumulates the DC energy throughput sum |p_dc| dt [J].  Returns the number of
    records written (``out.shape[0]``: the guard keeps every state finite).  The filter state
    ``z`` is set to the steady state of each signal's value at the first step (:func:`sos_steady`)."""
    dt = c[L.C_DT]
    n_rec = out.shape[0]
    r = 0
    left = n_dec
    first = True
    for f in range(frames.shape[0]):
        u = frames[f]
        for _ in range(n_frame):
            th0 = x[L.S_THETA_M]
            b0 = x[L.S_BETA_S]
            xs0 = x[L.S_XS]
            step(x, ks, u, c, fl, y)
            guard(x, ks, y, c, th0, b0, xs0)
            acc[0] += abs(y[L.Y_PDC]) * dt
            for j in range(sig.shape[0]):
                if flt[j] != 0:
                    if first:
                        sos_steady(y[sig[j]], sos, z, j)
                    y[sig[j]] = sos_filter(y[sig[j]], sos, z, j)
            first = False
            left -= 1
            if left == 0:
                left = n_dec
                if r < n_rec:
                    for j in range(sig.shape[0]):
                        out[r, j] = y[sig[j]]
                    r += 1
    return r
