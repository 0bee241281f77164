"""Many recorded runs at once: the bridge between campaign runs and the recording kernels.

An :class:`Instance` is one actuator run: a validated parameter set, a fidelity level and one
input row per 2 ms frame (500 Hz, the rig's exchange rate), each held for the frame's steps.
:func:`simulate_batch` records the requested outputs, anti-alias filtered (Butterworth, cutoff
0.8 x the record Nyquist frequency, at the step rate) and decimated to ``record_rate_hz``.

Two kernels give bit-identical records:

* ``"single"`` -- each instance after the other through ``core.drivers.record.record_run``, which calls
  the real-time step ``core.step.step`` (the reference);
* ``"batch"`` -- ``core.soa``: instances in lanes of a structure of arrays, stepped together so
  the compiler vectorises across them, blocks of lanes in parallel across cores.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ironbird.core import catalog as C
from ironbird.core import layout as L
from ironbird.core.drivers import record as R
from ironbird.sim.model import Model
from ironbird.sim.recording import anti_alias_sos, decimation
from ironbird.sim.simulate import energy_balance

FRAME_RATE_HZ = C.FRAME_RATE_HZ
#: outputs the lane kernel computes (core.catalog.OUTPUTS with ``recordable``)
RECORDABLE = tuple(s.name for s in C.OUTPUTS if s.recordable)
#: whole-valued outputs: sampled at the record instant, never filtered
DISCRETE = tuple(s.name for s in C.OUTPUTS if s.kind != "continuous")
#: fault-state truths (the ``label`` outputs of core.catalog.FAULTS: tts_fraction, backlash_m):
#: sampled like DISCRETE, never filtered, so that a label reads the model's true state at the
#: record instant (a step at the onset is not smeared over the filter's rise time)
TRUTHS = tuple(sorted({f.label for f in C.FAULTS if f.label is not None}))
UNITS = dict(zip(L.OUTPUT_NAMES, L.OUTPUT_UNITS))
#: (fault map, input column, graded) of the faults whose kernel code reads an offline map
_MAPS = tuple(
    (f.fault_map, L.INPUT_NAMES.index(f.input), f.injection == "scale")
    for f in C.FAULTS
    if f.fault_map is not None
)
KERNELS = ("single", "batch")


@dataclass
class Instance:
    """One run: parameters, level, frame inputs (n_frames, N_INPUTS) and the initial rod position."""

    params: object
    level: str
    frame_inputs: np.ndarray
    rod_position_m: float = 0.0


@dataclass
class InstanceResult:
    """The records of one run (every record: a state that turns non-finite is reset by the
    kernel's guard, counted in ``status_counts["nonfinite_resets"]``, never recorded)."""

    t_s: np.ndarray
    signals: dict[str, np.ndarray]
    units: dict[str, str]
    status_counts: dict[str, int] = field(default_factory=dict)
    energy_balance: float = float("nan")

    @property
    def simulated_s(self) -> float:
        return float(self.t_s[-1]) if self.t_s.size else 0.0


def _signal_indices(signals) -> tuple[np.ndarray, np.ndarray]:
    bad = [s for s in signals if s not in RECORDABLE]
    if bad:
        raise ValueError(f"signals: unknown signal(s) {bad}; allowed: {', '.join(RECORDABLE)}")
    if len(set(signals)) != len(signals):
        raise ValueError(
            f"signals: listed twice: {sorted(s for s in set(signals) if list(signals).count(s) > 1)}"
        )
    sig = np.array([L.OUTPUT_NAMES.index(s) for s in signals], dtype=np.int64)
    flt = np.array([0 if s in DISCRETE or s in TRUTHS else 1 for s in signals], dtype=np.int64)
    return sig, flt


class Prepared:
    """The packed arrays of one instance, at rest at its initial position."""

    def __init__(self, inst: Instance):
        frames = np.ascontiguousarray(inst.frame_inputs, dtype=np.float64)
        if frames.ndim != 2 or frames.shape[1] != L.N_INPUTS or frames.shape[0] < 1:
            raise ValueError(f"frame_inputs: shape {frames.shape}; expected (n_frames >= 1, {L.N_INPUTS})")
        # the fault maps this run can read (the frames are its only inputs): a fault input that
        # never turns on leaves its map unread, so it is not computed
        # (the kernel: a graded severity acts above 0, a whole-valued input once it rounds to 1)
        maps = tuple(
            name
            for name, col, graded in _MAPS
            if np.any(frames[:, col] > 0.0 if graded else frames[:, col] >= 0.5)
        )
        m = Model(inst.params, inst.level, rod_position_m=inst.rod_position_m, fault_maps=maps)
        self.model = m
        self.frames = frames
        self.stored0 = m.stored_energy()
        self.step_rate_hz = m.step_rate_hz


def _result(
    p: Prepared, n_written: int, n_rec: int, n_dec: int, out: np.ndarray, signals, throughput_j: float
) -> InstanceResult:
    m = p.model
    dt = 1.0 / p.step_rate_hz
    t = ((np.arange(n_written) + 1) * n_dec - 1) * dt
    data = {s: np.ascontiguousarray(out[:n_written, j]) for j, s in enumerate(signals)}
    units = {s: UNITS[s] for s in signals}
    counts = m.status_counts()
    if n_written != n_rec:  # the kernels' guard keeps every state finite: a kernel defect
        raise RuntimeError(f"recording kernel wrote {n_written} of {n_rec} records")
    breakdown = m.energy_breakdown()
    losses = sum(v for k, v in breakdown.items() if k not in ("e_dc", "e_load"))
    bal = energy_balance(
        breakdown["e_dc"], losses, p.stored0, m.stored_energy(), breakdown["e_load"], throughput_j
    )
    return InstanceResult(t, data, units, counts, float(bal))


def simulate_batch(
    instances,
    signals,
    record_rate_hz: float,
    anti_alias_order: int = 4,
    kernel: str = "batch",
    timings: dict | None = None,
) -> list[InstanceResult]:
    """Record ``signals`` of every instance at ``record_rate_hz``; results in instance order.
    ``timings``: a dict to which the wall and CPU seconds of the set-up (parameter packing, fault
    maps: ``prepare_s``, ``prepare_cpu_s``) and of the kernel calls (``kernel_s``,
    ``kernel_cpu_s``) are added."""
    from time import perf_counter, process_time

    w0, c0 = perf_counter(), process_time()
    if kernel not in KERNELS:
        raise ValueError(f"kernel: {kernel!r}; allowed: {', '.join(KERNELS)}")
    if not (isinstance(anti_alias_order, int) and 0 <= anti_alias_order <= 8):
        raise ValueError(f"anti_alias_order: {anti_alias_order!r}; allowed: integer 0..8")
    signals = list(signals)
    sig, flt = _signal_indices(signals)
    prepared = [Prepared(inst) for inst in instances]
    w1, c1 = perf_counter(), process_time()
    results: list[InstanceResult | None] = [None] * len(prepared)
    # instances that can share one call: same step rate and number of frames
    groups: dict[tuple, list[int]] = {}
    for i, p in enumerate(prepared):
        groups.setdefault((p.step_rate_hz, p.frames.shape[0]), []).append(i)
    for (rate, n_frames), idx in groups.items():
        n_frame = int(round(rate / FRAME_RATE_HZ))
        if abs(rate / FRAME_RATE_HZ - n_frame) > 1e-9:
            raise ValueError(
                f"controller.step_rate_hz: {rate:g} Hz is not a multiple of the "
                f"{FRAME_RATE_HZ:g} Hz frame rate"
            )
        n_dec = decimation(record_rate_hz, rate)
        n_rec = n_frames * n_frame // n_dec
        sos = anti_alias_sos(anti_alias_order, record_rate_hz, rate)
        group = [prepared[i] for i in idx]
        if kernel == "single":
            outs, written, acc = _run_single(group, sig, flt, sos, n_rec, n_frame, n_dec)
        else:
            from ironbird.sim.lanes import run_soa

            outs, written, acc = run_soa(group, sig, flt, sos, n_rec, n_frame, n_dec)
        for k, i in enumerate(idx):
            results[i] = _result(prepared[i], int(written[k]), n_rec, n_dec, outs[k], signals, float(acc[k]))
    if timings is not None:
        w2, c2 = perf_counter(), process_time()
        for key, v in (
            ("prepare_s", w1 - w0),
            ("prepare_cpu_s", c1 - c0),
            ("kernel_s", w2 - w1),
            ("kernel_cpu_s", c2 - c1),
        ):
            timings[key] = timings.get(key, 0.0) + v
    return results


def _run_single(group, sig, flt, sos, n_rec, n_frame, n_dec):
    """The reference: one ``record_run`` call per instance, one after the other."""
    n = len(group)
    outs = np.zeros((n, n_rec, sig.size))
    written = np.zeros(n, dtype=np.int64)
    acc = np.zeros((n, 1))
    for k, p in enumerate(group):
        m = p.model
        z = np.zeros((sig.size, sos.shape[0], 2))
        written[k] = R.record_run(
            m.x,
            m.ks,
            p.frames,
            m.coefficients,
            m.flags,
            m.y,
            sig,
            flt,
            sos,
            z,
            outs[k],
            n_frame,
            n_dec,
            acc[k],
        )
    return outs, written, acc[:, 0]


__all__ = [
    "FRAME_RATE_HZ",
    "RECORDABLE",
    "Instance",
    "InstanceResult",
    "anti_alias_sos",
    "decimation",
    "simulate_batch",
]
