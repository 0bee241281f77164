"""Campaign throughput end to end against the lane kernel alone, and its scaling from 1 to N
workers (issue 19): a benchmark, not a test.

    python benchmarks/campaign_throughput.py                      # 256 runs x 4 s, 1 and 2 workers
    python benchmarks/campaign_throughput.py --duration 10        # 256 runs x 10 s
    python benchmarks/campaign_throughput.py --runs 64 --duration 2 --workers 1 --json

The campaign is ``examples/campaigns/balanced.toml`` (every fault class, dispersed parameters,
15 signals at 1 kHz) on one scenario (``--scenario``) with ``runs_per_case`` raised to give
``--runs`` runs.  Three measurements, one after the other on this machine:

* the lane kernel alone: the campaign's batches (every run, ``--kernel-runs`` fewer; the first
  batch, which loads the compiled kernel, is not timed), set up as the campaign does (parameter
  sets, frame inputs, coefficient vectors), then only ``sim.lanes.run_soa`` timed, and inside it
  the compiled ``core.soa.soa_record`` call alone, one Numba thread on one core;
* ``ironbird campaign --json`` with 1 worker on one core (affinity {0}) and with N workers on N
  cores, each in a fresh output folder; their ``time_split`` says where the time went.

Printed: simulated seconds per wall second and per CPU second of each, the campaign's share of
the kernel's throughput (wall: end-to-end rate / (workers x kernel rate); CPU: end-to-end rate
per CPU second of the workers and the campaign process / the kernel's, for ``run_soa`` and for the
compiled call), the compiled kernel's share of the campaign's CPU measured inside the campaign
(``time_split.kernel_call_cpu_share``: the firm figure on a shared machine, since every phase of
one run sees the same load), the CPU per run by phase and the 1 -> N scaling (wall: on a shared
machine it says more about the other jobs than about the campaign), with the machine's load
(``os.getloadavg``) before and after each, since a shared machine depresses wall-clock figures.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
EXAMPLE = REPO / "examples" / "campaigns" / "balanced.toml"


def spec_text(runs: int, duration_s: float, scenario: str, batch_size: int | None) -> str:
    text = EXAMPLE.read_text()
    per_case = max(1, runs // 8)
    text = re.sub(r"(?m)^scenarios = .*$", f'scenarios = ["{scenario}"]', text)
    text = re.sub(r"(?m)^duration_s = .*$", f"duration_s = {duration_s!r}", text)
    text = re.sub(r"(?m)^runs_per_case = .*$", f"runs_per_case = {per_case}", text)
    if batch_size is not None:
        text = re.sub(r"(?m)^batch_size = .*$", f"batch_size = {batch_size}", text)
    return text


def load() -> str:
    return "load average {:.2f} {:.2f} {:.2f}".format(*os.getloadavg())


def kernel_alone(spec_path: Path, out: Path, max_runs: int) -> dict:
    """The lane kernel on the campaign's own batches (set up outside the timing), 1 thread."""
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    import numba

    numba.set_num_threads(1)
    from ironbird.campaign import load_spec, plan
    from ironbird.campaign.execute import LEVEL, _batches, frame_inputs, run_params
    from ironbird.campaign.schedule import LABEL_SIGNALS
    from ironbird.core import soa as K
    from ironbird.scenarios import Scenario
    from ironbird.sim import batch as B
    from ironbird.sim.lanes import run_soa
    from ironbird.sim.recording import anti_alias_sos, decimation

    spec = load_spec(spec_path, output_dir=out)
    runs = [r for r in plan(spec) if r.invalid is None][: max_runs or None]
    scen = {s.name: Scenario.from_dict(s.scenario.to_dict()) for s in spec.scenarios}
    signals = list(spec.signals) + [s for s in dict.fromkeys(LABEL_SIGNALS.values()) if s not in spec.signals]
    sig, flt = B._signal_indices(signals)
    wall = cpu = sim = 0.0
    inner = {"wall": 0.0, "cpu": 0.0}
    compiled = K.soa_record

    def timed(*args):  # the compiled kernel call alone, inside run_soa
        w0, c0 = time.perf_counter(), time.process_time()
        compiled(*args)
        inner["wall"] += time.perf_counter() - w0
        inner["cpu"] += time.process_time() - c0

    K.soa_record = timed
    for k, batch in enumerate(_batches(runs, spec.batch_size)):
        prepared = []
        for r in batch:
            sc = scen[r.scenario]
            ps = run_params(spec.params.values, r, spec.source)
            fr = frame_inputs(r, sc, spec.source)
            x0 = float(sc.initial.get("rod_position_m", 0.0))
            prepared.append(B.Prepared(B.Instance(ps, LEVEL, fr, x0)))
        rate = prepared[0].step_rate_hz
        n_frame = int(round(rate / B.FRAME_RATE_HZ))
        n_dec = decimation(spec.rate_hz, rate)
        n_rec = prepared[0].frames.shape[0] * n_frame // n_dec
        sos = anti_alias_sos(spec.anti_alias_order, spec.rate_hz, rate)
        w0, c0 = time.perf_counter(), time.process_time()
        run_soa(prepared, sig, flt, sos, n_rec, n_frame, n_dec)
        w, c = time.perf_counter() - w0, time.process_time() - c0
        if k == 0:
            inner.update(wall=0.0, cpu=0.0)
            continue  # the first call loads the compiled kernel
        wall, cpu, sim = wall + w, cpu + c, sim + sum(r.duration_s for r in batch)
    K.soa_record = compiled
    return {
        "runs": len(runs),
        "batch_size": spec.batch_size,
        "simulated_s": sim,
        "wall_s": wall,
        "cpu_s": cpu,
        "compiled_call_wall_s": inner["wall"],
        "compiled_call_cpu_s": inner["cpu"],
    }


def campaign(spec_path: Path, out: Path, workers: int, cores: set[int]) -> dict:
    cmd = [sys.executable, "-m", "ironbird", "campaign", str(spec_path), "--workers", str(workers)]
    cmd += ["--out", str(out), "--json", "--quiet"]
    t0 = time.perf_counter()
    r = subprocess.run(
        cmd, capture_output=True, text=True, preexec_fn=lambda: os.sched_setaffinity(0, cores), check=False
    )
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"campaign failed ({r.returncode}): {r.stderr[-2000:]}")
    s = json.loads(r.stdout)
    s["process_wall_s"] = wall  # including the interpreter's start and the plan
    return s


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=256)
    ap.add_argument("--duration", type=float, default=4.0, help="seconds simulated per run")
    ap.add_argument("--scenario", default="flight_profile")
    ap.add_argument("--workers", default="1,2", help="worker counts, e.g. 1,2")
    ap.add_argument("--batch-size", type=int, default=None, help="override the spec's batch_size")
    ap.add_argument(
        "--kernel-runs", type=int, default=0, help="runs timed for the kernel alone (default 0: every run)"
    )
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    counts = [int(x) for x in args.workers.split(",")]
    cpus = sorted(os.sched_getaffinity(0))
    work = Path(tempfile.mkdtemp(prefix="ironbird-campaign-bench-"))
    report: dict = {"cpu": _cpu_name(), "cores": len(cpus), "runs": args.runs, "duration_s": args.duration}
    try:
        spec_path = work / "bench.toml"
        spec_path.write_text(spec_text(args.runs, args.duration, args.scenario, args.batch_size))
        say(f"campaign bench: {args.runs} runs x {args.duration:g} s of {args.scenario}; {load()}")
        before = load()
        k = subprocess.run(
            [sys.executable, __file__, "--_kernel", str(spec_path), str(work / "k"), str(args.kernel_runs)],
            capture_output=True,
            text=True,
            check=True,
        )
        kern = json.loads(k.stdout)
        kern.update(load_before=before, load_after=load())
        kern["sim_s_per_wall_s"] = kern["simulated_s"] / kern["wall_s"]
        kern["sim_s_per_cpu_s"] = kern["simulated_s"] / kern["cpu_s"]
        kern["compiled_sim_s_per_cpu_s"] = kern["simulated_s"] / kern["compiled_call_cpu_s"]
        report["kernel"] = kern
        say(
            f"  lane kernel alone (1 core, batches of {kern['batch_size']}): {kern['sim_s_per_wall_s']:.1f} "
            f"sim-s/wall-s, {kern['sim_s_per_cpu_s']:.1f} sim-s/CPU-s (sim.lanes.run_soa; the compiled "
            f"call alone {kern['compiled_sim_s_per_cpu_s']:.1f}); {kern['simulated_s']:g} s simulated; "
            f"{kern['load_after']}"
        )
        report["campaigns"] = {}
        for n in counts:
            cores = set(cpus[:n])
            before = load()
            s = campaign(spec_path, work / f"w{n}", n, cores)
            ts = s["time_split"]
            w, c = ts["worker_s"], ts["worker_cpu_s"]
            # all the CPU: the workers' phases (or their processes' whole CPU, task transfers
            # included, where larger) with the fork server, and the campaign process
            cpu_all = ts["cpu_s"]
            row = {
                "workers": n,
                "cores": sorted(cores),
                "load_before": before,
                "load_after": load(),
                "wall_s": s["wall_s"],
                "process_wall_s": s["process_wall_s"],
                "simulated_s": s["simulated_s"],
                "sim_s_per_wall_s": s["sim_seconds_per_wall_second"],
                "sim_s_per_cpu_s": s["simulated_s"] / cpu_all if cpu_all else 0.0,
                "share_of_kernel_wall": s["sim_seconds_per_wall_second"] / (n * kern["sim_s_per_wall_s"]),
                "share_of_kernel_cpu": s["simulated_s"] / cpu_all / kern["sim_s_per_cpu_s"]
                if cpu_all
                else 0.0,
                "share_of_compiled_kernel_cpu": s["simulated_s"] / cpu_all / kern["compiled_sim_s_per_cpu_s"]
                if cpu_all
                else 0.0,
                "kernel_cpu_share": c["kernel"] / cpu_all if cpu_all else 0.0,
                "kernel_call_cpu_share": ts["kernel_call_cpu_share"],
                "per_run_cpu_ms": {k: 1e3 * v / max(1, s["executed"]) for k, v in c.items()},
                "time_split": ts,
            }
            report["campaigns"][str(n)] = row
            say(
                f"  campaign, {n} worker(s) on {n} core(s): {row['sim_s_per_wall_s']:.1f} sim-s/wall-s "
                f"({100 * row['share_of_kernel_wall']:.0f} % of {n} x kernel), "
                f"{row['sim_s_per_cpu_s']:.1f} sim-s/CPU-s ({100 * row['share_of_kernel_cpu']:.0f} % of the "
                f"kernel's, {100 * row['share_of_compiled_kernel_cpu']:.0f} % of the compiled call's); wall "
                f"{s['wall_s']:.1f} s ({s['process_wall_s']:.1f} s with interpreter start)"
            )
            say(
                "    worker wall s: "
                + ", ".join(f"{k} {v:.2f}" for k, v in w.items())
                + f", idle {ts['worker_idle_s']:.2f}"
            )
            say(
                "    worker CPU s:  "
                + ", ".join(f"{k} {v:.2f}" for k, v in c.items())
                + f"; campaign process CPU {ts['campaign_process_s']['cpu']:.2f} "
                f"(writing {ts['campaign_process_s']['writing_cpu']:.2f}); fork server (in start-up) "
                f"{ts['fork_server_s']['startup_cpu']:.2f}"
            )
            say(
                f"    in this campaign: the compiled kernel's calls {ts['kernel_call_s']['cpu']:.2f} CPU-s "
                f"of "
                f"{cpu_all:.2f} (workers and campaign process): {100 * ts['kernel_call_cpu_share']:.0f} %; "
                f"the kernel phase (with the block packing and record copy) "
                f"{100 * row['kernel_cpu_share']:.0f} %"
            )
            say("    per run CPU ms: " + ", ".join(f"{k} {v:.2f}" for k, v in row["per_run_cpu_ms"].items()))
            say(f"    {row['load_before']} -> {row['load_after']}")
        if len(counts) > 1:
            a, b = report["campaigns"][str(counts[0])], report["campaigns"][str(counts[-1])]
            report["scaling_wall"] = b["sim_s_per_wall_s"] / a["sim_s_per_wall_s"]
            report["scaling_cpu"] = b["sim_s_per_cpu_s"] / a["sim_s_per_cpu_s"]
            say(f"  scaling {counts[0]} -> {counts[-1]} workers: {report['scaling_wall']:.2f}x (wall)")
        if args.json:
            print(json.dumps(report, indent=1))
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return 0


def say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _cpu_name() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


if __name__ == "__main__":
    if len(sys.argv) == 5 and sys.argv[1] == "--_kernel":
        print(json.dumps(kernel_alone(Path(sys.argv[2]), Path(sys.argv[3]), int(sys.argv[4]))))
        sys.exit(0)
    sys.exit(main())
