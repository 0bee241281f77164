"""Throughput of campaign runs: the single-instance kernel against the lane kernel.

``ironbird bench-batch`` records the same instances (full level, a built-in scenario, the given
signals at 1 kHz through the 4th-order anti-alias filter) three ways, in one process so that the
ratios compare like with like on a noisy machine:

* ``single``  -- one ``core.drivers.record.record_run`` call per instance, one after the other (1 thread);
* ``batch``   -- ``core.soa`` lanes, 1 Numba thread: the per-core gain of vectorising across lanes;
* ``batch``   -- ``core.soa`` with every core's thread (blocks of lanes in parallel).

The variants run interleaved, ``repeats`` times; each figure is the best run (the minimum is the
least disturbed by other load), in simulated seconds per wall second and in ns, process CPU ns and
cycles (CPU ns x the nominal clock) per lane-step.  ``--callgrind`` adds the load-independent
figure: instructions per lane-step of each kernel counted by callgrind.  The preparation of the
instances (parameter packing, fault maps) is excluded because a campaign does it once per run
whatever the kernel.
"""

from __future__ import annotations

import os
import platform
import re
import subprocess
import time
from pathlib import Path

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


def workload(
    instances: int = 64,
    duration_s: float = 1.0,
    scenario: str = "flight_profile",
    signals=DEFAULT_SIGNALS,
    record_rate_hz: float = 1000.0,
) -> dict:
    """The instances and recording arguments every variant runs (different hinge-moment loads, so
    the lanes do not move in step)."""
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
    for i in range(instances):
        f = frames.copy()
        f[:, L.IN_HINGE_MOMENT] *= 0.5 + i / max(1, instances - 1)
        insts.append(Instance(ps, "full", f))
    return {
        "instances": insts,
        "args": (sig, flt, sos, n_rec, n_frame, n_dec),
        "rate_hz": rate,
        "sim_s": instances * n_frames / FRAME_RATE_HZ,
        "lane_steps": instances * n_frames * n_frame,
    }


def cpu_info() -> dict:
    """The CPU model, its nominal clock (``/proc/cpuinfo``) and the vector width LLVM compiles the
    lane kernel for (the target Numba hands to LLVM: CPU name and features, ``core.jit``)."""
    model, mhz = platform.processor() or "unknown", None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, val = line.partition(":")
            if key.strip() == "model name":
                model = val.strip()
            elif key.strip() == "cpu MHz" and mhz is None:
                mhz = float(val)
    except OSError:
        pass
    from numba.core.registry import cpu_target

    cg = cpu_target.target_context.codegen()
    feats = set(cg._tm_features.split(","))  # the features LLVM compiles for
    cpu = cg._get_host_cpu_name()
    if "+avx512f" in feats:
        bits = 512 if "-prefer-256-bit" in feats else 256  # LLVM's Intel tuning: 256 unless dropped
    elif "+avx2" in feats or "+avx" in feats:
        bits = 256
    else:
        bits = 128
    return {
        "cpu_model": model,
        "cpu_mhz": mhz,
        "llvm_cpu": cpu,
        "vector_bits": bits,
        "float64_per_vector": bits // 64,
    }


def measure(
    instances: int = 64,
    duration_s: float = 1.0,
    scenario: str = "flight_profile",
    signals=DEFAULT_SIGNALS,
    record_rate_hz: float = 1000.0,
    repeats: int = 3,
    progress=None,
) -> dict:
    """Simulated seconds per wall second of each variant; see the module docstring.  The variants
    run interleaved (single, lanes 1 thread, lanes every thread, then again), so that a change of
    the machine's load during the run touches all of them alike."""
    w = workload(instances, duration_s, scenario, signals, record_rate_hz)
    insts, args, rate, sim_s = w["instances"], w["args"], w["rate_hz"], w["sim_s"]
    threads_max = numba.config.NUMBA_NUM_THREADS
    variants = [
        ("single_1t", 1, _run_single),
        ("batch_1t", 1, run_soa),
        (f"batch_{threads_max}t", threads_max, run_soa),
    ]
    # compile every variant before timing
    _run_single([Prepared(x) for x in insts[:2]], *args)
    run_soa([Prepared(x) for x in insts[:2]], *args)
    wall = {k: [] for k, _, _ in variants}
    cpu = {k: [] for k, _, _ in variants}
    for rep in range(repeats):
        for name, threads, fn in variants:
            numba.set_num_threads(threads)
            if progress:
                progress(f"[repeat {rep + 1}/{repeats}] {name}: {instances} x {sim_s / instances:g} s ...")
            group = [Prepared(x) for x in insts]
            c0 = time.process_time()
            t0 = time.perf_counter()
            fn(group, *args)
            wall[name].append(time.perf_counter() - t0)
            cpu[name].append(time.process_time() - c0)
    numba.set_num_threads(threads_max)
    results = {k: sim_s / min(v) for k, v in wall.items()}
    info = cpu_info()
    ns = {k: 1e9 / (v * rate) for k, v in results.items()}
    cpu_ns = {k: 1e9 * min(v) / (sim_s * rate) for k, v in cpu.items()}
    # per repeat, the ratio of the two 1-thread variants run back to back (the least disturbed)
    pair = [a / b for a, b in zip(wall["single_1t"], wall["batch_1t"])]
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
        **info,
        "sim_seconds_per_wall_second": results,
        "per_core_gain_batch_over_single": results["batch_1t"] / single,
        "per_core_gain_per_repeat": pair,
        "per_core_gain_cpu_time": min(cpu["single_1t"]) / min(cpu["batch_1t"]),
        "thread_scaling": results[f"batch_{threads_max}t"] / results["batch_1t"],
        "ns_per_step": ns,
        "cpu_ns_per_step": cpu_ns,
        "cycles_per_step": (
            {k: v * info["cpu_mhz"] / 1e3 for k, v in cpu_ns.items()} if info["cpu_mhz"] else None
        ),
        "load_average": list(os.getloadavg()),
    }


def record_once(kind: str, instances: int, duration_s: float, toggle=None) -> dict:
    """One recorded run of ``kind`` ("single" or "lanes") after a warm-up; ``toggle(state)``
    brackets the timed call (callgrind's instrumentation on/off)."""
    w = workload(instances, duration_s)
    fn = _run_single if kind == "single" else run_soa
    fn([Prepared(x) for x in w["instances"][:2]], *w["args"])
    group = [Prepared(x) for x in w["instances"]]
    if toggle:
        toggle("on")
    t0 = time.perf_counter()
    outs, _, _ = fn(group, *w["args"])
    wall = time.perf_counter() - t0
    if toggle:
        toggle("off")
    return {"kind": kind, "lane_steps": w["lane_steps"], "wall_s": wall, "checksum": float(outs.sum())}


def callgrind_toggle(state: str) -> None:
    """Switch callgrind's instrumentation of this process on or off (``--instr-atstart=no``);
    keeps running Python while ``callgrind_control`` waits, so that Valgrind sees the request."""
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


def jit_instructions(annotate_text: str, where: str = "profile") -> int:
    """Instructions of the JIT code in ``callgrind_annotate --inclusive=no`` output: the sum of
    its functions without a file (``N (p%)  ???:0x... [???]``: Numba's compiled code)."""
    total, found = 0, False
    for line in annotate_text.splitlines():
        m = re.match(r"\s*([\d,]+)\s+\([^)]*\)\s+\?\?\?:", line)
        if m:
            total += int(m.group(1).replace(",", ""))
            found = True
    if not found:
        raise RuntimeError(f"{where}: no JIT code (???) in the callgrind profile")
    return total


def _jit_instructions(out_file: Path) -> int:
    """:func:`jit_instructions` of a callgrind output file."""
    txt = subprocess.run(
        ["callgrind_annotate", "--inclusive=no", "--threshold=100", str(out_file)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return jit_instructions(txt, str(out_file))


def measure_instructions(instances: int = 64, durations=(0.05, 0.15), progress=None) -> dict:
    """Instructions per lane-step of each kernel under callgrind (load-independent): the JIT
    instructions of two runs of different length, differenced, over the extra lane-steps.
    Valgrind does not run AVX-512, so these runs compile for ``haswell`` (AVX2: 4 float64 per
    vector); a warm-up without Valgrind fills the Numba cache for that target first."""
    import shutil
    import sys
    import tempfile

    if shutil.which("valgrind") is None:
        raise RuntimeError("bench-batch --callgrind: valgrind is not installed (apt-get install valgrind)")
    env = dict(os.environ, NUMBA_CPU_NAME="haswell", NUMBA_CPU_FEATURES="", NUMBA_NUM_THREADS="1")
    code = "import sys, json; from ironbird.bench.batch import record_once, callgrind_toggle as t; "
    res: dict = {"target": "haswell (AVX2)", "durations_s": list(durations), "instances": instances}
    with tempfile.TemporaryDirectory() as tmp:
        for kind in ("single", "lanes"):
            if progress:
                progress(f"callgrind: {kind} kernel, warm-up (fills the haswell Numba cache) ...")
            subprocess.run(
                [sys.executable, "-c", code + f"record_once({kind!r}, 2, 0.004)"], env=env, check=True
            )
            counts = []
            for d in durations:
                if progress:
                    progress(f"callgrind: {kind} kernel, {instances} x {d:g} s under valgrind ...")
                out = Path(tmp) / f"cg.{kind}.{d}"
                subprocess.run(
                    [
                        "valgrind",
                        "--tool=callgrind",
                        "--instr-atstart=no",
                        f"--callgrind-out-file={out}",
                        sys.executable,
                        "-c",
                        code + f"print(json.dumps(record_once({kind!r}, {instances}, {d}, t)))",
                    ],
                    env=env,
                    check=True,
                    capture_output=True,
                )
                counts.append(_jit_instructions(out))
            lane_steps = [workload(instances, d)["lane_steps"] for d in durations]
            res[f"{kind}_jit_instructions"] = counts
            per = (counts[1] - counts[0]) / (lane_steps[1] - lane_steps[0])
            res[f"{kind}_instructions_per_lane_step"] = per
    res["instruction_ratio_single_over_lanes"] = (
        res["single_instructions_per_lane_step"] / res["lanes_instructions_per_lane_step"]
    )
    return res


def format_report(r: dict) -> str:
    s = r["sim_seconds_per_wall_second"]
    ns = r["ns_per_step"]
    cns = r["cpu_ns_per_step"]
    cyc = r["cycles_per_step"] or {}
    lines = [
        f"{r['instances']} full-level instances x {r['simulated_s_per_instance']:g} s of "
        f"{r['scenario']}, {r['signals']} signals recorded at {r['record_rate_hz']:g} Hz "
        f"(4th-order anti-alias filter), best of interleaved repeats",
        f"CPU: {r['cpu_model']} ({r['cpu_mhz']} MHz), LLVM target {r['llvm_cpu']}, "
        f"{r['vector_bits']}-bit vectors ({r['float64_per_vector']} float64 lanes), "
        f"load average {r['load_average'][0]:.1f}",
        f"{'variant':<14}{'sim s / wall s':>16}{'ns / lane-step':>16}{'CPU ns':>10}{'cycles':>10}",
    ]
    for k in s:
        c = f"{cyc[k]:>10.0f}" if k in cyc else f"{'-':>10}"
        lines.append(f"{k:<14}{s[k]:>16.1f}{ns[k]:>16.1f}{cns[k]:>10.1f}{c}")
    pr = ", ".join(f"{x:.2f}" for x in r["per_core_gain_per_repeat"])
    lines.append(
        f"per-core gain, lanes over single instances: {r['per_core_gain_batch_over_single']:.2f}x wall "
        f"(per repeat {pr}), {r['per_core_gain_cpu_time']:.2f}x CPU time (goal >= 4x)"
    )
    lines.append(f"scaling 1 -> {r['threads']} threads: {r['thread_scaling']:.2f}x")
    ins = r.get("instructions")
    if ins:
        lines.append(
            f"callgrind ({ins['target']}): single {ins['single_instructions_per_lane_step']:.0f}, "
            f"lanes {ins['lanes_instructions_per_lane_step']:.0f} instructions per lane-step: "
            f"{ins['instruction_ratio_single_over_lanes']:.2f}x fewer"
        )
    return "\n".join(lines)


def cmd_bench_batch(args) -> int:
    import logging

    from ironbird.results import json_text

    log = logging.getLogger("ironbird.bench")
    r = measure(args.instances, args.duration, args.scenario, repeats=args.repeats, progress=log.info)
    if args.callgrind:
        r["instructions"] = measure_instructions(args.instances, progress=log.info)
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
    s.add_argument(
        "--callgrind",
        action="store_true",
        help="also count instructions per lane-step of both kernels under valgrind (load-independent)",
    )
    s.add_argument("--json", action="store_true", help="print the figures as JSON instead of a table")
    s.set_defaults(func=cmd_bench_batch)
