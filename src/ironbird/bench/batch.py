"""Throughput of campaign runs: the single-instance kernel against the lane kernel.

``ironbird bench-batch`` records the same instances (full level, a built-in scenario, the given
signals at 1 kHz through the 4th-order anti-alias filter) three ways, in one process so that the
ratios compare like with like on a noisy machine:

* ``single``  -- one ``core.drivers.record.record_run`` call per instance, one after the other (1 thread);
* ``batch``   -- ``core.soa`` lanes, 1 Numba thread: the per-core gain of vectorising across lanes;
* ``batch``   -- ``core.soa`` with every core's thread (blocks of lanes in parallel).

Each figure is the best of ``repeats`` runs (the minimum is the least disturbed by other load),
in simulated seconds per wall second; the preparation of the instances (parameter packing, fault
maps) is excluded because a campaign does it once per run whatever the kernel.
"""

from __future__ import annotations

import os
import time

import numba
import numpy as np

from ironbird.core import layout as L
from ironbird.params import load_params
from ironbird.scenarios import load_scenario
from ironbird.sim.batch import (
    FRAME_RATE_HZ,
    Instance,
    Prepared,
    _run_single,
    _signal_indices,
    anti_alias_sos,
    decimation,
)
from ironbird.sim.lanes import run_soa

DEFAULT_SIGNALS = (
    "rod_position_m",
    "rod_position_measured_m",
    "i_q_a",
    "i_a_a",
    "i_b_a",
    "i_c_a",
    "rotor_speed_rad_s",
    "motor_torque_nm",
    "rod_force_n",
    "dc_current_a",
    "winding_temperature_k",
    "status",
)


def measure(
    instances: int = 64,
    duration_s: float = 1.0,
    scenario: str = "flight_profile",
    signals=DEFAULT_SIGNALS,
    record_rate_hz: float = 1000.0,
    repeats: int = 3,
    progress=None,
) -> dict:
    """Simulated seconds per wall second of each variant; see the module docstring."""
    ps = load_params()
    sc = load_scenario(scenario)
    n_frames = int(round(min(duration_s, sc.duration_s) * FRAME_RATE_HZ))
    frames = sc.inputs_at(np.arange(n_frames) / FRAME_RATE_HZ)
    rate = float(ps["controller.step_rate_hz"])
    n_frame = int(round(rate / FRAME_RATE_HZ))
    n_dec = decimation(record_rate_hz, rate)
    n_rec = n_frames * n_frame // n_dec
    sig, flt = _signal_indices(list(signals))
    sos = anti_alias_sos(4, record_rate_hz, rate)
    insts = []
    for i in range(instances):  # different loads: lanes do not move in step
        f = frames.copy()
        f[:, L.IN_HINGE_MOMENT] *= 0.5 + i / max(1, instances - 1)
        insts.append(Instance(ps, "full", f))
    sim_s = instances * n_frames / FRAME_RATE_HZ
    threads_max = numba.config.NUMBA_NUM_THREADS

    def fresh():
        return [Prepared(x) for x in insts]

    def timed(fn):
        best = float("inf")
        for _ in range(repeats):
            group = fresh()
            t0 = time.perf_counter()
            fn(group)
            best = min(best, time.perf_counter() - t0)
        return best

    steps = [
        ("single", 1, lambda g: _run_single(g, sig, flt, sos, n_rec, n_frame, n_dec)),
        ("batch", 1, lambda g: run_soa(g, sig, flt, sos, n_rec, n_frame, n_dec)),
        ("batch", threads_max, lambda g: run_soa(g, sig, flt, sos, n_rec, n_frame, n_dec)),
    ]
    # compile every variant before timing
    small = [Prepared(x) for x in insts[:2]]
    _run_single(small, sig, flt, sos, n_rec, n_frame, n_dec)
    run_soa([Prepared(x) for x in insts[:2]], sig, flt, sos, n_rec, n_frame, n_dec)
    results = {}
    for k, (name, threads, fn) in enumerate(steps):
        numba.set_num_threads(threads)
        if progress:
            progress(
                f"[{k + 1}/{len(steps)}] {name} kernel, {threads} thread(s), "
                f"{instances} x {sim_s / instances:g} s ..."
            )
        wall = timed(fn)
        results[f"{name}_{threads}t"] = sim_s / wall
    numba.set_num_threads(threads_max)
    single = results["single_1t"]
    return {
        "instances": instances,
        "simulated_s_per_instance": sim_s / instances,
        "signals": len(signals),
        "record_rate_hz": record_rate_hz,
        "level": "full",
        "scenario": scenario,
        "threads": threads_max,
        "cpu_count": os.cpu_count(),
        "sim_seconds_per_wall_second": results,
        "per_core_gain_batch_over_single": results["batch_1t"] / single,
        "thread_scaling": results[f"batch_{threads_max}t"] / results["batch_1t"],
        "ns_per_step": {k: 1e9 / (v * rate) for k, v in results.items()},
    }


def format_report(r: dict) -> str:
    s = r["sim_seconds_per_wall_second"]
    ns = r["ns_per_step"]
    lines = [
        f"{r['instances']} full-level instances x {r['simulated_s_per_instance']:g} s of "
        f"{r['scenario']}, {r['signals']} signals recorded at {r['record_rate_hz']:g} Hz "
        f"(4th-order anti-alias filter), best of repeats",
        f"{'variant':<22}{'sim s / wall s':>16}{'ns / step':>12}",
    ]
    for k in s:
        lines.append(f"{k:<22}{s[k]:>16.1f}{ns[k]:>12.1f}")
    lines.append(
        f"per-core gain, lanes over single instances: "
        f"{r['per_core_gain_batch_over_single']:.2f}x (goal >= 4x)"
    )
    lines.append(f"scaling 1 -> {r['threads']} threads: {r['thread_scaling']:.2f}x")
    return "\n".join(lines)


def cmd_bench_batch(args) -> int:
    import logging

    from ironbird.results import json_text

    log = logging.getLogger("ironbird.bench")
    r = measure(args.instances, args.duration, args.scenario, repeats=args.repeats, progress=log.info)
    print(json_text(r, indent=2) if args.json else format_report(r))
    return 0


def register(sub) -> None:
    s = sub.add_parser("bench-batch", help="campaign throughput: single-instance vs lane kernel")
    s.add_argument("--instances", type=int, default=64, help="actuator instances run together (default 64)")
    s.add_argument("--duration", type=float, default=1.0, help="simulated seconds per instance")
    s.add_argument(
        "--scenario",
        default="flight_profile",
        help="built-in scenario every instance runs (default flight_profile)",
    )
    s.add_argument("--repeats", type=int, default=3, help="timed repeats of each variant; the best counts")
    s.add_argument("--json", action="store_true", help="print the figures as JSON instead of a table")
    s.set_defaults(func=cmd_bench_batch)
