"""Compiled frame work of the executive: scripted manoeuvre inputs, timed batch stepping of the EMAs,
simplified servos, per-step TET histogram -- one compiled call per frame, nothing allocated.

Manoeuvre (``ironbird rt``'s built-in script): for unit i with phase phi_i,

    command_i(t) = x0_i + env(t) A_i sin(w t + phi_i)
    load_i(t)    = env(t) M_i sin(w t + phi_i + HINGE_LAG)

a smooth sine per surface, phase-shifted from surface to surface, with ``env`` a raised-cosine
ramp-in over ``ramp_s`` so the script starts from rest.  The hinge moment lags the deflection a
little (mostly opposing, aiding near the reversals).  Inputs are set once per frame (the rig's
500 Hz exchange) and held for the frame's steps.
"""

import math

from ironbird.core.drivers.rig import lanes_frame, rows_frame
from ironbird.core.drivers.timed import hist_add, hist_add_cycles
from ironbird.core.jit import kernel
from ironbird.core.physics.servo import SU_CMD, SU_LOAD, servo_batch_step_n

M_X0, M_AMP, M_LOAD, M_OMEGA, M_PHASE = 0, 1, 2, 3, 4
N_MAN = 5
HINGE_LAG = 0.3  # rad

# frame record columns (the executive's ring buffer and its histograms)
R_LATE, R_TET, R_IDLE, R_WORK, R_SLEEP = 0, 1, 2, 3, 4
N_REC = 5


@kernel
def envelope(t, ramp):
    if ramp <= 0.0 or t >= ramp:
        return 1.0
    if t <= 0.0:
        return 0.0
    return 0.5 * (1.0 - math.cos(math.pi * t / ramp))


@kernel
def manoeuvre(U, man, SU, sman, t, ramp, col_pos, col_hinge):
    """Write the scripted commands and loads of time t into the input rows."""
    env = envelope(t, ramp)
    for a in range(U.shape[0]):
        ph = man[a, M_OMEGA] * t + man[a, M_PHASE]
        U[a, col_pos] = man[a, M_X0] + env * man[a, M_AMP] * math.sin(ph)
        U[a, col_hinge] = env * man[a, M_LOAD] * math.sin(ph + HINGE_LAG)
    for s in range(SU.shape[0]):
        ph = sman[s, M_OMEGA] * t + sman[s, M_PHASE]
        SU[s, SU_CMD] = sman[s, M_X0] + env * sman[s, M_AMP] * math.sin(ph)
        SU[s, SU_LOAD] = env * sman[s, M_LOAD] * math.sin(ph + HINGE_LAG)


@kernel
def rig_frame(
    X,
    KS,
    U,
    C,
    FL,
    Y,
    SS,
    SK,
    SP,
    SU,
    SY,
    man,
    sman,
    t,
    ramp,
    col_pos,
    col_hinge,
    drive,
    n,
    cyc,
    h_step,
    a_step,
    ns_per_tick,
    lanes,
    A0,
    NL,
    BB,
    UB,
    CB,
    net,
    NP,
    NS,
    NY,
    RF,
    KV,
    VT,
    IA,
    PA,
    NREC,
    PREC,
    pa,
):
    """One frame: inputs (when ``drive``), n steps of every EMA (``core.drivers.rig``: through the
        lane kernel when ``lanes``, else one by one; with the DC network when ``net``), n steps of
        every servo, step TETs into the histogram; EMA ``pa``'s outputs after every step into ``PREC``
    (the console's probe, ``rt.telemetry``; a 0-row PREC: none).  Returns the ticks of the EMA
    stepping."""
    if drive:
        manoeuvre(U, man, SU, sman, t, ramp, col_pos, col_hinge)
    if lanes:
        ticks = lanes_frame(
            X, KS, U, C, FL, Y, A0, NL, BB, UB, CB, n, cyc, net, NP, NS, NY, RF, KV, VT, IA, PA, NREC, PREC,
            pa,
        )  # fmt: skip
        hist_add_cycles(h_step, a_step, cyc, A0.shape[0], n, ns_per_tick)  # per lane
    else:
        ticks = rows_frame(X, KS, U, C, FL, Y, n, cyc, net, NP, NS, NY, RF, KV, VT, IA, PA, NREC, PREC, pa)
        hist_add_cycles(h_step, a_step, cyc, X.shape[0], n, ns_per_tick)
    servo_batch_step_n(SS, SK, SP, SU, SY, n)
    return ticks


@kernel
def record_frame(rec_k, rec, pos, k, late, tet, idle, work, sleep, H, A):
    """Frame k into the ring buffer (slot pos % len) and the per-column histograms (rows of H/A).
    ``sleep`` < 0 means the frame did not sleep (not added to its histogram)."""
    i = pos % rec_k.shape[0]
    rec_k[i] = k
    rec[i, R_LATE] = late
    rec[i, R_TET] = tet
    rec[i, R_IDLE] = idle
    rec[i, R_WORK] = work
    rec[i, R_SLEEP] = sleep
    hist_add(H[R_LATE], A[R_LATE], late)
    hist_add(H[R_TET], A[R_TET], tet)
    hist_add(H[R_IDLE], A[R_IDLE], idle)
    hist_add(H[R_WORK], A[R_WORK], work)
    if sleep >= 0.0:
        hist_add(H[R_SLEEP], A[R_SLEEP], sleep)
