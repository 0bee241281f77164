"""``ironbird bench``: Table 5 / Figure 16 of the paper on this machine, plus the section-4 ablations.

What is measured (all on our code, compiled with Numba, one core):

* **TET per level** -- for every level of ``sim.levels.LEVELS`` the built-in 3 s ``tet_sequence``
  runs ``runs`` times (default 100, like the paper) at 12 kHz; every step is bracketed by two
  readings of the CPU cycle counter inside compiled code (``core.drivers.timed.timed_run``) and converted
  to ns with a calibration against ``time.perf_counter_ns``.  Reported: mean, p50, p99, p99.9,
  max TET, counter ticks per step, number of states, beside the paper's Table 5 value (compiled
  Simulink on an i3-8100 under VeriStand).  The bracket itself costs ``counter_overhead_ns``
  (an empty timed loop); ``tet_*`` include it, ``tet_net_mean_us`` subtracts it.
* **interpreted vs compiled** -- the same kernels with ``NUMBA_DISABLE_JIT=1`` in a subprocess
  (pure Python over NumPy arrays) on the whole sequence, against the compiled kernels on the
  same steps.
* **ablations** (section 4), each baseline = what the model does, variant = the alternative:
  lever arm exact (eqs. 2-4) vs polynomial (eqs. 5-6) on the full level with only the poly flag
  toggled on a copy of the flags; friction masked (Figure 9: all branches every step, combined
  with masks, ``bench.ablations.karnopp_masked``) vs nested if (Figure 10) timed alone on the
  friction inputs recorded from the sequence; RK4 vs forward Euler on the 3-state
  electrical+mechanical ODE subset driven by the recorded voltage and load torque.
* **real-time capacity** -- how many full-level actuators one core steps per 2 ms frame (24
  steps each, ``core.drivers.timed.timed_batch_frames``) with the median frame work within 50 % of
  the frame (the p99 and the frames over budget reported beside it).
* **start-up** -- process start to the end of the first real-time frame of the ``half_wing``
  rig, with a warm Numba cache and with a fresh ``NUMBA_CACHE_DIR`` (cold compile).

Figures are wall-clock on a shared machine; compare levels within one run.  No test times them.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import ironbird.rt  # noqa: F401  (binds the cache of the timed kernels to the core sources)
from ironbird.core import layout as L
from ironbird.core.drivers import timed as T
from ironbird.results import jsonable
from ironbird.sim.levels import LEVELS, get_level
from ironbird.sim.model import Model

# Table 5 of the paper: mean TET [us] and number of state variables per model version
PAPER_TET_US = {
    "V1": 1.625,
    "V2": 1.293,
    "V3": 1.435,
    "V4": 1.485,
    "V5": 1.180,
    "V6": 1.235,
    "V7": 0.818,
    "V8": 0.763,
    "V9": 0.803,
    "V10": 1.205,
    "V11": 0.853,
    "V12": 1.755,
    "V13": 1.745,
    "V14": 1.675,
    "V15": 1.675,
    "V16": 1.675,
    "V17": 1.825,
    "V18": 1.695,
    "V19": 1.705,
    "V20": 1.705,
    "V21": 1.695,
    "V22": 1.865,
}
PAPER_STATES = {
    "V1": 8,
    "V2": 7,
    "V3": 7,
    "V4": 7,
    "V5": 7,
    "V6": 7,
    "V7": 9,
    "V8": 10,
    "V9": 11,
    "V10": 15,
    "V11": 12,
    "V12": 20,
    "V13": 23,
    "V14": 23,
}
PAPER_STATES.update({f"V{i}": 23 for i in range(15, 23)})
GOALS = {
    "full_tet_mean_us": 0.15,
    "capacity_actuators_per_core": 200,
    "capacity_lanes_actuators_per_core": 1000,
    "interpreted_ratio": 300.0,
    "warm_start_s": 3.0,
}
SCENARIO = "tet_sequence"
FRAME_STEPS = 24


def _say(progress, text: str) -> None:
    if progress is not None:
        print(f"[bench] {text}", file=progress, flush=True)


def _src_path() -> str:
    import ironbird

    return str(Path(ironbird.__file__).resolve().parent.parent)


def _child_env(**extra) -> dict:
    env = dict(os.environ)
    src = _src_path()
    env["PYTHONPATH"] = src + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    env.update(extra)
    return env


def _params_spec(params) -> tuple[str | None, list[str]]:
    if params is None or params.source == "reference":
        return None, list(getattr(params, "overrides", ()) or ())
    return params.source, list(params.overrides)


# ---- counter ------------------------------------------------------------------------------------------
def counter_overhead(cal, n: int = 200_000) -> dict:
    """Ticks of an empty timed bracket (what each per-step reading adds)."""
    from ironbird.core.clock import empty_timed_loop

    cyc = np.empty(n, dtype=np.int64)
    empty_timed_loop(cyc)
    empty_timed_loop(cyc)
    med = float(np.median(cyc))
    return {
        "ticks_median": med,
        "ticks_mean": float(cyc.mean()),
        "ns_median": med * cal.ns_per_tick,
        "ns_mean": float(cyc.mean()) * cal.ns_per_tick,
    }


# ---- per level ----------------------------------------------------------------------------------------
INTERRUPTED_NS = 20_000.0  # a step this long was interrupted (IRQ, preemption), not computing


def _uninterrupted_mean(ns: np.ndarray) -> tuple[float, int]:
    keep = ns <= INTERRUPTED_NS
    return float(ns[keep].mean()), int(ns.size - keep.sum())


def levels_tet(
    names, params, sc, runs, cal, overhead_ns, rng, progress=None, sample_per_run: int = 200
) -> list[dict]:
    """Per-step TET of every level on the sequence, ``runs`` times.  The levels take turns run by
    run (round robin), so that a change of machine load during the bench affects every level
    alike; per level, the samples go into a histogram (exact mean/max, quantiles within 1.6 %)
    and a random subsample is kept for the plot."""
    from ironbird.rt.stats import Histogram

    rod0 = float(sc.initial.get("rod_position_m", 0.0))
    models = [Model(params, n, rod_position_m=rod0) for n in names]
    inputs = sc.inputs(models[0].step_rate_hz)
    n = inputs.shape[0]
    cyc = np.empty(n, dtype=np.int64)
    acc = [
        {"h": Histogram(), "clean_sum": 0.0, "clean_n": 0, "ticks": 0, "run_means": [], "samples": []}
        for _ in names
    ]
    for r in range(runs + 1):  # run 0 warms up (compilation, caches)
        for m, a in zip(models, acc):
            m.reset(rod0)
            T.timed_run(m.x, m.ks, inputs, m.coefficients, m.flags, m.y, cyc)
            if r == 0:
                continue
            ns = cyc * cal.ns_per_tick
            a["h"].add_array(ns)
            keep = ns <= INTERRUPTED_NS
            a["clean_sum"] += float(ns[keep].sum())
            a["clean_n"] += int(keep.sum())
            a["ticks"] += int(cyc.sum())
            a["run_means"].append(float(ns.mean()))
            a["samples"].append(rng.choice(ns, size=min(sample_per_run, n), replace=False))
            time.sleep(0.002)  # below the SCHED_FIFO throttling budget
        if r and (r % 10 == 0 or r == runs):
            _say(progress, f"TET runs {r}/{runs} done for {len(names)} levels")
    rows = []
    for m, a in zip(models, acc):
        h = a["h"]
        clean = a["clean_sum"] / max(a["clean_n"], 1)
        rm = np.array(a["run_means"])
        lev = m.level
        steps = runs * n
        rows.append(
            {
                "level": lev.name,
                "version": lev.version,
                "states": len(lev.states),
                "tet_mean_us": h.mean * 1e-3,
                "tet_p50_us": h.quantile(0.5) * 1e-3,
                "tet_p99_us": h.quantile(0.99) * 1e-3,
                "tet_p999_us": h.quantile(0.999) * 1e-3,
                "tet_max_us": h.max * 1e-3,
                "tet_mean_uninterrupted_us": clean * 1e-3,
                "interrupted_steps": steps - a["clean_n"],
                "tet_net_mean_us": (clean - overhead_ns) * 1e-3,
                "tet_run_mean_std_us": float(rm.std()) * 1e-3,
                "cycles_per_step": a["ticks"] / steps,
                "cycles_per_step_uninterrupted": clean / cal.ns_per_tick,
                "paper_tet_us": PAPER_TET_US.get(lev.version, math.nan),
                "paper_states": PAPER_STATES.get(lev.version),
                "paper_cycles_per_step": PAPER_TET_US.get(lev.version, math.nan) * 3600.0,
                "steps": steps,
                "runs": runs,
                # per-run mean step time (the paper's statistic per run), also for the old output
                "mean_ns_per_step": float(rm.mean()),
                "min_ns_per_step": float(rm.min()),
                "max_ns_per_step": float(rm.max()),
                "std_ns_per_step": float(rm.std()),
                "_sample_us": np.concatenate(a["samples"]) * 1e-3,
            }
        )
    return rows


# ---- ablations ----------------------------------------------------------------------------------------
def ablation_lever_arm(params, sc, runs, cal) -> dict:
    """Whole full-level step with the polynomial lever arm (as shipped) and with the exact one
    (only F_POLY toggled on a copy of the flags); runs alternate so that machine drift cancels;
    median over runs of the mean of uninterrupted steps."""
    rod0 = float(sc.initial.get("rod_position_m", 0.0))
    model = Model(params, "full", rod_position_m=rod0)
    inputs = sc.inputs(model.step_rate_hz)
    fl_exact = model.flags.copy()
    fl_exact[L.F_POLY] = 0
    cyc = np.empty(inputs.shape[0], dtype=np.int64)
    means = ([], [])
    for r in range(runs + 1):
        for fl, store in ((model.flags, means[0]), (fl_exact, means[1])):
            model.reset(rod0)
            T.timed_run(model.x, model.ks, inputs, model.coefficients, fl, model.y, cyc)
            if r:
                store.append(_uninterrupted_mean(cyc * cal.ns_per_tick)[0])
        time.sleep(0.002)
    return {
        "name": "lever_arm_exact_vs_poly",
        "baseline": "polynomial lever arm (eqs. 5-6)",
        "variant": "exact 3-bar lever arm (eqs. 2-4) + integrated x_s",
        "scope": f"whole step, full level, only F_POLY toggled on a copy of the flags "
        f"({runs} alternating runs each, median of the per-run mean of "
        "uninterrupted steps)",
        "baseline_us": float(np.median(means[0])) * 1e-3,
        "variant_us": float(np.median(means[1])) * 1e-3,
    }


def record_trace(params, sc):
    """Friction and ODE inputs as the full-level step saw them on the sequence."""
    from ironbird.bench.ablations import (
        N_TRACE,
        TR_ETAD,
        TR_ETAI,
        TR_EXTRA,
        TR_OMEGA,
        TR_TA,
        TR_TDS,
        TR_TLOAD,
        TR_VQ,
    )

    rod0 = float(sc.initial.get("rod_position_m", 0.0))
    model = Model(params, "full", rod_position_m=rod0)
    inputs = sc.inputs(model.step_rate_hz)
    out = model.run(inputs)
    c = model.coefficients
    t_ds = out[:, L.Y_F] * c[L.C_LEADK]
    if model.flags[L.F_ELASTIC] != 0:  # the elastic rod stop loads the screw too (core.step)
        th = out[:, L.Y_THETA]
        pen = np.where(
            th > c[L.C_THMAX], th - c[L.C_THMAX], np.where(th < c[L.C_THMIN], th - c[L.C_THMIN], 0.0)
        )
        t_ds = np.where(pen != 0.0, t_ds + c[L.C_KSTOP_R] * pen, t_ds)
    t_load = inputs[:, L.IN_MOTOR_LOAD]
    eff = 1.0 - inputs[:, L.IN_EFFICIENCY_LOSS]
    brake = (model.flags[L.F_STOPS] != 0) & (inputs[:, L.IN_BRAKE_RELEASE] < 0.5)
    tr = np.zeros((inputs.shape[0], N_TRACE))
    tr[:, TR_OMEGA] = out[:, L.Y_OMEGA_M]
    tr[:, TR_TA] = out[:, L.Y_TM] - t_ds - t_load
    tr[:, TR_TDS] = t_ds
    tr[:, TR_EXTRA] = np.where(brake, c[L.C_BRAKET], 0.0)
    tr[:, TR_ETAD] = c[L.C_ETAD] * eff
    tr[:, TR_ETAI] = c[L.C_ETAI] * eff
    tr[:, TR_VQ] = out[:, L.Y_VQ]
    tr[:, TR_TLOAD] = t_ds + out[:, L.Y_TF] + t_load
    return model, tr, out


def ablation_friction(model, trace, out, repeats, cal) -> dict:
    from ironbird.bench.ablations import friction_trace_compare, friction_trace_masked, friction_trace_nested

    c = model.coefficients
    args = (c[L.C_W0], c[L.C_TNLD], c[L.C_TNDB], c[L.C_STICTION], True)
    res = np.empty(trace.shape[0])
    friction_trace_nested(trace, *args, res)
    reproduces = bool(
        np.array_equal(res, out[:, L.Y_TF]) or np.allclose(res, out[:, L.Y_TF], rtol=0, atol=1e-300)
    )
    mismatches = int(friction_trace_compare(trace, *args))
    friction_trace_masked(trace, *args, res)
    nested, masked = [], []
    for _ in range(repeats):
        nested.append(friction_trace_nested(trace, *args, res))
        masked.append(friction_trace_masked(trace, *args, res))
    n = trace.shape[0]
    modes = out[:, L.Y_FMODE]
    return {
        "name": "friction_masked_vs_nested_if",
        "baseline": "nested if (Figure 10, core.physics.friction.karnopp)",
        "variant": "all branches + masks (Figure 9, bench.ablations.karnopp_masked)",
        "scope": f"friction alone on the {n} recorded friction inputs of the sequence (full level), per call",
        "baseline_us": float(np.median(nested)) / n * cal.ns_per_tick * 1e-3,
        "variant_us": float(np.median(masked)) / n * cal.ns_per_tick * 1e-3,
        "results_identical": mismatches == 0,
        "trace_reproduces_step": reproduces,
        "mode_share": {
            name: float(np.mean(modes == i))
            for i, name in enumerate(("stick", "opposing", "aiding", "transition"))
        },
    }


def ablation_integration(model, trace, repeats, cal) -> dict:
    from ironbird.bench.ablations import ode_trace_euler, ode_trace_rk4

    c = model.coefficients
    p = c[L.C_P]
    psi = c[L.C_PSI]
    args = (c[L.C_DT], c[L.C_R] + c[L.C_RC], c[L.C_LQ], 1.5 * p * psi, p * psi, c[L.C_JE])
    se = np.zeros(3)
    sr = np.zeros(3)
    ode_trace_euler(trace, *args, se)
    ode_trace_rk4(trace, *args, sr)
    eul, rk = [], []
    for _ in range(repeats):
        s = np.zeros(3)
        eul.append(ode_trace_euler(trace, *args, s))
        s = np.zeros(3)
        rk.append(ode_trace_rk4(trace, *args, s))
    n = trace.shape[0]
    return {
        "name": "integration_rk4_vs_euler",
        "baseline": "forward Euler (discrete integrators, what the step uses)",
        "variant": "classic RK4 (continuous-style, 4 derivative evaluations per step)",
        "scope": "3-state electrical+mechanical subset (q current, rotor speed, rotor angle) "
        f"driven by the recorded v_q and load torque, {n} steps; friction, "
        "constraints and controllers excluded",
        "baseline_us": float(np.median(eul)) / n * cal.ns_per_tick * 1e-3,
        "variant_us": float(np.median(rk)) / n * cal.ns_per_tick * 1e-3,
        "final_speed_difference_rad_s": float(abs(se[1] - sr[1])),
    }


# ---- capacity -----------------------------------------------------------------------------------------
def lane_blocks(b):
    """The lane blocks of the rt executive (``core.drivers.rig``) for a ModelBatch of one level:
    (A0, NL, BB, UB, CB), loaded from the batch's rows."""
    from ironbird.core import soa as SOA
    from ironbird.core.drivers import rig as DR
    from ironbird.rt.runtime import aligned_zeros

    n = len(b)
    a0 = np.arange(0, n, SOA.W, dtype=np.int64)
    nl = np.minimum(SOA.W, n - a0).astype(np.int64)
    bb = aligned_zeros((a0.size, SOA.N_ROWS * SOA.W))
    ub = aligned_zeros((a0.size, L.N_INPUTS * SOA.W))
    cb = aligned_zeros((a0.size, SOA.N_SCALAR_COEFFS * SOA.W))
    DR.lanes_pack(b.X, b.KS, b.Y, b.U, b.C, a0, nl, bb, ub, cb)
    return a0, nl, bb, ub, cb


def capacity(params, sc, cal, progress=None, frames: int = 500, kernel: str = "rows") -> dict:
    """Largest N with the median compiled frame work of N full-level actuators (24 steps each)
    within 50 % of the frame; the p99 and the share of frames over budget are reported beside it
    (on a shared or virtualised machine the tail is the platform's, see ``platform``).
    ``kernel``: "rows" (one actuator after the other, ``core.step.step`` and the per-step guard)
    or "lanes" (the rt executive's lane kernel, ``core.soa`` in blocks of ``core.soa.W``); both
    hold each actuator's input row of ``tet_sequence`` (phase-shifted per actuator) for the frame,
    as the rig does, and write the states and outputs back to the rows every frame (lanes)."""
    from ironbird.core.drivers import rig as DR
    from ironbird.rt.batch import ModelBatch

    rod0 = float(sc.initial.get("rod_position_m", 0.0))
    proto = Model(params, "full", rod_position_m=rod0)
    trace = np.ascontiguousarray(sc.inputs(proto.step_rate_hz))
    frame_ns = FRAME_STEPS / proto.step_rate_hz * 1e9
    budget = 0.5 * frame_ns

    def measure(n, nframes):
        b = ModelBatch.replicate(proto, n)
        offsets = (np.arange(n, dtype=np.int64) * trace.shape[0]) // max(n, 1)
        cyc = np.empty(nframes, dtype=np.int64)
        if kernel == "lanes":
            a0, nl, bb, ub, cb = lane_blocks(b)
            DR.capacity_lanes_frames(
                b.X, b.KS, b.U, b.C, b.FL, b.Y, a0, nl, bb, ub, cb, trace, offsets, FRAME_STEPS, cyc
            )
        else:
            DR.capacity_rows_frames(b.X, b.KS, b.U, b.C, b.FL, b.Y, trace, offsets, FRAME_STEPS, cyc)
        time.sleep(0.05)  # stay below the SCHED_FIFO throttling budget
        return cyc.astype(np.float64) * cal.ns_per_tick

    measure(4, 5)
    probe = measure(64, 200)
    per_act = float(np.median(probe)) / 64
    n = max(1, int(budget / per_act))
    lo, hi = 0, None  # largest N within budget, smallest N over it
    history = []
    for _ in range(8):
        # best of two medians: another load on the machine only ever makes a frame slower
        runs = [measure(n, frames), measure(n, frames)]
        w = min(runs, key=np.median)
        med = float(np.median(w))
        p99 = float(np.percentile(w, 99))
        history.append(
            {
                "actuators": n,
                "frame_work_median_us": med * 1e-3,
                "frame_work_mean_us": float(w.mean()) * 1e-3,
                "frame_work_p99_us": p99 * 1e-3,
                "frames_over_budget": int(np.sum(w > budget)),
            }
        )
        _say(
            progress,
            f"capacity ({kernel}): {n} actuators -> frame work median {med / 1e3:.1f} us, "
            f"p99 {p99 / 1e3:.1f} us, {history[-1]['frames_over_budget']} of {frames} "
            f"frames over the {budget / 1e3:.0f} us budget",
        )
        if med <= budget:
            lo = max(lo, n)
        else:
            hi = n if hi is None else min(hi, n)
        nxt = max(1, int(n * budget / med * 0.995))
        top = hi - 1 if hi is not None else nxt
        if lo + 1 > top:
            break
        nxt = min(max(nxt, lo + 1), top)
        if hi is not None and (nxt == n or hi - lo <= max(2, lo // 50)):
            break
        if hi is not None and not (lo < nxt < hi):
            nxt = (lo + hi) // 2
        n = nxt
    best = next((h for h in history if h["actuators"] == lo), None)
    return {
        "actuators_per_core": lo,
        "estimate_from_probe": int(budget / per_act),
        "per_actuator_frame_us": best["frame_work_median_us"] / lo if best else math.nan,
        "per_actuator_step_us": (best["frame_work_median_us"] / lo / FRAME_STEPS if best else math.nan),
        "frame_us": frame_ns * 1e-3,
        "budget_us": budget * 1e-3,
        "frames": frames,
        "kernel": kernel,
        "criterion": "median of the compiled frame work (24 steps x N full-level actuators, "
        "each with its own coefficient row, tet_sequence inputs phase-shifted per "
        "actuator and held for the frame, frames back to back; best of two measurements) "
        "<= 50 % of the 2 ms frame",
        "history": history,
    }


# ---- the rig's DC network -----------------------------------------------------------------------------
def network_cost(cal, progress=None, frames: int = 100, rounds: int = 16, rig: str = "half_wing_dc") -> dict:
    """The rig frame (14 full-level EMAs of ``half_wing_dc`` on its manoeuvre, 24 steps) with its
    DC network against the same rig without it (``dc_network`` removed), on both kernels:
    ``rounds`` alternating measurements of ``frames`` frames each, median compiled EMA work per
    frame (the ticks ``RigRuntime.frame`` returns: EMA steps, network steps, coefficient
    updates, packing).  ``ratio``: best round with over best round without; ``ratio_paired``:
    the median over the rounds of (with / without) of the same round (robust to a load that
    changes between rounds)."""
    from ironbird.rt.rig import load_rig

    out = {"rig": rig, "frames": frames, "rounds": rounds}
    for kernel in ("lanes", "rows"):
        r = load_rig(rig)
        with_net = r.build(kernel)
        r.dc_network = None
        without = r.build(kernel)
        meds: dict = {"with": [], "without": []}
        for rt in (with_net, without):
            rt.frame(0.0)
        for i in range(rounds):
            for label, rt in (("with", with_net), ("without", without)):
                ticks = np.empty(frames)
                for f in range(frames):
                    ticks[f] = rt.frame((i * frames + f) * 0.002)
                meds[label].append(float(np.median(ticks)) * cal.ns_per_tick)
            time.sleep(0.02)
        w, wo = np.array(meds["with"]), np.array(meds["without"])
        out[kernel] = {
            "frame_work_with_network_us": float(w.min()) * 1e-3,
            "frame_work_without_us": float(wo.min()) * 1e-3,
            "ratio": float(w.min() / wo.min()),
            "ratio_paired": float(np.median(w / wo)),
        }
        d = out[kernel]
        _say(
            progress,
            f"DC network ({kernel}): rig frame {d['frame_work_with_network_us']:.2f} us with the network, "
            f"{d['frame_work_without_us']:.2f} us without: x{d['ratio']:.3f} "
            f"(paired x{d['ratio_paired']:.3f})",
        )
    return out


# ---- subprocesses -------------------------------------------------------------------------------------
_INTERP = r"""
import json, sys, time
cfg = json.loads(sys.argv[1])
import numba
from ironbird.sim.model import Model
from ironbird.params import load_params
from ironbird.scenarios import load_scenario
from ironbird.core.drivers import run as kernel
ps = load_params(cfg["params"], cfg["overrides"])
sc = load_scenario(cfg["scenario"])
rod0 = float(sc.initial.get("rod_position_m", 0.0))
m = Model(ps, cfg["level"], rod_position_m=rod0)
inp = sc.inputs(m.step_rate_hz)[: cfg["steps"]]
best = float("inf")
for _ in range(cfg["repeats"]):
    m.reset(rod0)
    t0 = time.perf_counter()
    kernel.run_silent(m.x, m.ks, inp, m.coefficients, m.flags, m.y)
    best = min(best, time.perf_counter() - t0)
print(json.dumps({"ns_per_step": best / inp.shape[0] * 1e9, "steps": int(inp.shape[0]),
                  "jit_disabled": bool(numba.config.DISABLE_JIT)}))
"""

_STARTUP = r"""
import json, sys
from ironbird.rt.rig import load_rig
from ironbird.rt.executive import Executive
rt = load_rig(sys.argv[1]).build()
rep = Executive(rt).run(0.01)
print(json.dumps({"first_frame_end_ns": rep.first_frame_end_ns, "frames": rep.frames,
                  "scheduler": rep.scheduler}))
"""


def _run_child(code: str, args: list[str], env: dict, timeout: float = 900.0) -> dict:
    proc = subprocess.run(
        [sys.executable, "-c", code, *args], env=env, capture_output=True, text=True, timeout=timeout
    )
    if proc.returncode != 0:
        raise RuntimeError(f"benchmark subprocess failed ({proc.returncode}): {proc.stderr.strip()[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def interpreted_vs_compiled(
    params, sc, level: str = "full", steps: int | None = None, repeats: int = 2
) -> dict:
    """Interpreted (subprocess, NUMBA_DISABLE_JIT=1) vs compiled ``run_silent`` on the same
    steps (default: the whole sequence); best of ``repeats`` / 30 runs."""
    from ironbird.core.drivers import run as kernel

    path, overrides = _params_spec(params)
    n_all = sc.n_steps(Model(params, level).step_rate_hz)
    steps = n_all if steps is None else min(int(steps), n_all)
    cfg = {
        "params": path,
        "overrides": overrides,
        "scenario": sc.name,
        "level": level,
        "steps": steps,
        "repeats": repeats,
    }
    interp = _run_child(_INTERP, [json.dumps(cfg)], _child_env(NUMBA_DISABLE_JIT="1"))
    rod0 = float(sc.initial.get("rod_position_m", 0.0))
    m = Model(params, level, rod_position_m=rod0)
    inp = np.ascontiguousarray(sc.inputs(m.step_rate_hz)[:steps])
    best = math.inf
    for _ in range(30):
        m.reset(rod0)
        t0 = time.perf_counter_ns()
        kernel.run_silent(m.x, m.ks, inp, m.coefficients, m.flags, m.y)
        best = min(best, time.perf_counter_ns() - t0)
    comp = best / inp.shape[0]
    return {
        "level": get_level(level).name,
        "steps": int(inp.shape[0]),
        "interpreted_ns_per_step": interp["ns_per_step"],
        "compiled_ns_per_step": comp,
        "ratio": interp["ns_per_step"] / comp,
        "jit_disabled": interp["jit_disabled"],
        "scope": (
            f"run_silent over the whole {sc.name} ({steps} steps)"
            if steps == n_all
            else f"run_silent over the first {steps} steps of {sc.name}"
        )
        + f", best of {repeats} interpreted / 30 compiled runs",
    }


def startup_times(rig: str = "half_wing", warm_runs: int = 2, cold: bool = True, progress=None) -> dict:
    from ironbird.rt.timebase import now_ns

    def once(env):
        t_spawn = now_ns()
        t_wall = time.perf_counter()
        r = _run_child(_STARTUP, [rig], env)
        return ((r["first_frame_end_ns"] - t_spawn) * 1e-9, time.perf_counter() - t_wall)

    env = _child_env()
    once(env)  # make sure the cache is warm
    warm = [once(env)[0] for _ in range(warm_runs)]
    out = {"rig": rig, "warm_start_to_first_frame_s": float(np.median(warm)), "warm_runs_s": warm}
    _say(progress, f"warm start to first frame: {out['warm_start_to_first_frame_s']:.2f} s")
    if cold:
        with tempfile.TemporaryDirectory(prefix="ironbird-numba-cold-") as d:
            first, wall = once(_child_env(NUMBA_CACHE_DIR=d))
        out["cold_start_to_first_frame_s"] = first
        out["cold_process_wall_s"] = wall
        out["cold_compile_s"] = first - out["warm_start_to_first_frame_s"]
        _say(progress, f"cold (fresh NUMBA_CACHE_DIR) start to first frame: {first:.1f} s")
    return out


# ---- the whole bench ----------------------------------------------------------------------------------
def run_bench(
    levels=None,
    runs: int = 100,
    params=None,
    progress=None,
    ablations: bool = True,
    capacity_check: bool = True,
    subprocesses: bool = True,
    cold: bool = True,
    seed: int = 1,
    realtime: bool = True,
    priority: int = 50,
) -> dict:
    """The whole bench (see the module docstring)."""
    from ironbird.params import load_params
    from ironbird.rt.sched import RealtimeSettings
    from ironbird.rt.timebase import calibrate, cpu_name, probe_interruptions
    from ironbird.scenarios import load_scenario

    if params is None:
        params = load_params()
    if runs < 1:
        from ironbird.errors import InputError

        raise InputError("--runs", "runs", "must be at least 1", value=runs)
    names = [get_level(n).name for n in levels] if levels else list(LEVELS)
    sc = load_scenario(SCENARIO)
    cal = calibrate()
    if not cal.ok:
        raise RuntimeError("the CPU cycle counter does not work on this machine")
    oh = counter_overhead(cal)
    _say(
        progress,
        f"cycle counter {cal.tick_hz / 1e9:.4f} GHz, empty timed bracket "
        f"{oh['ns_median']:.1f} ns ({oh['ticks_median']:.0f} ticks)",
    )
    rng = np.random.default_rng(seed)
    abl = []
    # in-process measurements pinned to one CPU at SCHED_FIFO when permitted (as the executive
    # runs); subprocesses are started after leaving it, so that they do not inherit it
    with RealtimeSettings(enable=realtime, priority=priority, lock_memory=False) as rtrep:
        _say(progress, f"scheduler: {rtrep.summary()}")
        rows = levels_tet(names, params, sc, runs, cal, oh["ns_median"], rng, progress)
        for i, r in enumerate(rows):
            _say(
                progress,
                f"[{i + 1}/{len(names)}] {r['level']} ({r['version']}): mean "
                f"{r['tet_mean_us'] * 1e3:.1f} ns (uninterrupted "
                f"{r['tet_mean_uninterrupted_us'] * 1e3:.1f} ns), p99 "
                f"{r['tet_p99_us'] * 1e3:.1f} ns, max {r['tet_max_us']:.2f} us over "
                f"{r['steps']} steps",
            )
        if ablations:
            nrep = max(3, min(runs, 20))
            abl.append(ablation_lever_arm(params, sc, max(2, min(runs, 20)), cal))
            model, trace, out = record_trace(params, sc)
            abl.append(ablation_friction(model, trace, out, nrep, cal))
            abl.append(ablation_integration(model, trace, nrep, cal))
            for a in abl:
                _say(
                    progress,
                    f"ablation {a['name']}: baseline {a['baseline_us'] * 1e3:.2f} ns,"
                    f" variant {a['variant_us'] * 1e3:.2f} ns",
                )
        cap = capacity(params, sc, cal, progress) if capacity_check else None
        cap_lanes = capacity(params, sc, cal, progress, kernel="lanes") if capacity_check else None
        net_cost = network_cost(cal, progress) if capacity_check else None
        platform = probe_interruptions(0.5)
        scheduler = rtrep.summary()
    rep = {
        "scenario": SCENARIO,
        "runs": runs,
        "steps_per_run": rows[0]["steps"] // runs,
        "steps": rows[0]["steps"] // runs,
        "repeats": runs,
        "cpu": cpu_name(),
        "cycle_counter_hz": cal.tick_hz,
        "counter_overhead_ns": oh["ns_median"],
        "counter_overhead_ticks": oh["ticks_median"],
        "interrupted_threshold_us": INTERRUPTED_NS * 1e-3,
        "scheduler": scheduler,
        "levels": rows,
        "ablations": abl,
    }
    rep["capacity"] = cap
    rep["capacity_actuators_per_core"] = cap["actuators_per_core"] if cap else None
    rep["capacity_lanes"] = cap_lanes
    rep["dc_network_cost"] = net_cost
    rep["capacity_lanes_actuators_per_core"] = cap_lanes["actuators_per_core"] if cap_lanes else None
    if subprocesses:
        _say(progress, "interpreted run (NUMBA_DISABLE_JIT=1, subprocess) ...")
        rep["interpreted"] = interpreted_vs_compiled(params, sc)
        rep["interpreted_ratio"] = rep["interpreted"]["ratio"]
        _say(progress, f"interpreted/compiled: {rep['interpreted_ratio']:.0f}x")
        rep["startup"] = startup_times(cold=cold, progress=progress)
        rep["realtime_goals"] = realtime_goals(realtime, progress)
    else:
        rep["interpreted_ratio"] = None
    rep["platform"] = platform
    rep["goals"] = evaluate_goals(rep)
    return rep


def realtime_goals(realtime: bool = True, progress=None) -> list[dict]:
    """Wall-clock goals that no test asserts (the tests run on a virtual clock): the executive
    (``rt.executive.realtime_check``) and the link on loopback (``link.demo.realtime_check``)."""
    from ironbird.link.demo import realtime_check as link_check
    from ironbird.rt.executive import realtime_check as executive_check

    _say(progress, "real-time checks: executive (1 s), link on loopback (4 s, subprocess) ...")
    return executive_check(realtime=realtime) + link_check(realtime=realtime)


def evaluate_goals(rep: dict) -> list[dict]:
    out = []
    full = next((r for r in rep["levels"] if r["level"] == "full"), None)
    if full is not None:
        out.append(
            {
                "goal": "full level mean TET per step <= 0.15 us (uninterrupted steps, "
                "counter bracket included)",
                "value": full["tet_mean_uninterrupted_us"],
                "mean_all_steps": full["tet_mean_us"],
                "net_of_counter": full["tet_net_mean_us"],
                "met": full["tet_mean_uninterrupted_us"] <= GOALS["full_tet_mean_us"],
            }
        )
    if rep.get("capacity_actuators_per_core") is not None:
        out.append(
            {
                "goal": ">= 200 full-level actuators per core at 12 kHz (median frame work < 50 % of 2 ms)",
                "value": rep["capacity_actuators_per_core"],
                "met": rep["capacity_actuators_per_core"] >= GOALS["capacity_actuators_per_core"],
            }
        )
    if rep.get("capacity_lanes_actuators_per_core") is not None:
        out.append(
            {
                "goal": ">= 1000 full-level actuators per core at 12 kHz through the lane kernel "
                "(median frame work < 50 % of 2 ms)",
                "value": rep["capacity_lanes_actuators_per_core"],
                "met": rep["capacity_lanes_actuators_per_core"] >= GOALS["capacity_lanes_actuators_per_core"],
            }
        )
    nc = rep.get("dc_network_cost")
    if nc:
        out.append(
            {
                "goal": "the rig step with its DC network within 10 % of the rig step without it "
                "(half_wing_dc, lane kernel)",
                "value": nc["lanes"]["ratio"],
                "met": nc["lanes"]["ratio"] <= 1.10,
            }
        )
    if rep.get("interpreted_ratio") is not None:
        out.append(
            {
                "goal": "compiled >= 300x faster than interpreted",
                "value": rep["interpreted_ratio"],
                "met": rep["interpreted_ratio"] >= GOALS["interpreted_ratio"],
            }
        )
    st = rep.get("startup")
    if st:
        out.append(
            {
                "goal": "warm start to first real-time frame <= 3 s",
                "value": st["warm_start_to_first_frame_s"],
                "met": st["warm_start_to_first_frame_s"] <= GOALS["warm_start_s"],
            }
        )
    out.extend(rep.get("realtime_goals", []))
    return out


def to_json(rep: dict) -> dict:
    """The report without plot samples (keys starting with "_") and with NaN/inf as null."""

    def public(v):
        if isinstance(v, dict):
            return {k: public(x) for k, x in v.items() if not k.startswith("_")}
        if isinstance(v, (list, tuple)):
            return [public(x) for x in v]
        return v

    return jsonable(public(rep))


def format_bench(rep: dict) -> str:
    lines = [
        f"{rep['scenario']}: {rep['steps_per_run']} steps x {rep['runs']} runs per level at "
        f"12 kHz, one actuator, {rep['cpu']}; cycle counter {rep['cycle_counter_hz'] / 1e9:.4f} "
        f"GHz; per-step TET read with the cycle counter (the bracket adds "
        f"{rep['counter_overhead_ns']:.1f} ns, included; 'net' subtracts it); "
        f"{rep.get('scheduler', '')}",
        f"'mean' = all steps; 'clean' = steps <= {rep['interrupted_threshold_us']:g} us "
        f"(longer ones were interrupted: 'intr'); 'net' = clean - bracket; ticks = clean "
        f"mean in counter ticks; paper = Table 5 (i3-8100, 3.6 GHz, VeriStand)",
        f"{'level':9s} {'ver':4s} {'mean ns':>8s} {'clean':>7s} {'net':>7s} {'p50':>7s} "
        f"{'p99':>7s} {'p99.9':>7s} {'max us':>8s} {'intr':>5s} {'ticks':>6s} {'states':>6s}"
        f" {'paper us':>8s} {'p.states':>8s} {'paper/ours':>10s}",
    ]
    for r in rep["levels"]:
        ps = r["paper_states"] if r["paper_states"] is not None else "-"
        lines.append(
            f"{r['level']:9s} {r['version']:4s} {r['tet_mean_us'] * 1e3:8.1f} "
            f"{r['tet_mean_uninterrupted_us'] * 1e3:7.1f} {r['tet_net_mean_us'] * 1e3:7.1f} "
            f"{r['tet_p50_us'] * 1e3:7.1f} {r['tet_p99_us'] * 1e3:7.1f} "
            f"{r['tet_p999_us'] * 1e3:7.1f} {r['tet_max_us']:8.2f} {r['interrupted_steps']:5d} "
            f"{r['cycles_per_step_uninterrupted']:6.0f} {r['states']:6d} {r['paper_tet_us']:8.3f}"
            f" {ps!s:>8s} {r['paper_tet_us'] / r['tet_mean_uninterrupted_us']:9.1f}x"
        )
    if rep.get("ablations"):
        lines.append("ablations (baseline = what the model does):")
        for a in rep["ablations"]:
            ratio = a["variant_us"] / a["baseline_us"] if a["baseline_us"] else math.nan
            lines.append(
                f"  {a['name']:28s} baseline {a['baseline_us'] * 1e3:8.2f} ns  variant "
                f"{a['variant_us'] * 1e3:8.2f} ns  variant/baseline {ratio:5.2f}  "
                f"[{a['scope']}]"
            )
    for key, label in (("capacity", "one by one"), ("capacity_lanes", "lane kernel")):
        cap = rep.get(key)
        if not cap:
            continue
        best = next((h for h in cap["history"] if h["actuators"] == cap["actuators_per_core"]), None)
        tried = ", ".join(f"{h['actuators']}: {h['frame_work_median_us']:.0f} us" for h in cap["history"])
        lines.append(
            f"capacity ({label}): {cap['actuators_per_core']} full-level actuators per core"
            + (
                f" ({cap['per_actuator_frame_us']:.2f} us per actuator-frame, "
                f"{cap['per_actuator_step_us'] * 1e3:.1f} ns per step in the batch; "
                f"median frame work {best['frame_work_median_us']:.0f} us, p99 "
                f"{best['frame_work_p99_us']:.0f} us of the {cap['budget_us']:.0f} us "
                f"budget)"
                if best
                else ""
            )
            + f"; medians tried: {tried}"
        )
    nc = rep.get("dc_network_cost")
    if nc:
        for kernel in ("lanes", "rows"):
            d = nc[kernel]
            lines.append(
                f"DC network ({kernel}, {nc['rig']}): rig frame {d['frame_work_with_network_us']:.2f} us "
                f"with, {d['frame_work_without_us']:.2f} us without (x{d['ratio']:.3f}, paired "
                f"x{d['ratio_paired']:.3f})"
            )
    it = rep.get("interpreted")
    if it:
        lines.append(
            f"interpreted (NUMBA_DISABLE_JIT=1) {it['interpreted_ns_per_step'] / 1e3:.1f} us "
            f"vs compiled {it['compiled_ns_per_step']:.1f} ns per step: "
            f"{it['ratio']:.0f}x  [{it['scope']}]"
        )
    st = rep.get("startup")
    if st:
        s = (
            f"start to first real-time frame ({st['rig']}): warm cache "
            f"{st['warm_start_to_first_frame_s']:.2f} s"
        )
        if "cold_start_to_first_frame_s" in st:
            s += (
                f", cold (fresh NUMBA_CACHE_DIR) {st['cold_start_to_first_frame_s']:.1f} s "
                f"(compile ~{st['cold_compile_s']:.1f} s)"
            )
        lines.append(s)
    pf = rep.get("platform")
    if pf:
        lines.append(
            f"platform: a {pf['duration_s']:g} s spin lost the CPU {pf['gaps']} times "
            f"(> {pf['threshold_us']:g} us), longest {pf['max_gap_us']:.0f} us, "
            f"{pf['lost_share'] * 100:.2f} % of the time"
        )
    for g in rep.get("goals", []):
        lines.append(f"goal {'MET    ' if g['met'] else 'NOT MET'} {g['goal']}: {g['value']:.4g}")
    return "\n".join(lines)


def plot_bench(rep: dict, path: str) -> str:
    """Figure 16 analog: TET distribution per level (violins, mean dots), states on a 2nd axis;
    below, mean TET beside the paper's Table 5."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    rows = rep["levels"]
    fig = Figure(figsize=(10, 7.5), dpi=120)
    ax = fig.add_subplot(2, 1, 1)
    xs = np.arange(1, len(rows) + 1)
    data = []
    for r in rows:
        s = np.asarray(r.get("_sample_us", [r["tet_mean_us"]]))
        hi = r["tet_p999_us"]
        data.append(s[s <= hi] if np.any(s <= hi) else s)
    parts = ax.violinplot(data, positions=xs, widths=0.8, showextrema=False)
    for b in parts["bodies"]:
        b.set_facecolor("tab:blue")
        b.set_alpha(0.55)
    ax.plot(
        xs, [r["tet_mean_us"] for r in rows], "o", color="gold", mec="k", ms=7, label="mean TET", zorder=3
    )
    ax.plot(xs, [r["tet_p99_us"] for r in rows], "_", color="k", ms=14, label="p99")
    ax.set_ylim(0, 1.1 * max(r["tet_p999_us"] for r in rows))
    ax.set_xticks(xs, [f"{r['level']}\n{r['version']}" for r in rows])
    ax.set_ylabel("TET per step [us]")
    ax.set_title(
        f"TET distribution per level, {rep['scenario']} x {rep['runs']} runs (violins clipped at p99.9)"
    )
    ax.grid(axis="y", alpha=0.4)
    ax2 = ax.twinx()
    ax2.plot(xs, [r["states"] for r in rows], "s-", color="tab:red", label="states (ours)")
    ax2.plot(
        xs,
        [r["paper_states"] if r["paper_states"] is not None else np.nan for r in rows],
        "x--",
        color="tab:red",
        alpha=0.6,
        label="states (paper)",
    )
    ax2.set_ylabel("number of states", color="tab:red")
    ax2.set_ylim(0, max(r["states"] for r in rows) * 1.3)
    h1, l1 = ax.get_legend_handles_labels()
    h2, l2 = ax2.get_legend_handles_labels()
    ax.legend(h1 + h2, l1 + l2, loc="upper left", fontsize=8)
    bx = fig.add_subplot(2, 1, 2)
    bx.bar(xs - 0.2, [r["tet_mean_us"] for r in rows], 0.4, label="ironbird (this machine)")
    bx.bar(xs + 0.2, [r["paper_tet_us"] for r in rows], 0.4, label="paper Table 5 (i3-8100, VeriStand)")
    bx.set_yscale("log")
    bx.set_xticks(xs, [f"{r['level']}\n{r['version']}" for r in rows])
    bx.set_ylabel("mean TET per step [us]")
    bx.grid(axis="y", alpha=0.4, which="both")
    bx.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    return path
