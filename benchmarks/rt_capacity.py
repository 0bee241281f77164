"""rt capacity of one core, the lane kernel beside the one-by-one path, in one process.

    python benchmarks/rt_capacity.py [--frames 500] [--json]

``ironbird bench``'s capacity measurement (``ironbird.bench.step.capacity``) only: the largest
number of full-level actuators whose median compiled frame work (24 steps at 12 kHz, inputs of
tet_sequence held per frame, states written back to the rows every frame) stays within 50 % of
the 2 ms frame, for ``kernel="rows"`` and ``kernel="lanes"`` one after the other (wall clock
through the cycle counter: on a loaded machine other processes' time counts).  Then the
load-robust figure: process CPU time of ``--cpu-frames`` frames of ``--cpu-actuators`` actuators
on each path, interleaved rows/lanes ``--cpu-reps`` times (best of each), as CPU ns per
actuator-step and the actuators that 50 % of a frame would carry at that cost.  One JSON line
with ``--json``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=500)
    ap.add_argument("--cpu-actuators", type=int, default=512)
    ap.add_argument("--cpu-frames", type=int, default=100)
    ap.add_argument("--cpu-reps", type=int, default=5)
    ap.add_argument("--no-capacity", action="store_true", help="only the CPU-time figure")
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    from ironbird.bench.step import SCENARIO, capacity
    from ironbird.params import load_params
    from ironbird.rt.timebase import calibrate, cpu_name
    from ironbird.scenarios import load_scenario

    params = load_params()
    sc = load_scenario(SCENARIO)
    cal = calibrate()
    say = (lambda m: print(m, file=sys.stderr, flush=True)) if a.json else print
    out = {"cpu": cpu_name()}
    if not a.no_capacity:
        for kernel in ("rows", "lanes"):
            r = capacity(params, sc, cal, sys.stderr, frames=a.frames, kernel=kernel)
            out[kernel] = r
            out[f"{kernel}_actuators_per_core"] = r["actuators_per_core"]
        out["lanes_over_rows"] = out["lanes_actuators_per_core"] / out["rows_actuators_per_core"]
    out.update(cpu_time(params, sc, a.cpu_actuators, a.cpu_frames, a.cpu_reps, say))

    out["load_average"] = list(os.getloadavg())
    if a.json:
        print(json.dumps(out))
    else:
        if not a.no_capacity:
            print(
                f"{out['cpu']}: capacity (wall) rows {out['rows_actuators_per_core']} actuators/core, "
                f"lanes {out['lanes_actuators_per_core']} ({out['lanes_over_rows']:.2f}x)"
            )
        c = out["cpu_ns_per_actuator_step"]
        print(
            f"CPU time: rows {c['rows']:.1f} ns, lanes {c['lanes']:.1f} ns per actuator-step "
            f"({out['cpu_gain_lanes_over_rows']:.2f}x): 50 % of a frame carries "
            f"{out['cpu_actuators_per_core']['rows']} / {out['cpu_actuators_per_core']['lanes']} actuators; "
            f"load {out['load_average']}"
        )
    return 0


def cpu_time(params, sc, n, frames, reps, say) -> dict:
    """Process CPU time per actuator-step of both capacity paths (``core.drivers.rig``)."""
    import time

    import numpy as np

    from ironbird.bench.step import FRAME_STEPS, lane_blocks
    from ironbird.core.drivers import rig as DR
    from ironbird.rt.batch import ModelBatch
    from ironbird.sim.model import Model

    proto = Model(params, "full", rod_position_m=float(sc.initial.get("rod_position_m", 0.0)))
    trace = np.ascontiguousarray(sc.inputs(proto.step_rate_hz))
    offsets = (np.arange(n, dtype=np.int64) * trace.shape[0]) // n
    best = {"rows": np.inf, "lanes": np.inf}
    for rep in range(reps):
        for kernel in ("rows", "lanes"):
            b = ModelBatch.replicate(proto, n)
            cyc = np.empty(frames, dtype=np.int64)
            if kernel == "lanes":
                a0, nl, bb, ub, cb = lane_blocks(b)
                args = (b.X, b.KS, b.U, b.C, b.FL, b.Y, a0, nl, bb, ub, cb, trace, offsets, FRAME_STEPS)
                DR.capacity_lanes_frames(*args, cyc[:2])  # compiled, warm
                c0 = time.process_time_ns()
                DR.capacity_lanes_frames(*args, cyc)
            else:
                args = (b.X, b.KS, b.U, b.C, b.FL, b.Y, trace, offsets, FRAME_STEPS)
                DR.capacity_rows_frames(*args, cyc[:2])
                c0 = time.process_time_ns()
                DR.capacity_rows_frames(*args, cyc)
            ns = (time.process_time_ns() - c0) / (frames * FRAME_STEPS * n)
            best[kernel] = min(best[kernel], ns)
            say(f"[{rep + 1}/{reps}] {kernel}: {n} actuators x {frames} frames: {ns:.1f} CPU ns per step")
    budget_ns = 0.5 * FRAME_STEPS / proto.step_rate_hz * 1e9
    return {
        "cpu_actuators": n,
        "cpu_frames": frames,
        "cpu_ns_per_actuator_step": best,
        "cpu_gain_lanes_over_rows": best["rows"] / best["lanes"],
        "cpu_actuators_per_core": {k: int(budget_ns / (FRAME_STEPS * v)) for k, v in best.items()},
    }


if __name__ == "__main__":
    raise SystemExit(main())
