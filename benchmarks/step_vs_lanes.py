"""Cost of the scalar step and throughput of the lane kernel, for comparing two versions of core/.

Run it once per version (e.g. with PYTHONPATH pointing at the other checkout's src/) and compare
the figures side by side, interleaved old/new, on an otherwise equal machine:

    python benchmarks/step_vs_lanes.py scalar [--level full] [--seconds 1.5] [--reps 40]
        ns per step of core.drivers.run.run_silent (the full-level real-time step) on the
        flight_profile inputs at the model's step rate: min and median of --reps calls, wall
        clock and process CPU time (the latter is less disturbed on a loaded machine).
    python benchmarks/step_vs_lanes.py steps N [--level full]
        exactly N steps after a warm-up call and nothing else timed: run under
        ``valgrind --tool=callgrind --instr-atstart=no`` with ``--callgrind-toggle`` (only the
        N steps are instrumented) for two values of N; the difference of the instruction counts
        divided by the difference of N is the instructions per step (repeatable under load).
    python benchmarks/step_vs_lanes.py lanes [--instances 64] [--duration 1] [--reps 5]
        core.soa through sim.lanes.run_soa (the recorded batch run of ``ironbird bench-batch``),
        full level, one Numba thread unless NUMBA_NUM_THREADS says otherwise: simulated seconds
        per wall second, best and median of --reps.
    python benchmarks/step_vs_lanes.py record {single,lanes} [--instances 64] [--duration 0.1]
        the recorded run of ``ironbird bench-batch`` once (full level, the default signals through
        the anti-alias filter), only that call timed; with ``--callgrind-toggle`` under
        ``valgrind --tool=callgrind --instr-atstart=no`` only that call is instrumented: the JIT
        code's instructions for two durations, differenced and divided by the extra lane-steps,
        are the instructions per lane-step of each kernel (``ironbird bench-batch --callgrind``).
    python benchmarks/step_vs_lanes.py compile
        seconds to the first call of the scalar step and of the lane kernel (run it with an empty
        NUMBA_CACHE_DIR for the cold compile time).
Every mode prints one JSON line.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np


def _inputs(level: str, seconds: float):
    from ironbird.core import layout as L
    from ironbird.scenarios import load_scenario
    from ironbird.sim.model import Model

    m = Model(level=level)
    rate = float(1.0 / m.coefficients[L.C_DT])
    n = int(round(seconds * rate))
    sc = load_scenario("flight_profile")
    u = np.ascontiguousarray(sc.inputs_at(np.arange(n) / rate))
    return m, u


def scalar(level: str, seconds: float, reps: int) -> dict:
    from ironbird.core.drivers.run import run_silent

    m, u = _inputs(level, seconds)
    x0, ks0 = m.x.copy(), m.ks.copy()
    run_silent(m.x, m.ks, u[:10], m.coefficients, m.flags, m.y)  # load / compile
    ns, cpu = [], []
    for _ in range(reps):
        m.x[:] = x0
        m.ks[:] = ks0
        c0 = time.process_time_ns()
        t0 = time.perf_counter_ns()
        run_silent(m.x, m.ks, u, m.coefficients, m.flags, m.y)
        ns.append((time.perf_counter_ns() - t0) / u.shape[0])
        cpu.append((time.process_time_ns() - c0) / u.shape[0])
    return {
        "mode": "scalar",
        "level": level,
        "steps": int(u.shape[0]),
        "reps": reps,
        "ns_per_step_min": min(ns),
        "ns_per_step_median": statistics.median(ns),
        "cpu_ns_per_step_min": min(cpu),
        "cpu_ns_per_step_median": statistics.median(cpu),
        "checksum": float(m.x.sum()),
    }


def _callgrind(state: str) -> None:
    """Switch callgrind's instrumentation of this process on or off (``--instr-atstart=no``):
    only the kernel call is then counted and the start-up runs at Valgrind's uninstrumented speed.
    Keeps running Python while ``callgrind_control`` waits, so that Valgrind sees the request."""
    import os
    import subprocess

    p = subprocess.Popen(
        ["callgrind_control", "-i", state, str(os.getpid())],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    while p.poll() is None:
        sum(range(1000))
    t0 = time.time()
    while time.time() - t0 < 0.2:
        sum(range(1000))


def steps(n: int, level: str, toggle: bool = False) -> dict:
    from ironbird.core.drivers.run import run_silent

    m, u = _inputs(level, max(n, 1) / 12000.0 + 0.01)
    run_silent(m.x, m.ks, u[:10], m.coefficients, m.flags, m.y)
    if toggle:
        _callgrind("on")
    run_silent(m.x, m.ks, u[10 : 10 + n], m.coefficients, m.flags, m.y)
    if toggle:
        _callgrind("off")
    return {"mode": "steps", "level": level, "steps": n, "checksum": float(m.x.sum())}


def lanes(instances: int, duration: float, reps: int) -> dict:
    import numba

    from ironbird.bench.batch import DEFAULT_SIGNALS
    from ironbird.core import layout as L
    from ironbird.params import load_params
    from ironbird.scenarios import load_scenario
    from ironbird.sim.batch import (
        FRAME_RATE_HZ,
        Instance,
        Prepared,
        _signal_indices,
        anti_alias_sos,
        decimation,
    )
    from ironbird.sim.lanes import run_soa

    ps = load_params()
    sc = load_scenario("flight_profile")
    n_frames = int(round(min(duration, sc.duration_s) * FRAME_RATE_HZ))
    frames = sc.inputs_at(np.arange(n_frames) / FRAME_RATE_HZ)
    rate = float(ps["controller.step_rate_hz"])
    n_frame = int(round(rate / FRAME_RATE_HZ))
    n_dec = decimation(1000.0, rate)
    n_rec = n_frames * n_frame // n_dec
    sig, flt = _signal_indices(list(DEFAULT_SIGNALS))
    sos = anti_alias_sos(4, 1000.0, rate)
    insts = []
    for i in range(instances):
        f = frames.copy()
        f[:, L.IN_HINGE_MOMENT] *= 0.5 + i / max(1, instances - 1)
        insts.append(Instance(ps, "full", f))
    run_soa([Prepared(x) for x in insts[:2]], sig, flt, sos, n_rec, n_frame, n_dec)
    wall, cpu = [], []
    for _ in range(reps):
        group = [Prepared(x) for x in insts]
        c0 = time.process_time()
        t0 = time.perf_counter()
        outs, _, _ = run_soa(group, sig, flt, sos, n_rec, n_frame, n_dec)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    sim_s = instances * n_frames / FRAME_RATE_HZ
    return {
        "mode": "lanes",
        "instances": instances,
        "duration_s": duration,
        "reps": reps,
        "threads": numba.get_num_threads(),
        "wall_s_min": min(wall),
        "sim_s_per_s_best": sim_s / min(wall),
        "sim_s_per_s_median": sim_s / statistics.median(wall),
        "ns_per_lane_step_best": min(wall) / (sim_s * rate) * 1e9,
        "cpu_ns_per_lane_step_best": min(cpu) / (sim_s * rate) * 1e9,
        "cpu_ns_per_lane_step_median": statistics.median(cpu) / (sim_s * rate) * 1e9,
        "checksum": float(outs.sum()),
    }


def record(kind: str, instances: int, duration: float, toggle: bool = False) -> dict:
    """One recorded bench-batch run of ``kind`` (single or lanes), after a warm-up."""
    from ironbird.bench.batch import callgrind_toggle, record_once

    return {"mode": "record", **record_once(kind, instances, duration, callgrind_toggle if toggle else None)}


def compile_times() -> dict:
    c0, t0 = time.process_time(), time.perf_counter()
    import ironbird.sim.model  # noqa: F401  (imports and binds the kernels' caches)

    c_import, t_import = time.process_time() - c0, time.perf_counter() - t0
    m, u = _inputs("full", 0.01)
    from ironbird.core.drivers.run import run_silent

    c0, t0 = time.process_time(), time.perf_counter()
    run_silent(m.x, m.ks, u, m.coefficients, m.flags, m.y)
    c_step, t_step = time.process_time() - c0, time.perf_counter() - t0
    c0, t0 = time.process_time(), time.perf_counter()
    lanes(2, 0.01, 1)
    c_lanes, t_lanes = time.process_time() - c0, time.perf_counter() - t0
    return {
        "mode": "compile",
        "import_s": t_import,
        "scalar_first_call_s": t_step,
        "lanes_first_call_s": t_lanes,
        "import_cpu_s": c_import,
        "scalar_first_call_cpu_s": c_step,
        "lanes_first_call_cpu_s": c_lanes,
    }


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=["scalar", "steps", "lanes", "record", "compile"])
    ap.add_argument("n", nargs="?", default="12000", help="steps: N; record: single or lanes")
    ap.add_argument("--level", default="full")
    ap.add_argument("--seconds", type=float, default=1.5)
    ap.add_argument("--reps", type=int, default=None)
    ap.add_argument("--instances", type=int, default=64)
    ap.add_argument("--duration", type=float, default=1.0)
    ap.add_argument(
        "--callgrind-toggle",
        action="store_true",
        help="steps: count only the N steps (valgrind --tool=callgrind --instr-atstart=no)",
    )
    a = ap.parse_args(argv)
    if a.mode == "scalar":
        r = scalar(a.level, a.seconds, a.reps or 40)
    elif a.mode == "steps":
        r = steps(int(a.n), a.level, a.callgrind_toggle)
    elif a.mode == "record":
        r = record(a.n, a.instances, a.duration, a.callgrind_toggle)
    elif a.mode == "lanes":
        r = lanes(a.instances, a.duration, a.reps or 5)
    else:
        r = compile_times()
    print(json.dumps(r))


if __name__ == "__main__":
    main()
