"""A campaign worker's own driver of the lane kernel: ``sim.batch.simulate_batch`` without its
per-call costs, for a worker that runs on one core.

``simulate_batch`` (``sim.lanes.run_soa``) packs a batch into fresh block arrays (the records
alone are ``n_records x n_signals x core.soa.W`` doubles, 18 MB for 4 s at 1 kHz) and runs the
blocks through ``core.soa.soa_record``, whose ``prange`` needs Numba's threading layer (GNU
OpenMP here, which a process must not fork after using).  A campaign worker with one thread
does the same packing into arrays it keeps from batch to batch and calls the block kernel
``core.soa.soa_record_block`` directly, block after block, so

* the arrays are allocated (and their pages faulted in) once per worker, not once per batch;
* the records are copied once, from the block into one row per (signal, run), in chunks that
  stay in the cache (0.22 instead of 0.73 ms per run of 4000 records of 17 signals);
* no threading layer is started: the fork server of the local workers loads the compiled block
  kernel once (:func:`warm_up_blocks`) and every worker forked from it inherits it, instead of
  each worker loading the kernels from Numba's cache (about 0.5 CPU-s per worker).

The records are bit for bit those of ``simulate_batch`` (``tests/campaign/test_campaign_blocks.py``):
the same kernel on the same block contents.  The anti-alias design is kept per (order, rate).
"""

from __future__ import annotations

import math
from time import perf_counter, process_time

import numpy as np

from ironbird.core import layout as L
from ironbird.core import soa as K
from ironbird.sim import batch as B
from ironbird.sim.recording import anti_alias_sos, decimation

_SOS: dict = {}
_CHUNK = 64  # records per chunk of the block-to-rows copy (64 x n_signals x W doubles: L2)
_BUFFERS: dict = {}


def _sos(order: int, record_rate_hz: float, step_rate_hz: float) -> np.ndarray:
    key = (order, float(record_rate_hz), float(step_rate_hz))
    if key not in _SOS:
        _SOS[key] = anti_alias_sos(order, record_rate_hz, step_rate_hz)
    return _SOS[key]


def _buffers(n_frames: int, n_rec: int, n_sig: int, n_zf: int) -> dict:
    """This process's block arrays for one shape (the last shape's are released)."""
    key = (n_frames, n_rec, n_sig, n_zf)
    buf = _BUFFERS.get(key)
    if buf is None:
        _BUFFERS.clear()
        w = K.W
        buf = _BUFFERS[key] = {
            "B": np.zeros(K.N_ROWS * w),
            "F": np.zeros((n_frames, L.N_INPUTS * w)),
            "C": np.zeros(K.N_SCALAR_COEFFS * w),
            "CA": np.zeros((w, L.N_COEFFS)),
            "Z": np.zeros(n_zf * w),
            "OUT": np.zeros((n_rec, n_sig, w)),
            "ACC": np.zeros(w),
            "WR": np.zeros(w, dtype=np.int64),
        }
    return buf


def _run_block(group, sig, flt, sos, n_rec, n_frame, n_dec, signals, calls: dict) -> list:
    """One block of at most W lanes, packed as ``sim.lanes.run_soa`` packs a block."""
    w = K.W
    n = len(group)
    n_frames = group[0].frames.shape[0]
    buf = _buffers(n_frames, n_rec, sig.size, sos.shape[0] * 2 * sig.size)
    Bk, F, C, CA = buf["B"], buf["F"], buf["C"], buf["CA"]
    for a in (Bk, F, C, CA, buf["Z"], buf["ACC"], buf["WR"]):
        a.fill(0)
    B2 = Bk.reshape(K.N_ROWS, w)
    F3 = F.reshape(n_frames, L.N_INPUTS, w)
    C2 = C.reshape(K.N_SCALAR_COEFFS, w)
    for l, p in enumerate(group):
        m = p.model
        B2[: L.N_STATES, l] = m.x
        B2[K.R_K : K.R_K + L.N_KSTATES, l] = m.ks
        B2[K.R_Y : K.R_Y + L.N_OUTPUTS, l] = m.y
        F3[:, :, l] = p.frames
        C2[:, l] = m.coefficients[: K.N_SCALAR_COEFFS]
        CA[l] = m.coefficients
    out, acc, wr = buf["OUT"], buf["ACC"], buf["WR"]
    w0, c0 = perf_counter(), process_time()
    K.soa_record_block(
        Bk, F, C, CA, n, group[0].model.flags, sig, flt, sos, buf["Z"], out, n_frame, n_dec, acc, wr
    )
    calls["call_s"] += perf_counter() - w0
    calls["call_cpu_s"] += process_time() - c0
    # the records as one row per (signal, lane), copied in chunks of records that stay in the
    # cache (a column of the block is strided by n_signals x W doubles: copied column by column
    # every element is a cache miss, 3x slower); each run's signal is then a row of it
    n_sig = sig.size
    flat = out.reshape(n_rec, n_sig * w)
    rows = np.empty((n_sig * w, n_rec))
    for r0 in range(0, n_rec, _CHUNK):
        rows[:, r0 : r0 + _CHUNK] = flat[r0 : r0 + _CHUNK].T
    by_lane = rows.reshape(n_sig, w, n_rec)
    results = []
    for l, p in enumerate(group):
        p.model.x[:] = B2[: L.N_STATES, l]
        p.model.ks[:] = B2[K.R_K : K.R_K + L.N_KSTATES, l].astype(np.int64)
        p.model.y[:] = B2[K.R_Y : K.R_Y + L.N_OUTPUTS, l]
        # (n_rec, n_sig) whose columns are contiguous rows: B._result keeps them without a copy
        lane = by_lane[:, l, :].T
        results.append(B._result(p, int(wr[l]), n_rec, n_dec, lane, signals, float(acc[l])))
    return results


def simulate_blocks(
    instances, signals, record_rate_hz: float, anti_alias_order: int = 4, timings: dict | None = None
) -> list:
    """``sim.batch.simulate_batch(instances, signals, record_rate_hz, anti_alias_order,
    timings=timings)`` on this thread alone: the same results (``InstanceResult`` in instance
    order) and the same ``timings`` keys, plus ``call_s`` / ``call_cpu_s``: the compiled block
    kernel's calls alone (of ``kernel_s``)."""
    w0, c0 = perf_counter(), process_time()
    if not (isinstance(anti_alias_order, int) and 0 <= anti_alias_order <= 8):
        raise ValueError(f"anti_alias_order: {anti_alias_order!r}; allowed: integer 0..8")
    signals = list(signals)
    sig, flt = B._signal_indices(signals)
    prepared = [B.Prepared(inst) for inst in instances]
    w1, c1 = perf_counter(), process_time()
    results: list = [None] * len(prepared)
    calls = {"call_s": 0.0, "call_cpu_s": 0.0}
    groups: dict[tuple, list[int]] = {}
    for i, p in enumerate(prepared):
        groups.setdefault((p.step_rate_hz, p.frames.shape[0]), []).append(i)
    for (rate, n_frames), idx in groups.items():
        n_frame = int(round(rate / B.FRAME_RATE_HZ))
        if abs(rate / B.FRAME_RATE_HZ - n_frame) > 1e-9:
            raise ValueError(
                f"controller.step_rate_hz: {rate:g} Hz is not a multiple of the "
                f"{B.FRAME_RATE_HZ:g} Hz frame rate"
            )
        n_dec = decimation(record_rate_hz, rate)
        n_rec = n_frames * n_frame // n_dec
        sos = _sos(anti_alias_order, record_rate_hz, rate)
        flags = prepared[idx[0]].model.flags
        for i in idx:
            if not np.array_equal(prepared[i].model.flags, flags):
                raise ValueError("run_soa: every instance of a group must have the same level")
        # as many lanes per block as run_soa gives one thread
        per = int(min(K.W, max(1, len(idx))))
        for k in range(math.ceil(len(idx) / per)):
            part = idx[k * per : (k + 1) * per]
            res = _run_block(
                [prepared[i] for i in part], sig, flt, sos, n_rec, n_frame, n_dec, signals, calls
            )
            for i, r in zip(part, res):
                results[i] = r
    if timings is not None:
        w2, c2 = perf_counter(), process_time()
        for key, v in (
            ("prepare_s", w1 - w0),
            ("prepare_cpu_s", c1 - c0),
            ("kernel_s", w2 - w1),
            ("kernel_cpu_s", c2 - c1),
            ("call_s", calls["call_s"]),
            ("call_cpu_s", calls["call_cpu_s"]),
        ):
            timings[key] = timings.get(key, 0.0) + v
    return results


def warm_up_blocks() -> None:
    """Load the compiled block kernel (and the model's small kernels) into this process with a
    one-frame run, without starting Numba's threading layer: run in the local workers' fork
    server, whose forked workers then share the loaded machine code."""
    from ironbird.params import load_params

    inst = B.Instance(load_params(), "full", np.zeros((1, L.N_INPUTS)))
    simulate_blocks([inst], ["i_q_a"], 1000.0)
