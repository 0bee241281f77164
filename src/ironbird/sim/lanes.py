"""Python side of the lane kernel ``core.soa``: pack prepared instances into blocks of lanes.

Instances are packed column-wise into blocks of ``lanes`` columns (a multiple of 8, the AVX-512
width for float64); a last, partly filled block is padded with copies of its first lane, whose
results are dropped.  Blocks run in parallel on Numba threads (``numba.set_num_threads``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from ironbird.core import layout as L
from ironbird.core import soa as K

MAX_LANES = K.W


def lanes_for(n: int, threads: int) -> int:
    """Lanes per block: enough blocks to keep every thread busy, at most ``core.soa.W``."""
    return int(min(MAX_LANES, max(1, math.ceil(n / max(1, threads)))))


def run_soa(group, sig, flt, sos, n_rec, n_frame, n_dec, lanes: int | None = None):
    """Record a group of ``sim.batch.Prepared`` instances (same level, step rate and frame count).
    Returns (records (n, n_rec, n_sig), records written (n,), DC throughput [J] (n,)) and leaves
    each instance's model arrays in their final state."""
    n = len(group)
    flags = group[0].model.flags
    for p in group:
        if not np.array_equal(p.model.flags, flags):
            raise ValueError("run_soa: every instance of a group must have the same level")
    per = lanes or lanes_for(n, numba.get_num_threads())
    if not 1 <= per <= K.W:
        raise ValueError(f"lanes: {per}; allowed: 1..{K.W}")
    nb = math.ceil(n / per)
    w = K.W
    n_frames = group[0].frames.shape[0]
    n_sig = sig.size
    BB = np.zeros((nb, K.N_ROWS, w))
    FB = np.zeros((nb, n_frames, L.N_INPUTS, w))
    CB = np.zeros((nb, K.N_SCALAR_COEFFS, w))
    CAB = np.zeros((nb, w, L.N_COEFFS))
    NL = np.zeros(nb, dtype=np.int64)
    ZB = np.zeros((nb, n_sig * sos.shape[0] * 2 * w))
    OUTB = np.zeros((nb, n_rec, n_sig, w))
    ACCB = np.zeros((nb, w))
    WB = np.zeros((nb, w), dtype=np.int64)
    for k, p in enumerate(group):
        b, l = divmod(k, per)
        m = p.model
        NL[b] += 1
        BB[b, : L.N_STATES, l] = m.x
        BB[b, K.R_K : K.R_K + L.N_KSTATES, l] = m.ks
        BB[b, K.R_Y : K.R_Y + L.N_OUTPUTS, l] = m.y
        FB[b, :, :, l] = p.frames
        CB[b, :, l] = m.coefficients[: K.N_SCALAR_COEFFS]
        CAB[b, l] = m.coefficients
    K.soa_record(
        BB.reshape(nb, -1),
        FB.reshape(nb, n_frames, -1),
        CB.reshape(nb, -1),
        CAB,
        NL,
        flags,
        sig,
        flt,
        sos,
        ZB,
        OUTB,
        n_frame,
        n_dec,
        ACCB,
        WB,
    )
    outs = np.empty((n, n_rec, n_sig))
    written = np.empty(n, dtype=np.int64)
    acc = np.empty(n)
    for k, p in enumerate(group):
        b, l = divmod(k, per)
        outs[k] = OUTB[b, :, :, l]
        written[k] = WB[b, l]
        acc[k] = ACCB[b, l]
        p.model.x[:] = BB[b, : L.N_STATES, l]
        p.model.ks[:] = BB[b, K.R_K : K.R_K + L.N_KSTATES, l].astype(np.int64)
        p.model.y[:] = BB[b, K.R_Y : K.R_Y + L.N_OUTPUTS, l]
    return outs, written, acc
