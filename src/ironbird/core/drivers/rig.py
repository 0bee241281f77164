"""The compiled frame of a rig's EMAs: one by one (rows) or through the lane kernel (``core.soa``).

Both paths advance every actuator of a rig by n steps with its held input row and give the same
bits (``tests/rt/test_rt_lanes.py``): the lane kernel is ``core.step.step`` reorganised across
lanes, and both paths apply the non-finite guard (``core.step.guard``) after every step, from the
positions at the start of that step.

Rows
    ``X, KS, U, C, FL, Y`` of ``rt.batch.ModelBatch`` (one row per actuator).  ``rows_frame`` steps
    them actuator after actuator, or step after step (every actuator's step k, then step k + 1)
    when a DC network couples them (``net != 0``).

Lanes
    The actuators of one contiguous run of rows with the same level flags are cut into blocks of
    at most ``core.soa.W`` lanes.  Block b holds rows ``A0[b] .. A0[b] + NL[b] - 1``: its states,
    counters and outputs in ``BB[b]`` (the ``core.soa`` block layout, row r of lane l at
    ``r * W + l``), its inputs in ``UB[b]``, its scalar coefficients in ``CB[b]``; the fault maps
    are read from the rows ``C[A0[b]:A0[b] + NL[b]]`` themselves.  The block arrays are the
    actuators' state during a run: ``lanes_frame`` packs the input rows ``U`` into ``UB`` at the
    start of the frame and unpacks the states, counters and outputs into ``X, KS, Y`` at its end
    (``lanes_pack`` loads everything, e.g. after ``X`` or ``C`` were edited from outside).

DC network (``core.physics.dc_network``)
    With ``net != 0`` every step of every actuator is followed by one step of the rig's DC
    network, fed with the actuators' DC power ``y[Y_PDC]``; it returns each actuator's terminal
    voltage for the next step, which is written into the actuator's supply coefficients
    (``dc_network.supply_coefficients``: ``C_VDC``, ``C_INV_VDC``, ``C_VMAX``, ``C_VERR``,
    ``C_DEVSHARE``, ``C_VFW``) -- in the rows (rows path) or in the lanes of ``CB`` (lanes path,
    copied to the rows at the end of the frame).

Timing: ``cyc[a, k]`` (rows) are the ticks of step k of actuator a; ``cyc[b, k]`` (lanes) the
ticks of step k of block b divided by its lanes (the block's time per actuator-step, so that
both kernels' ``cyc`` mean the time of one EMA step).  The guard, the network and the packing are outside
the timed brackets; the functions return the ticks of the whole call.  Nothing is allocated.
"""

from ironbird.core import layout as L
from ironbird.core import soa as S
from ironbird.core.clock import read_cycles
from ironbird.core.jit import kernel
from ironbird.core.physics.dc_network import network_step, supply_coefficients
from ironbird.core.step import guard, step

W = S.W


@kernel
def _set_supply_row(c, v, kv):
    """Supply coefficients of one actuator's row for terminal voltage v [V]."""
    (
        c[L.C_VDC],
        c[L.C_INV_VDC],
        c[L.C_VMAX],
        c[L.C_VERR],
        c[L.C_DEVSHARE],
        c[L.C_VFW],
    ) = supply_coefficients(v, kv)


@kernel
def _record(NREC, k, NY):
    """The network outputs of step k into row k of NREC (when it has that row)."""
    if k < NREC.shape[0]:
        for i in range(NY.shape[0]):
            NREC[k, i] = NY[i]


@kernel
def _probe(PREC, k, y):
    """Console probe (``rt.telemetry``, 12 kHz recording of one actuator): the outputs ``y`` of
    step k into row k of PREC (when it has that row; a 0-row PREC: no probe)."""
    if k < PREC.shape[0]:
        for i in range(y.shape[0]):
            PREC[k, i] = y[i]


@kernel
def _probe_lane(PREC, k, B, l):
    """The same from lane l of a block (its outputs ``R_Y + i`` at ``(R_Y + i) * W + l``)."""
    if k < PREC.shape[0]:
        for i in range(PREC.shape[1]):
            PREC[k, i] = B[(S.R_Y + i) * W + l]


@kernel
def set_supply_rows(C, VT, KV):
    """Every row's supply coefficients for its terminal voltage ``VT[a]`` [V]."""
    for a in range(C.shape[0]):
        _set_supply_row(C[a], VT[a], KV[a])


@kernel
def rows_frame(X, KS, U, C, FL, Y, n, cyc, net, NP, NS, NY, RF, KV, VT, IA, P, NREC, PREC, pa):
    """n steps of every actuator (one by one), with the DC network when ``net != 0`` (its outputs
    after step k into ``NREC[k]`` when ``NREC`` has n rows; actuator ``pa``'s outputs after step k
    into ``PREC[k]``, the console's probe, when PREC has n rows).  Returns the ticks of the call."""
    t_start = read_cycles()
    na = X.shape[0]
    if net == 0:
        for a in range(na):
            x = X[a]
            ks = KS[a]
            u = U[a]
            c = C[a]
            fl = FL[a]
            y = Y[a]
            for k in range(n):
                th0 = x[L.S_THETA_M]
                b0 = x[L.S_BETA_S]
                xs0 = x[L.S_XS]
                t0 = read_cycles()
                step(x, ks, u, c, fl, y)
                t1 = read_cycles()
                cyc[a, k] = t1 - t0
                guard(x, ks, y, c, th0, b0, xs0)
                if a == pa:  # console probe (rt.telemetry), outside the timed bracket
                    _probe(PREC, k, y)
        return read_cycles() - t_start
    for k in range(n):
        for a in range(na):
            x = X[a]
            ks = KS[a]
            c = C[a]
            y = Y[a]
            th0 = x[L.S_THETA_M]
            b0 = x[L.S_BETA_S]
            xs0 = x[L.S_XS]
            t0 = read_cycles()
            step(x, ks, U[a], c, FL[a], y)
            t1 = read_cycles()
            cyc[a, k] = t1 - t0
            guard(x, ks, y, c, th0, b0, xs0)
            if a == pa:  # console probe (rt.telemetry)
                _probe(PREC, k, y)
            P[a] = y[L.Y_PDC]
        network_step(NP, NS, NY, RF, P, VT, IA, na)
        _record(NREC, k, NY)
        for a in range(na):
            _set_supply_row(C[a], VT[a], KV[a])
    return read_cycles() - t_start


@kernel
def lanes_pack(X, KS, Y, U, C, A0, NL, BB, UB, CB):
    """Load the blocks from the rows: states, counters, outputs, inputs, scalar coefficients."""
    for b in range(A0.shape[0]):
        B = BB[b]
        Ub = UB[b]
        Cb = CB[b]
        for l in range(NL[b]):
            a = A0[b] + l
            for i in range(L.N_STATES):
                B[i * W + l] = X[a, i]
            for i in range(L.N_KSTATES):
                B[(S.R_K + i) * W + l] = float(KS[a, i])
            for i in range(L.N_OUTPUTS):
                B[(S.R_Y + i) * W + l] = Y[a, i]
            for i in range(L.N_INPUTS):
                Ub[i * W + l] = U[a, i]
            for i in range(S.N_SCALAR_COEFFS):
                Cb[i * W + l] = C[a, i]


@kernel
def lanes_unpack(BB, A0, NL, X, KS, Y):
    """States, counters and outputs of the blocks into the rows."""
    for b in range(A0.shape[0]):
        B = BB[b]
        for l in range(NL[b]):
            a = A0[b] + l
            for i in range(L.N_STATES):
                X[a, i] = B[i * W + l]
            for i in range(L.N_KSTATES):
                KS[a, i] = int(B[(S.R_K + i) * W + l])
            for i in range(L.N_OUTPUTS):
                Y[a, i] = B[(S.R_Y + i) * W + l]


@kernel
def lanes_frame(
    X, KS, U, C, FL, Y, A0, NL, BB, UB, CB, n, cyc, net, NP, NS, NY, RF, KV, VT, IA, P, NREC, PREC, pa
):
    """n steps of every actuator through the lane kernel (``core.soa.soa_step`` per block), with the
    DC network when ``net != 0``; rows in, rows out (see the module text); actuator ``pa``'s
    outputs after step k into ``PREC[k]`` (the console's probe) when PREC has n rows.  Returns the
    ticks."""
    t_start = read_cycles()
    nb = A0.shape[0]
    na = X.shape[0]
    for b in range(nb):  # the inputs of the frame
        Ub = UB[b]
        for l in range(NL[b]):
            a = A0[b] + l
            for i in range(L.N_INPUTS):
                Ub[i * W + l] = U[a, i]
    if net == 0:  # block after block: a block's ~150 KB stay in L2 over its n steps
        for b in range(nb):
            a0 = A0[b]
            m = NL[b]
            pl = pa - a0 if a0 <= pa < a0 + m else -1  # console probe: its lane in this block
            for k in range(n):
                t0 = read_cycles()
                S.soa_step(BB[b], UB[b], CB[b], C[a0 : a0 + m], m, FL[a0])
                t1 = read_cycles()
                cyc[b, k] = (t1 - t0) // m
                if pl >= 0:
                    _probe_lane(PREC, k, BB[b], pl)
        lanes_unpack(BB, A0, NL, X, KS, Y)
        return read_cycles() - t_start
    for k in range(n):  # coupled by the network: step after step
        for b in range(nb):
            a0 = A0[b]
            m = NL[b]
            t0 = read_cycles()
            S.soa_step(BB[b], UB[b], CB[b], C[a0 : a0 + m], m, FL[a0])
            t1 = read_cycles()
            cyc[b, k] = (t1 - t0) // m
            if a0 <= pa < a0 + m:  # console probe
                _probe_lane(PREC, k, BB[b], pa - a0)
        if net != 0:
            for b in range(nb):
                B = BB[b]
                for l in range(NL[b]):
                    P[A0[b] + l] = B[(S.R_Y + L.Y_PDC) * W + l]
            network_step(NP, NS, NY, RF, P, VT, IA, na)
            _record(NREC, k, NY)
            for b in range(nb):
                Cb = CB[b]
                for l in range(NL[b]):
                    a = A0[b] + l
                    (
                        Cb[L.C_VDC * W + l],
                        Cb[L.C_INV_VDC * W + l],
                        Cb[L.C_VMAX * W + l],
                        Cb[L.C_VERR * W + l],
                        Cb[L.C_DEVSHARE * W + l],
                        Cb[L.C_VFW * W + l],
                    ) = supply_coefficients(VT[a], KV[a])
    lanes_unpack(BB, A0, NL, X, KS, Y)
    if net != 0:
        for a in range(na):
            _set_supply_row(C[a], VT[a], KV[a])
    return read_cycles() - t_start


@kernel
def capacity_lanes_frames(X, KS, U, C, FL, Y, A0, NL, BB, UB, CB, trace, offsets, n, cyc_frames):
    """Capacity measurement through the lane kernel (``core.drivers.timed.timed_batch_frames``'s
    frames): ``cyc_frames.shape[0]`` frames of n steps; actuator a's input row for frame f is
    ``trace[(offsets[a] + f n) % len(trace)]``, held for the frame (as the rig holds its inputs)."""
    n_trace = trace.shape[0]
    for f in range(cyc_frames.shape[0]):
        t0 = read_cycles()
        g0 = f * n
        for b in range(A0.shape[0]):
            Ub = UB[b]
            for l in range(NL[b]):
                a = A0[b] + l
                r = trace[(offsets[a] + g0) % n_trace]
                for i in range(L.N_INPUTS):
                    Ub[i * W + l] = r[i]
        for b in range(A0.shape[0]):  # as lanes_frame without a network: block after block
            a0 = A0[b]
            m = NL[b]
            for _ in range(n):
                S.soa_step(BB[b], UB[b], CB[b], C[a0 : a0 + m], m, FL[a0])
        lanes_unpack(BB, A0, NL, X, KS, Y)
        cyc_frames[f] = read_cycles() - t0


@kernel
def capacity_rows_frames(X, KS, U, C, FL, Y, trace, offsets, n, cyc_frames):
    """The same frames one actuator after the other (``step`` and the per-step guard), inputs held
    for the frame."""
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
            u = trace[(offsets[a] + g0) % n_trace]
            for _ in range(n):
                th0 = x[L.S_THETA_M]
                b0 = x[L.S_BETA_S]
                xs0 = x[L.S_XS]
                step(x, ks, u, c, fl, y)
                guard(x, ks, y, c, th0, b0, xs0)
        cyc_frames[f] = read_cycles() - t0
