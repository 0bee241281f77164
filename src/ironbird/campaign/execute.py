"""Running a campaign: batches of runs as tasks, on local processes, in this process or on a Dask
distributed cluster, with the workers writing their own run files.

* default: a ``concurrent.futures.ProcessPoolExecutor`` of ``workers`` processes (default: the
  CPUs this process may use; forked from a fork server that has imported the model once, each
  worker loads the compiled kernels once and keeps them for the whole campaign; one Numba thread
  each when they fill the cores).  They send each finished run's Parquet bytes back and the
  campaign process writes the files on background threads while the workers go on simulating.
  On Linux each worker is killed with the campaign process (``PR_SET_PDEATHSIG`` on the fork
  server, which exits with the campaign), so a killed campaign leaves nobody writing into its folder;
* ``workers=0``: every batch in the calling process (no pool; for debugging and small runs);
* ``scheduler="tcp://HOST:PORT"``: ``dask.distributed.Client(scheduler)`` runs the same task
  function on the cluster's workers, which write the run files themselves.  They need the same
  ironbird version (checked at the start) and the output folder (and any scenario CSV files)
  under the same path (checked at the start: each worker must see the campaign's
  ``campaign.json`` and be able to write there).

A task is one batch (``campaign.batch_size`` runs of one scenario), simulated together by
:func:`ironbird.sim.batch.simulate_batch`; each finished run is written at once, atomically, so a
kill loses at most the batches in flight.  :func:`run_campaign` plans, prepares or resumes the
output folder, runs what is missing and returns the summary.
"""

from __future__ import annotations

import collections
import json
import os
import time
from pathlib import Path
from typing import TextIO

from ironbird.campaign import dataset as D
from ironbird.campaign.plan import Run, plan, run_params
from ironbird.campaign.progress import Progress
from ironbird.campaign.schedule import (
    LABEL_SIGNALS,
    SEVERITY_SOURCE,
    SEVERITY_UNITS,
    frame_inputs,
    labels,
    schedule_text,
)
from ironbird.campaign.spec import FAULT_INPUTS, LEVEL, CampaignSpec, load_spec
from ironbird.errors import InputError, InputErrors

MANIFEST_INTERVAL_S = 2.0


# --- the task (runs on a worker) ---------------------------------------------------------------------
_SCENARIOS: dict = {}


def _scenario(payload: dict, name: str):
    from ironbird.scenarios import Scenario

    key = (payload["digest"], name)
    if key not in _SCENARIOS:
        _SCENARIOS[key] = Scenario.from_dict(payload["scenarios"][name])
    return _SCENARIOS[key]


def _run_meta(payload: dict, run: Run, result, units: dict, scenario) -> dict:
    from ironbird._version import __version__

    fs = run.fault_settings
    return {
        "format": D.RUN_FORMAT,
        "campaign": payload["campaign"],
        "spec_digest": payload["digest"],
        "run_id": run.run_id,
        "index": run.index,
        "repeat": run.repeat,
        "seed": list(run.seed),
        "scenario": run.scenario,
        "scenario_description": scenario.summary,
        "duration_s": run.duration_s,
        "level": LEVEL,
        "record_rate_hz": payload["rate_hz"],
        "anti_alias_order": payload["anti_alias_order"],
        "fault": {
            "type": run.fault,
            "input": FAULT_INPUTS.get(run.fault),
            "onset_s": fs.get("onset_s"),
            "severity": fs.get("severity"),
            "rate_per_s": fs.get("rate_per_s"),
            "switch": fs.get("switch"),
            "schedule": schedule_text(run),
            "label_severity_unit": SEVERITY_UNITS[run.fault],
            "label_severity_source": SEVERITY_SOURCE[run.fault],
        },
        "case": run.case,
        "sampled": run.sampled,
        "params": run.params,
        "inputs": run.inputs,
        "base_params": payload["base_source"],
        "units": units,
        "status_counts": result.status_counts,
        "energy_balance": result.energy_balance,
        "records": int(result.t_s.size),
        "ironbird_version": __version__,
        "run": run.to_dict(),
    }


def _one_line(exc: BaseException, limit: int = 2000) -> str:
    text = " ".join(str(exc).split())
    return text if len(text) <= limit else text[:limit] + " ..."


def _outcome(run: Run, status: str, reason: str | None = None, retryable: bool = False, **extra) -> dict:
    return {
        "run_id": run.run_id,
        "fault": run.fault,
        "scenario": run.scenario,
        "status": status,
        "reason": reason,
        "retryable": retryable,
        "sim_s": 0.0,
        **extra,
    }


_WARM: dict = {}  # this process: {"startup_s", "startup_cpu_s"} until the first task reports it


def _one_thread() -> bool:
    """This worker runs the kernel on one Numba thread (then ``campaign.blocks`` drives it)."""
    import numba

    return numba.get_num_threads() == 1


def warm_up() -> dict:
    """Load what every task needs, once per worker process: the model, the compiled lane kernel
    (from Numba's on-disk cache; one 1-frame run), pyarrow's Parquet writer.  Returns (and keeps
    for the first task's timing) the wall and CPU seconds it took.  A worker forked from the
    fork server that did it already (:func:`preload_server`) has nothing left to load."""
    if "done" in _WARM:
        return {}
    w0, c0 = time.perf_counter(), time.process_time()
    _load(blocks_only=_one_thread())
    _WARM.update(done=True, startup_s=time.perf_counter() - w0, startup_cpu_s=time.process_time() - c0)
    return {"startup_s": _WARM["startup_s"], "startup_cpu_s": _WARM["startup_cpu_s"]}


def _load(blocks_only: bool) -> None:
    import numpy as np
    import pyarrow.parquet  # noqa: F401

    from ironbird.campaign.blocks import warm_up_blocks

    warm_up_blocks()
    if not blocks_only:
        from ironbird.core import layout as L
        from ironbird.params import load_params
        from ironbird.sim.batch import Instance, simulate_batch

        simulate_batch([Instance(load_params(), LEVEL, np.zeros((1, L.N_INPUTS)))], ["i_q_a"], 1000.0)
    n = 2
    t = np.arange(n) * 1e-3
    lab = {"label_fault": np.full(n, "healthy"), "label_fault_active": np.zeros(n, bool), "label_severity": t}
    D.encode_run(t, {"i_q_a": t}, {"i_q_a": "A"}, lab, {"fault": {"label_severity_unit": "1"}}, "warm-up")


def preload_server() -> None:
    """In the local workers' fork server (imported through ``campaign._preload``): load the
    compiled block kernel and the Parquet writer once, without starting Numba's threading layer
    (a process must not fork after using GNU OpenMP), so that every worker forked from it starts
    with them loaded.  The seconds it took are reported once per campaign (``server_startup``)."""
    if "done" in _WARM:
        return
    w0, c0 = time.perf_counter(), time.process_time()
    _load(blocks_only=True)
    _WARM.update(
        done=True,
        server_startup_s=time.perf_counter() - w0,
        server_startup_cpu_s=time.process_time() - c0,
    )


class _Clock:
    """Wall and CPU seconds of a task's phases: maps (parameter sets, frame inputs, coefficient
    vectors and fault maps), kernel, writing (labels, Parquet encoding, files)."""

    def __init__(self):
        self.t = {}
        self.w, self.c = time.perf_counter(), time.process_time()

    def lap(self, phase: str) -> None:
        w, c = time.perf_counter(), time.process_time()
        self.t[f"{phase}_s"] = self.t.get(f"{phase}_s", 0.0) + w - self.w
        self.t[f"{phase}_cpu_s"] = self.t.get(f"{phase}_cpu_s", 0.0) + c - self.c
        self.w, self.c = w, c

    def add(self, timings: dict) -> None:
        for k, v in timings.items():
            self.t[k] = self.t.get(k, 0.0) + v


def run_batch(payload: dict) -> dict:
    """Simulate one batch of runs.  Returns ``{"outcomes": [...], "timing": {...}}``: one outcome
    per run, ``{"run_id", "status": "done" | "failed", "reason", "sim_s", "bytes", "rows",
    "file", ...}``, and the task's wall and CPU seconds by phase.  With ``payload["write"]`` (a
    Dask worker) the worker writes every run file; otherwise (local processes) a finished run's
    outcome carries its Parquet file as ``"data"`` and the campaign process writes it in the
    background.  Failure records are written here.  Pure function of the payload: the same
    payload gives the same files."""
    from ironbird._version import __version__

    if payload.get("ironbird_version", __version__) != __version__:
        raise RuntimeError(
            f"this worker runs ironbird {__version__}, the campaign ironbird "
            f"{payload['ironbird_version']}: install the same version on every worker"
        )
    startup = warm_up() or {
        k: _WARM.pop(k)
        for k in ("startup_s", "startup_cpu_s", "server_startup_s", "server_startup_cpu_s")
        if k in _WARM
    }
    from ironbird.sim.batch import Instance

    if _one_thread():  # this thread alone: the worker's own block driver, same records
        from ironbird.campaign.blocks import simulate_blocks as simulate_batch
    else:
        from ironbird.sim.batch import simulate_batch

    clock = _Clock()
    clock.add(startup)
    out = Path(payload["out"])
    write = bool(payload.get("write", True))
    source = payload["source"]
    outcomes: list[dict] = []
    ready = []  # (run, instance, frames, params)

    def failed(run: Run, reason: str, retryable: bool = False) -> None:
        p = D.write_failure(out, run, reason, retryable)
        outcomes.append(_outcome(run, "failed", reason, retryable, file=str(p.relative_to(out))))

    for rd in payload["runs"]:
        run = Run.from_dict(rd)
        if run.invalid is not None:
            failed(run, run.invalid)
            continue
        try:
            sc = _scenario(payload, run.scenario)
            ps = run_params(payload["base_params"], run, source)
            frames = frame_inputs(run, sc, source)
            inst = Instance(ps, LEVEL, frames, float(sc.initial.get("rod_position_m", 0.0)))
        except (InputError, InputErrors) as e:
            failed(run, "; ".join(str(e).splitlines()))
            continue
        ready.append((run, inst, frames, ps, sc))
    signals = list(payload["signals"])
    wanted = signals + [s for s in dict.fromkeys(LABEL_SIGNALS.values()) if s not in signals]
    args = (wanted, payload["rate_hz"], payload["anti_alias_order"])
    split: dict = {}
    clock.lap("maps")
    try:
        results = simulate_batch([r[1] for r in ready], *args, timings=split) if ready else []
    except Exception:  # isolate the run that breaks the batch
        results = []
        for r in ready:
            try:
                results.append(simulate_batch([r[1]], *args, timings=split)[0])
            except Exception as e:
                results.append(e)
    clock.lap("kernel")
    # simulate_batch's own set-up (coefficient vectors, fault maps) is the maps' share
    for k in ("", "_cpu"):
        moved = split.get(f"prepare{k}_s", 0.0)
        clock.t[f"kernel{k}_s"] -= moved
        clock.t[f"maps{k}_s"] += moved
        # of the kernel phase: the compiled kernel's calls alone (the block driver times them)
        clock.t[f"call{k}_s"] = split.get(f"call{k}_s", 0.0)
    for (run, _inst, frames, ps, sc), res in zip(ready, results):
        if isinstance(res, Exception):
            # a bad value of this run (e.g. an initial position the linkage cannot reach) is the
            # run's failure; anything else (a kernel error, no memory) is retried by --resume
            own = isinstance(res, (InputError, InputErrors, ValueError, ArithmeticError))
            failed(run, f"simulation: {type(res).__name__}: {_one_line(res)}", not own)
            continue
        lab = labels(run, res.t_s, frames, res.signals, ps, categorical=True)
        sig = {s: res.signals[s] for s in signals}
        units = {s: res.units[s] for s in signals}
        meta = _run_meta(payload, run, res, units, sc)
        data = D.encode_run(res.t_s, sig, units, lab, meta, run.run_id)
        path = D.run_path(out, run)
        o = _outcome(
            run, "done", sim_s=run.duration_s, rows=int(res.t_s.size), file=str(path.relative_to(out))
        )
        if write:
            o["bytes"] = D.atomic_write_bytes(path, data)
        else:
            o["data"] = data
        outcomes.append(o)
    clock.lap("writing")
    # this worker process's CPU so far: its phases and what lies between (task transfers)
    return {"outcomes": outcomes, "timing": clock.t, "process": (os.getpid(), time.process_time())}


# --- executors (run in the campaign process) ------------------------------------------------------
def _batches(runs: list[Run], size: int) -> list[list[Run]]:
    """Consecutive runs of one scenario, at most ``size`` per batch (plan order)."""
    out: list[list[Run]] = []
    for r in runs:
        if out and len(out[-1]) < size and out[-1][0].scenario == r.scenario:
            out[-1].append(r)
        else:
            out.append([r])
    return out


def _balanced(batches: list[list[Run]], workers: int, min_size: int = 8) -> list[list[Run]]:
    """The last ``2 x workers`` batches halved (down to ``min_size`` runs), so that the workers
    finish together: a batch is one task, and the campaign ends with its slowest worker.  The
    records do not depend on the batching (each run is one lane of the kernel, bit for bit the
    one-by-one path: ``tests/core/test_soa.py``)."""
    if workers <= 1 or len(batches) <= workers:
        return batches
    tail = 2 * workers
    out = batches[:-tail]
    for b in batches[-tail:]:
        if len(b) >= 2 * min_size:
            h = (len(b) + 1) // 2
            out += [b[:h], b[h:]]
        else:
            out.append(b)
    return out


def _context(mp):
    """Worker processes forked from a fork server that imports the model once (a clean,
    single-threaded process, started once per campaign process and kept for later campaigns):
    a worker only loads the compiled kernels.  ``spawn`` where there is no fork server."""
    if "forkserver" not in mp.get_all_start_methods():
        return mp.get_context("spawn")
    ctx = mp.get_context("forkserver")
    ctx.set_forkserver_preload(
        [
            "ironbird.campaign._preload",  # first: the server and its workers ignore Ctrl-C
            "ironbird.campaign.execute",
            "ironbird.sim.batch",
            "ironbird.sim.lanes",
            "ironbird.params",
            "pyarrow.parquet",
        ]
    )
    return ctx


def start_worker_server() -> None:
    """Start the fork server now (it imports the model while the caller goes on planning)."""
    import multiprocessing as mp

    if _context(mp).get_start_method() == "forkserver":
        from multiprocessing import forkserver

        forkserver.ensure_running()


def _cores() -> int:
    """The CPUs this process may run on (its affinity mask: ``taskset``, a container's cpuset)."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _worker_init(parent_pid: int, threads: int) -> None:
    """Pool worker start: die with the campaign process (Linux), one share of the cores."""
    w0, c0 = time.perf_counter(), time.process_time()
    try:
        import ctypes
        import signal

        ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass
    # the parent is the campaign process (spawn) or its fork server, which exits with it: if
    # either died before prctl took effect, stop now
    try:
        os.kill(parent_pid, 0)
    except OSError:
        os._exit(1)
    if os.getppid() == 1:
        os._exit(1)
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C: the campaign process stops the pool
    try:
        import numba

        numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
    except Exception:
        pass
    warm_up()  # the compiled kernels loaded before the first task: kept for the whole campaign
    # the worker's start-up, its own share (the fork server's loading is reported apart)
    _WARM.update(startup_s=time.perf_counter() - w0, startup_cpu_s=time.process_time() - c0)


def _infrastructure_failure(batch: list[Run], exc: BaseException) -> dict:
    reason = f"worker: {type(exc).__name__}: {_one_line(exc)}".strip()
    return {"outcomes": [_outcome(r, "failed", reason, retryable=True) for r in batch], "timing": {}}


def worker_probe(out: str, digest: str) -> dict:
    """Run on each Dask worker before the campaign: its ironbird version, host, and whether it
    sees the campaign's output folder (``campaign.json`` with this digest) and can write there."""
    import platform
    import socket

    from ironbird._version import __version__

    res = {"ironbird": __version__, "python": platform.python_version(), "host": socket.gethostname()}
    p = Path(out) / D.CAMPAIGN_FILE
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
        if doc.get("digest") != digest:
            res["problem"] = f"{p} belongs to another campaign (not the same folder as the client's)"
        else:
            D.check_writable(Path(out))
    except FileNotFoundError:
        res["problem"] = f"cannot see the output folder {out} (no {D.CAMPAIGN_FILE} there)"
    except (OSError, ValueError) as e:
        res["problem"] = f"cannot read {p}: {e}"
    except D.StorageError as e:
        res["problem"] = str(e)
    return res


class InlineExecutor:
    label = "in this process"
    workers = 1
    writes_in_workers = False

    def check_output(self, out: Path, digest: str) -> None:
        pass

    def run(self, tasks, n_tasks: int):
        for batch, payload in tasks:
            try:
                yield batch, run_batch(payload)
            except (KeyboardInterrupt, SystemExit, D.StorageError):
                raise
            except Exception as e:
                yield batch, _infrastructure_failure(batch, e)

    def close(self):
        pass


class LocalExecutor:
    """A process pool; at most ``3 x workers`` batches submitted at a time (bounded memory for
    campaigns of any size)."""

    writes_in_workers = False

    def __init__(self, workers: int):
        self.workers = workers
        self.label = f"{workers} local worker process{'es' if workers != 1 else ''}"
        self.pool = None
        start_worker_server()

    def check_output(self, out: Path, digest: str) -> None:
        pass  # the workers are this machine's processes of this installation

    def run(self, tasks, n_tasks: int):
        from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait

        n = max(1, min(self.workers, n_tasks))
        threads = max(1, _cores() // n)
        import multiprocessing as mp

        self.pool = ProcessPoolExecutor(
            max_workers=n,
            mp_context=_context(mp),
            initializer=_worker_init,
            initargs=(os.getpid(), threads),
        )
        tasks = iter(tasks)
        pending: dict = {}

        def fill():
            for batch, payload in tasks:
                pending[self.pool.submit(run_batch, payload)] = batch
                if len(pending) >= 3 * n:
                    return

        fill()
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                batch = pending.pop(fut)
                try:
                    yield batch, fut.result()
                except D.StorageError:
                    raise
                except Exception as e:
                    yield batch, _infrastructure_failure(batch, e)
            fill()

    def close(self):
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)
            self.pool = None


def _reachable(address: str, timeout_s: float = 5.0) -> None:
    """Fail fast with a clear message when nothing listens at a tcp:// scheduler address (the
    Dask client would retry until its timeout)."""
    import socket
    from urllib.parse import urlsplit

    parts = urlsplit(address)
    if parts.scheme != "tcp":
        return  # tls://, inproc://, ...: left to dask
    try:
        host, port = parts.hostname, parts.port
    except ValueError:
        host = port = None
    if not host or port is None:
        raise InputError(
            "--scheduler",
            "ADDR",
            "not a scheduler address",
            value=address,
            allowed="tcp://HOST:PORT, e.g. tcp://10.0.0.5:8786",
        )
    try:
        socket.create_connection((host, port), timeout=timeout_s).close()
    except OSError as e:
        raise InputError(
            "--scheduler",
            "ADDR",
            f"cannot connect to the Dask scheduler: {e.strerror or e}",
            value=address,
            allowed="the address of a running scheduler, e.g. tcp://10.0.0.5:8786",
        ) from None


class DaskExecutor:
    def __init__(self, address: str):
        try:
            from dask.distributed import Client
        except ImportError:
            raise InputError(
                "--scheduler",
                "ADDR",
                "needs dask.distributed, which is not installed",
                value=address,
                allowed="pip install 'ironbird[campaign]'",
            ) from None
        _reachable(address)
        try:
            self.client = Client(address, timeout="15s")
        except (OSError, TimeoutError) as e:
            raise InputError(
                "--scheduler",
                "ADDR",
                f"cannot connect to the Dask scheduler: {e}",
                value=address,
                allowed="the address of a running scheduler, e.g. tcp://10.0.0.5:8786",
            ) from None
        self.address = address
        try:
            self.client.wait_for_workers(1, timeout=30)
        except (TimeoutError, OSError):
            self.client.close()
            raise InputError(
                "--scheduler",
                "ADDR",
                "the Dask scheduler has no workers (none joined within 30 s)",
                value=address,
                allowed="a scheduler with workers started, e.g. dask worker tcp://HOST:8786 --nthreads 1",
            ) from None
        n = len(self.client.scheduler_info().get("workers", {}))
        self.workers = n
        self.writes_in_workers = True  # the workers write into the shared output folder
        self.label = f"Dask scheduler {address} ({n} worker{'s' if n != 1 else ''})"
        self.futures = []

    def check_output(self, out: Path, digest: str) -> None:
        """Every worker runs this ironbird version and sees (and can write) the output folder;
        otherwise an InputError listing the workers that do not."""
        from ironbird._version import __version__

        probes = self.client.run(worker_probe, str(out), digest)
        bad = []
        for addr, res in sorted(probes.items()):
            if res["ironbird"] != __version__:
                bad.append(
                    f"worker {addr} ({res['host']}) runs ironbird {res['ironbird']}, this client "
                    f"{__version__}"
                )
            elif res.get("problem"):
                bad.append(f"worker {addr} ({res['host']}): {res['problem']}")
        if bad:
            raise InputError(
                "--scheduler",
                "ADDR",
                f"{len(bad)} of {len(probes)} workers cannot run this campaign: " + "; ".join(bad),
                value=self.address,
                allowed="workers with the client's ironbird version that see the output folder under "
                "the same path (shared storage; docs/campaign.md)",
            )

    def run(self, tasks, n_tasks: int):
        from dask.distributed import as_completed

        threads = sum(w.get("nthreads", 1) for w in self.client.scheduler_info().get("workers", {}).values())
        window = max(8, 3 * threads)
        tasks = enumerate(tasks)
        lookup = {}
        running = as_completed()

        def fill():
            for i, (batch, payload) in tasks:
                key = f"ironbird-campaign-{payload['digest'][:12]}-{batch[0].run_id}-{i}"
                fut = self.client.submit(run_batch, payload, key=key, pure=False)
                lookup[fut.key] = batch
                self.futures.append(fut)
                running.add(fut)
                if len(lookup) >= window:
                    return

        fill()
        for fut in running:
            batch = lookup.pop(fut.key)
            self.futures.remove(fut)
            try:
                yield batch, fut.result()
            except D.StorageError:
                raise
            except Exception as e:
                yield batch, _infrastructure_failure(batch, e)
            fill()

    def close(self):
        for f in self.futures:
            f.cancel()
        self.futures = []
        self.client.close()


def make_executor(workers: int | None, scheduler: str | None):
    if scheduler is not None:
        if workers is not None:
            raise InputError(
                "--workers",
                "N",
                "applies to the local executor; with --scheduler the cluster's workers run the tasks",
                value=workers,
            )
        if not isinstance(scheduler, str) or "://" not in scheduler:
            raise InputError(
                "--scheduler",
                "ADDR",
                "not a scheduler address",
                value=scheduler,
                allowed="PROTOCOL://HOST:PORT, e.g. tcp://10.0.0.5:8786",
            )
        return DaskExecutor(scheduler)
    if workers is None:
        workers = _cores()
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 0:
        raise InputError(
            "--workers",
            "N",
            "must be a whole number >= 0",
            value=workers,
            allowed="0 (run in this process) or a number of worker processes",
        )
    return InlineExecutor() if workers == 0 else LocalExecutor(workers)


# --- the campaign --------------------------------------------------------------------------------------
def _payload(spec: CampaignSpec, batch: list[Run], scenario_dicts: dict, write: bool) -> dict:
    from ironbird._version import __version__

    return {
        "write": write,
        "out": str(spec.output_dir),
        "source": spec.source,
        "digest": spec.digest,
        "campaign": spec.name,
        "scenarios": {batch[0].scenario: scenario_dicts[batch[0].scenario]},
        "base_params": spec.params.values,
        "base_source": spec.params_ref or "reference",
        "signals": list(spec.signals),
        "rate_hz": spec.rate_hz,
        "anti_alias_order": spec.anti_alias_order,
        "ironbird_version": __version__,
        "runs": [r.to_dict() for r in batch],
    }


def run_campaign(
    spec: CampaignSpec | str | os.PathLike[str],
    *,
    output_dir: str | os.PathLike[str] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    progress: bool = True,
    stream: TextIO | None = None,
) -> dict:
    """Run (or resume) a campaign; returns the summary (see ``docs/campaign.md``).

    ``spec``: a :class:`CampaignSpec` or a spec file path; ``output_dir`` overrides
    ``campaign.output_dir``; ``workers`` local processes (None: one per CPU; 0: this process);
    ``scheduler`` a Dask scheduler address instead; ``resume`` continues an interrupted campaign
    in its folder (refused if the spec changed).  Failed runs are recorded, not raised.
    """
    if not isinstance(spec, CampaignSpec):
        spec = load_spec(spec, output_dir)
    elif output_dir is not None:
        raise InputError(
            "run_campaign",
            "output_dir",
            "give the output folder to load_spec (it is part of a loaded spec)",
            value=str(output_dir),
        )
    executor = make_executor(workers, scheduler)  # first: a fork server imports while we plan
    try:
        runs = plan(spec)
    except BaseException:
        executor.close()
        raise
    try:
        return _run(spec, runs, executor, resume, progress, stream)
    finally:
        executor.close()


class _Writer:
    """The campaign process writes the run files that local workers send back (their Parquet
    bytes), on background threads, while the workers go on simulating.  A run counts as done when
    its file is on disk (fsync'd and renamed); :meth:`completed` / :meth:`drain` give the finished
    writes in submission order and raise the first :class:`~ironbird.campaign.dataset.StorageError`."""

    def __init__(self, out: Path, threads: int = 2, limit: int = 256):
        self.out, self.threads, self.limit = out, threads, limit
        self.pool = None
        self.pending: collections.deque = collections.deque()
        self.busy_s = 0.0
        self.busy_cpu_s = 0.0

    def _write(self, path: Path, data: bytes):
        w0, c0 = time.perf_counter(), time.thread_time()
        n = D.atomic_write_bytes(path, data)
        return n, time.perf_counter() - w0, time.thread_time() - c0

    def submit(self, run: Run, o: dict) -> list:
        from concurrent.futures import ThreadPoolExecutor

        if self.pool is None:
            self.pool = ThreadPoolExecutor(self.threads, thread_name_prefix="ironbird-writer")
        data = o.pop("data")
        self.pending.append((run, o, self.pool.submit(self._write, self.out / o["file"], data)))
        return [self._pop() for _ in range(max(0, len(self.pending) - self.limit))]

    def _pop(self):
        run, o, fut = self.pending.popleft()
        o["bytes"], w, c = fut.result()
        self.busy_s += w
        self.busy_cpu_s += c
        return run, o

    def completed(self) -> list:
        done = []
        while self.pending and self.pending[0][2].done():
            done.append(self._pop())
        return done

    def drain(self) -> list:
        return [self._pop() for _ in range(len(self.pending))]

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True)
            self.pool = None


def _time_split(split: dict, writer: _Writer, wall: float, cpu: float, first, executor, session) -> dict:
    """Where the time went (docs/campaign.md): the workers' wall and CPU seconds by phase, the
    campaign process's, and the end-to-end throughput as a share of the kernel's."""
    phases = ("startup", "maps", "kernel", "writing")
    worker_s = {p: split.get(f"{p}_s", 0.0) for p in phases}
    worker_cpu = {p: split.get(f"{p}_cpu_s", 0.0) for p in phases}
    # start-up: the workers' own and the fork server's loading of the kernels (once)
    worker_s["startup"] += split.get("server_startup_s", 0.0)
    worker_cpu["startup"] += split.get("server_startup_cpu_s", 0.0)
    kernel = worker_s["kernel"]
    call, call_cpu = split.get("call_s", 0.0), split.get("call_cpu_s", 0.0)
    # the workers' and this process's CPU (in-process tasks: this process's covers both); of a
    # local worker process, all of its CPU (phases and task transfers) where it is known
    processes = split.get("worker_process_cpu_s", 0.0) + split.get("server_startup_cpu_s", 0.0)
    workers_cpu = max(sum(worker_cpu.values()), processes)
    cpu_all = cpu if isinstance(executor, InlineExecutor) else workers_cpu + cpu
    sim = session["simulated_s"]
    kernel_rate = sim / kernel if kernel > 0 else 0.0
    n = max(1, int(getattr(executor, "workers", 1) or 1))
    rate = sim / wall if wall > 0 else 0.0
    return {
        "wall_s": wall,
        "first_result_s": first,
        "workers": n,
        "worker_s": worker_s,
        "worker_cpu_s": worker_cpu,
        "worker_idle_s": max(0.0, n * wall - sum(worker_s.values())),
        # of the start-up: the local workers' fork server loading the kernels (once)
        "fork_server_s": {
            "startup": split.get("server_startup_s", 0.0),
            "startup_cpu": split.get("server_startup_cpu_s", 0.0),
        },
        "campaign_process_s": {
            "writing": writer.busy_s,
            "writing_cpu": writer.busy_cpu_s,
            "cpu": cpu,
        },
        "kernel_sim_s_per_s": kernel_rate,
        "kernel_share": rate / (n * kernel_rate) if kernel_rate > 0 else 0.0,
        # of the kernel phase, the compiled kernel's own calls (local workers with one thread;
        # 0 where simulate_batch runs the kernel) and their share of all the CPU of the workers
        # and of this process: end-to-end throughput / the compiled kernel's, in CPU terms
        "kernel_call_s": {"wall": call, "cpu": call_cpu},
        # the local worker processes' whole CPU (the phases and what lies between them: task
        # transfers) with the fork server's start-up; all the CPU of the campaign
        "worker_process_cpu_s": processes,
        "cpu_s": cpu_all,
        "kernel_call_cpu_share": call_cpu / cpu_all if cpu_all > 0 else 0.0,
    }


def _run(spec, runs, executor, resume, progress, stream) -> dict:
    out = Path(spec.output_dir)
    resumed = D.prepare_output(spec, resume)
    try:
        executor.check_output(out, spec.digest)
    except BaseException:
        if not resumed:  # no half-made dataset left behind: the same command works once fixed
            (out / D.CAMPAIGN_FILE).unlink(missing_ok=True)
        raise
    removed: list[Path] = []
    sessions: list[dict] = []
    if resumed:
        removed += D.clean_temporaries(out)
        status, gone = D.scan(out, runs, spec.digest)
        removed += gone
        try:
            sessions = json.loads((out / D.MANIFEST_FILE).read_text()).get("sessions", [])
        except (OSError, ValueError):
            sessions = []
    else:
        status = {r.run_id: {"status": "pending"} for r in runs}
    pending = [r for r in runs if status[r.run_id]["status"] == "pending"]
    done0 = sum(1 for s in status.values() if s["status"] == "done")
    failed0 = sum(1 for s in status.values() if s["status"] == "failed")
    session = {
        "started_unix": round(time.time(), 3),
        "executor": executor.label,
        "resumed": resumed,
        "skipped": done0 + failed0,
        "executed": 0,
        "done": 0,
        "failed": 0,
        "simulated_s": 0.0,
        "wall_s": 0.0,
        "removed": [str(p.relative_to(out)) for p in removed],
    }
    sessions = sessions + [session]
    D.write_manifest(spec, runs, status, sessions)
    scenario_dicts = {s.name: s.scenario.to_dict() for s in spec.scenarios}
    batches = _balanced(_batches(pending, spec.batch_size), int(getattr(executor, "workers", 1) or 1))
    write = executor.writes_in_workers
    tasks = ((b, _payload(spec, b, scenario_dicts, write)) for b in batches)
    bar = Progress(
        spec.name,
        len(runs),
        done0,
        failed0,
        sum(r.duration_s for r in pending),
        stream=stream,
        enabled=progress,
    )
    t0 = time.perf_counter()
    cpu0 = time.process_time()
    last_manifest = t0
    failures: list[dict] = []
    interrupted = False
    split: dict = {}
    processes: dict = {}  # worker pid -> its CPU seconds at its last task's end
    first_result = None
    writer = _Writer(out)

    def finish(run: Run, o: dict) -> None:
        if o["status"] == "done":
            status[run.run_id] = {"status": "done", "file": o["file"], "bytes": o["bytes"], "rows": o["rows"]}
            session["done"] += 1
            session["simulated_s"] += o["sim_s"]
            bar.update(1, 0, o["sim_s"], 0.0)
        else:
            if o["retryable"] and "file" not in o:  # the worker could not record it
                p = D.write_failure(out, run, o["reason"], True)
                o["file"] = str(p.relative_to(out))
            status[run.run_id] = {"status": "failed", "file": o["file"], "reason": o["reason"]}
            failures.append(
                {
                    "run_id": run.run_id,
                    "fault": run.fault,
                    "scenario": run.scenario,
                    "reason": o["reason"],
                    "retryable": o["retryable"],
                }
            )
            session["failed"] += 1
            bar.update(0, 1, 0.0, run.duration_s)
        session["executed"] += 1

    try:
        for batch, res in executor.run(tasks, len(batches)):
            if first_result is None:
                first_result = time.perf_counter() - t0
            for k, v in res["timing"].items():
                # the fork server loaded once for all workers: each reports it, counted once
                split[k] = max(split.get(k, 0.0), v) if k.startswith("server_") else split.get(k, 0.0) + v
            pid, proc_cpu = res.get("process", (None, 0.0))
            if pid is not None and isinstance(executor, LocalExecutor):  # (a Dask worker: its own)
                processes[pid] = max(processes.get(pid, 0.0), proc_cpu)
            by_id = {r.run_id: r for r in batch}
            for o in res["outcomes"]:
                run = by_id[o["run_id"]]
                if "data" in o:  # written here, in the background
                    for r2, o2 in writer.submit(run, o):
                        finish(r2, o2)
                else:
                    finish(run, o)
            for r2, o2 in writer.completed():
                finish(r2, o2)
            now = time.perf_counter()
            if now - last_manifest >= MANIFEST_INTERVAL_S:
                session["wall_s"] = now - t0
                D.write_manifest(spec, runs, status, sessions)
                last_manifest = now
        for r2, o2 in writer.drain():
            finish(r2, o2)
    except D.StorageError as e:
        # the folder cannot be written (full, read-only): stop, keep what is on disk, say so
        executor.close()
        writer.close()
        status, _ = D.scan(out, runs, spec.digest, clean=False)
        session["wall_s"] = time.perf_counter() - t0
        bar.close()
        try:
            D.write_manifest(spec, runs, status, sessions)
        except D.StorageError:
            pass  # the manifest may lag behind; the files are the truth
        done = sum(1 for st in status.values() if st["status"] != "pending")
        raise D.StorageError(
            e.folder,
            f"{e.problem}; the campaign stopped: the dataset keeps the {done} runs finished "
            f"({len(runs) - done} left to do) and is resumable",
            e.errno,
            e.path,
        ) from None
    except KeyboardInterrupt:
        interrupted = True
        # the batches in flight finish and write their files; the files are the truth
        executor.close()
        try:
            for r2, o2 in writer.drain():
                finish(r2, o2)
        except D.StorageError:
            pass
        writer.close()
        before = dict(status)
        status, _ = D.scan(out, runs, spec.digest)
        late = [r for r in runs if status[r.run_id]["status"] != before[r.run_id]["status"]]
        for r in late:
            ok = status[r.run_id]["status"] == "done"
            session["executed"] += 1
            session["done" if ok else "failed"] += 1
            session["simulated_s"] += r.duration_s if ok else 0.0
    finally:
        writer.close()
    if not interrupted and all(st["status"] != "pending" for st in status.values()):
        # every task has finished: a temporary file now is a lost worker's (killed mid-write)
        gone = D.clean_temporaries(out)
        session["removed"] += [str(p.relative_to(out)) for p in gone]
    wall = time.perf_counter() - t0
    session["wall_s"] = wall
    split["worker_process_cpu_s"] = sum(processes.values())
    time_split = _time_split(split, writer, wall, time.process_time() - cpu0, first_result, executor, session)
    bar.close()
    manifest = D.write_manifest(spec, runs, status, sessions)
    seen = {x["run_id"] for x in failures}
    by_id = {r.run_id: r for r in runs}
    for rid, st in status.items():  # failures of earlier sessions, for the summary
        if st["status"] == "failed" and rid not in seen:
            run = by_id[rid]
            failures.append(
                {
                    "run_id": rid,
                    "fault": run.fault,
                    "scenario": run.scenario,
                    "reason": st.get("reason"),
                    "retryable": False,
                }
            )
    failures.sort(key=lambda x: x["run_id"])
    return {
        "campaign": spec.name,
        "output": str(out),
        "planned": len(runs),
        "done": manifest["done"],
        "failed": manifest["failed"],
        "pending": manifest["pending"],
        "executed": session["executed"],
        "skipped": session["skipped"],
        "simulated_s": session["simulated_s"],
        "wall_s": wall,
        "sim_seconds_per_wall_second": session["simulated_s"] / wall if wall > 0 else 0.0,
        "bytes": manifest["bytes"],
        "files": manifest["done"],
        "executor": executor.label,
        "resumed": resumed,
        "removed": session["removed"],
        "interrupted": interrupted,
        "time_split": time_split,
        "by_fault": manifest["by_fault"],
        "failures": failures,
        "manifest": str(out / D.MANIFEST_FILE),
    }
