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
  compiled code (24 x ns per step): the lower bound of all the above;
* ``c_host_fmi3``, ``fmpy_fmi3_frame``: the same two measurements on the FMI 3.0 export
  (``fmi3_host.c``: fmi3SetFloat64 + fmi3DoStep + fmi3GetFloat64 + fmi3GetInt32; FMPy's FMU3Slave);
* ``wine_c_host``, ``wine_c_host_fmi3`` (``--wine``): the Windows DLLs of the same FMUs, from the
  hosts built with MinGW-w64 and run under Wine (QueryPerformanceCounter).

``python -m ironbird.fmu.bench [--level full] [--frames 5000] [--repeats 10] [--wine] [--json]``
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


def _c_host_bench(cmd: list, what: str, env=None) -> dict:
    proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, env=env)
    if proc.returncode != 0:
        raise RuntimeError(f"{what} failed: {proc.stderr}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run_fmu_bench(
    level: str = "full",
    frames: int = 5000,
    repeats: int = 10,
    params=None,
    cpu: str | None = None,
    wine: bool = False,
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
        extra = {}
        for v in (2, 3):
            path = export_fmu(params, level, (), h, root / f"bench{v}.fmu", fmi_version=v, windows=wine, **kw)
            with zipfile.ZipFile(path) as zf:
                zf.extractall(root / f"fmu{v}")
            token = read_model_description(str(path)).guid
            args = [token, (root / f"fmu{v}/resources").as_uri(), frames, repr(h), "bench", repeats]
            so = root / f"fmu{v}/binaries/{build.TARGETS['linux'][v]}/ironbird_ema.so"
            host = build.compile_host(root / f"fmi{v}_host", v)
            extra[f"c_host_fmi{v}"] = _c_host_bench([host, so, *args], f"fmi{v}_host")
            if wine:
                exe = build.compile_host(root / f"fmi{v}_host.exe", v, "windows")
                dll = root / f"fmu{v}/binaries/{build.TARGETS['windows'][v]}/ironbird_ema.dll"
                extra[f"wine_fmi{v}"] = _c_host_bench(
                    [*build.wine_command(), exe, dll, *args], f"fmi{v}_host.exe under Wine", build.wine_env()
                )
        c_host = extra["c_host_fmi2"]
        md = read_model_description(str(root / "bench2.fmu"))
        fmi3_frames = _fmpy_fmi3_frames(root / "bench3.fmu", root / "fmu3", frames, h, repeats)

        fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=str(root / "fmu2"),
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
        "c_host_fmi3": _host_figures(extra["c_host_fmi3"]),
        "fmpy_fmi3_frame": _best_mean(fmi3_frames),
        **(
            {
                "wine_c_host": _host_figures(extra["wine_fmi2"]),
                "wine_c_host_fmi3": _host_figures(extra["wine_fmi3"]),
            }
            if wine
            else {}
        ),
        "c_host_rod_position_m": c_host["rod_position_m"],
        "in_process_rod_position_m": float(rod_in_process),
        "same_final_rod_position": all(e["rod_position_m"] == float(rod_in_process) for e in extra.values()),
    }


def _host_figures(out: dict) -> dict:
    return {"mean_ns": out["mean_ns_per_do_step"], "min_ns": out["min_ns_per_do_step"]}


def _fmpy_fmi3_frames(path, unzipdir, frames, h, repeats) -> list:
    """FMPy's FMU3Slave: fmi3SetFloat64 + fmi3DoStep + fmi3GetFloat64/fmi3GetInt32 per frame."""
    from fmpy import read_model_description
    from fmpy.fmi3 import FMU3Slave

    from ironbird.fmu.exporter import fmi3_types

    md = read_model_description(str(path))
    fmu = FMU3Slave(
        guid=md.guid,
        unzipDirectory=str(unzipdir),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="bench3",
    )
    _, out_types = fmi3_types()
    vf = [1000 + i for i, t in enumerate(out_types) if t == 0]
    vi = [1000 + i for i, t in enumerate(out_types) if t == 1]
    vin = [L.IN_POSITION_CMD]
    samples = []
    fmu.instantiate()
    for r in range(repeats + 1):
        fmu.reset()
        fmu.enterInitializationMode(startTime=0.0)
        fmu.exitInitializationMode()
        t0 = time.perf_counter_ns()
        for k in range(frames):
            fmu.setFloat64(vin, [_command(k)])
            fmu.doStep(k * h, h)
            fmu.getFloat64(vf)
            fmu.getInt32(vi)
        if r:
            samples.append((time.perf_counter_ns() - t0) / frames)
    fmu.terminate()
    fmu.freeInstance()
    return samples


def format_report(rep: dict) -> str:
    rows = [
        ("C host: fmi2SetReal + fmi2DoStep + fmi2GetReal", "c_host"),
        ("C host, FMI 3.0: SetFloat64 + DoStep + GetFloat64/Int32", "c_host_fmi3"),
        ("Wine, win64 DLL: fmi2SetReal + fmi2DoStep + fmi2GetReal", "wine_c_host"),
        ("Wine, x86_64-windows DLL, FMI 3.0", "wine_c_host_fmi3"),
        ("FMPy FMU2Slave: setReal + doStep + getReal", "fmpy_frame"),
        ("FMPy FMU3Slave: setFloat64 + doStep + getFloat64/Int32", "fmpy_fmi3_frame"),
        ("FMPy FMU2Slave: doStep alone", "fmpy_do_step"),
        ("in-process Model.step_n(24) from Python", "in_process_step_n"),
        ("in-process kernel alone (compiled loop)", "in_process_kernel"),
    ]
    lines = [
        f"FMU doStep, level {rep['level']} ({rep['version']}): {rep['frames']} frames of "
        f"{rep['steps_per_frame']} steps (2 ms) x {rep['repeats']} runs, {rep['cpu']}, "
        f"FMU object for {rep['target_cpu']}",
        f"{'':56s} {'mean us':>8s} {'best us':>8s} {'ns/step':>8s} {'budget':>7s}",
    ]
    for text, key in rows:
        if key not in rep:
            continue
        r = rep[key]
        lines.append(
            f"{text:56s} {r['mean_ns'] / 1e3:8.2f} {r['min_ns'] / 1e3:8.2f} "
            f"{r['mean_ns'] / rep['steps_per_frame']:8.1f} "
            f"{r['mean_ns'] / 2e6 * 100:6.2f}%"
        )
    lines.append(
        "budget: share of the 2 ms frame; ns/step: mean / 24; final rod positions of every "
        "C host (Linux, Wine) and in-process "
        + ("identical" if rep["same_final_rod_position"] else "DIFFERENT")
    )
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m ironbird.fmu.bench", description=__doc__.split("\n")[0])
    p.add_argument("--level", default="full")
    p.add_argument("--frames", type=int, default=5000)
    p.add_argument("--repeats", type=int, default=10)
    p.add_argument("--cpu", default=None, help="LLVM target CPU of the FMU object (default x86-64)")
    p.add_argument(
        "--wine", action="store_true", help="also time the Windows DLLs under Wine (MinGW-w64, wine)"
    )
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    rep = run_fmu_bench(args.level, args.frames, args.repeats, cpu=args.cpu, wine=args.wine)
    print(json.dumps(rep) if args.json else format_report(rep))
    return 0


if __name__ == "__main__":
    sys.exit(main())
