"""doStep cost of an exported FMU from a C host and from FMPy, beside the in-process step.

One workload for all: the level's model at rest, a +-0.5 mm rod position square wave (period 1 s)
on the position command, ``frames`` communication steps of 2 ms (24 kernel steps each), all
outputs read after each step.  Figures (ns per 2 ms frame unless said otherwise):

* ``c_host``: ``fmi2_host.c`` (dlopen, fmi2SetReal + fmi2DoStep + fmi2GetReal per frame), mean and
  best of ``repeats`` runs, clock_gettime(CLOCK_MONOTONIC);
* ``fmpy_frame``: FMPy's FMU2Slave, setReal + doStep + getReal per frame (ctypes per call);
* ``fmpy_do_step``: FMPy's doStep alone (perf_counter_ns around each call);
* ``in_process_step_n``: ``Model.step_n(24)`` from Python per frame (the Numba dispatcher call);
* ``in_process_kernel``: the compiled kernel alone, ``drivers.run.run_silent`` over the same inputs inside
  compiled code (24 x ns per step): the lower bound of all the above.

``python -m ironbird.fmu.bench [--level full] [--frames 5000] [--repeats 10] [--json]``
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

from ironbird.core import layout as L


def _command(k: int) -> float:
    return 0.0005 if (k // 250) % 2 else -0.0005  # the host's square wave (fmi2_host.c)


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    import platform

    return platform.processor() or platform.machine()


def _best_mean(samples):
    s = np.asarray(samples, dtype=float)
    return {"mean_ns": float(s.mean()), "min_ns": float(s.min())}


def run_fmu_bench(
    level: str = "full", frames: int = 5000, repeats: int = 10, params=None, cpu: str | None = None
) -> dict:
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    from ironbird.core.drivers import run as kernel
    from ironbird.fmu import build
    from ironbird.fmu.exporter import export_fmu
    from ironbird.sim.model import Model

    n_sub, h = 24, 0.002
    with tempfile.TemporaryDirectory(prefix="ironbird_fmu_bench_") as tmp:
        root = Path(tmp)
        kw = {"cpu": cpu} if cpu else {}
        path = export_fmu(params, level, (), h, root / "bench.fmu", **kw)
        with zipfile.ZipFile(path) as zf:
            zf.extractall(root / "fmu")
        md = read_model_description(str(path))
        so = root / "fmu/binaries/linux64/ironbird_ema.so"
        host = build.compile_host(root / "fmi2_host")
        proc = subprocess.run(
            [
                str(host),
                str(so),
                md.guid,
                (root / "fmu").as_uri(),
                str(frames),
                repr(h),
                "bench",
                str(repeats),
            ],
            capture_output=True,
            text=True,
        )
        if proc.returncode != 0:
            raise RuntimeError(f"fmi2_host failed: {proc.stderr}")
        c_host = json.loads(proc.stdout)

        fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=str(root / "fmu"),
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName="bench",
        )
        vin = [L.IN_POSITION_CMD]
        vout = list(range(1000, 1000 + L.N_OUTPUTS))
        frame_samples, step_samples = [], []

        def restart():
            fmu.reset()
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
            fmu.exitInitializationMode()

        fmu.instantiate()  # once: FMPy's freeInstance also unloads the library
        for r in range(repeats + 1):
            restart()
            t0 = time.perf_counter_ns()
            for k in range(frames):
                fmu.setReal(vin, [_command(k)])
                fmu.doStep(k * h, h)
                fmu.getReal(vout)
            t_frames = (time.perf_counter_ns() - t0) / frames
            restart()
            acc = 0
            for k in range(frames):
                fmu.setReal(vin, [_command(k)])
                t1 = time.perf_counter_ns()
                fmu.doStep(k * h, h)
                acc += time.perf_counter_ns() - t1
            if r:
                frame_samples.append(t_frames)
                step_samples.append(acc / frames)
        fmu.terminate()
        fmu.freeInstance()

    model = Model(params, level)
    py_samples, kernel_samples = [], []
    inputs = np.tile(model.u, (frames, 1))
    inputs[:, L.IN_POSITION_CMD] = [_command(k) for k in range(frames)]
    held = np.repeat(inputs, n_sub, axis=0)
    for r in range(repeats + 1):
        model.reset()
        t0 = time.perf_counter_ns()
        for k in range(frames):
            model.u[L.IN_POSITION_CMD] = _command(k)
            model.step_n(n_sub)
        t_py = (time.perf_counter_ns() - t0) / frames
        rod_in_process = model.y[L.Y_XR]
        model.reset()
        t0 = time.perf_counter_ns()
        kernel.run_silent(model.x, model.ks, held, model.coefficients, model.flags, model.y)
        t_k = (time.perf_counter_ns() - t0) / frames
        if r:
            py_samples.append(t_py)
            kernel_samples.append(t_k)
    return {
        "level": model.level.name,
        "version": model.level.version,
        "frames": frames,
        "steps_per_frame": n_sub,
        "repeats": repeats,
        "cpu": _cpu_name(),
        "target_cpu": cpu or build.DEFAULT_CPU,
        "c_host": {"mean_ns": c_host["mean_ns_per_do_step"], "min_ns": c_host["min_ns_per_do_step"]},
        "fmpy_frame": _best_mean(frame_samples),
        "fmpy_do_step": _best_mean(step_samples),
        "in_process_step_n": _best_mean(py_samples),
        "in_process_kernel": _best_mean(kernel_samples),
        "c_host_rod_position_m": c_host["rod_position_m"],
        "in_process_rod_position_m": float(rod_in_process),
        "same_final_rod_position": c_host["rod_position_m"] == float(rod_in_process),
    }


def format_report(rep: dict) -> str:
    rows = [
        ("C host: fmi2SetReal + fmi2DoStep + fmi2GetReal", "c_host"),
        ("FMPy FMU2Slave: setReal + doStep + getReal", "fmpy_frame"),
        ("FMPy FMU2Slave: doStep alone", "fmpy_do_step"),
        ("in-process Model.step_n(24) from Python", "in_process_step_n"),
        ("in-process kernel alone (compiled loop)", "in_process_kernel"),
    ]
    lines = [
        f"FMU doStep, level {rep['level']} ({rep['version']}): {rep['frames']} frames of "
        f"{rep['steps_per_frame']} steps (2 ms) x {rep['repeats']} runs, {rep['cpu']}, "
        f"FMU object for {rep['target_cpu']}",
        f"{'':52s} {'mean us':>8s} {'best us':>8s} {'ns/step':>8s} {'budget':>7s}",
    ]
    for text, key in rows:
        r = rep[key]
        lines.append(
            f"{text:52s} {r['mean_ns'] / 1e3:8.2f} {r['min_ns'] / 1e3:8.2f} "
            f"{r['mean_ns'] / rep['steps_per_frame']:8.1f} "
            f"{r['mean_ns'] / 2e6 * 100:6.2f}%"
        )
    lines.append(
        "budget: share of the 2 ms frame; ns/step: mean / 24; C host and in-process "
        "final rod position " + ("identical" if rep["same_final_rod_position"] else "DIFFERENT")
    )
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m ironbird.fmu.bench", description=__doc__.split("\n")[0])
    p.add_argument("--level", default="full")
    p.add_argument("--frames", type=int, default=5000)
    p.add_argument("--repeats", type=int, default=10)
    p.add_argument("--cpu", default=None, help="LLVM target CPU of the FMU object (default x86-64)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    rep = run_fmu_bench(args.level, args.frames, args.repeats, cpu=args.cpu)
    print(json.dumps(rep) if args.json else format_report(rep))
    return 0


if __name__ == "__main__":
    sys.exit(main())
