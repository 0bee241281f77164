"""``ironbird campaign SPEC``: run (or resume) a data campaign and print its summary.

Wiring: ``ironbird.cli._extensions()`` returns this module's :func:`register`.  Errors are
``InputError`` (printed by ``ironbird.cli.main`` as ``ironbird: error: ...``, exit code 2).
Exit code 0 when every planned run is recorded (done or failed with its reason), 1 when runs are
left to do (a lost worker; ``--resume`` retries them), 3 when the output folder cannot be written
(read-only, full disk: the message names the folder; the dataset stays resumable), 130 when
interrupted (Ctrl-C) with runs left to do; a Ctrl-C that arrives after every run finished (during
the pool's shutdown) changes nothing: the dataset is complete and the summary says so.
"""

from __future__ import annotations

import errno
import logging
from pathlib import Path

from ironbird.results import json_text

log = logging.getLogger("ironbird.campaign")


def _size(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.3g} {unit}"
        n /= 1000.0
    return f"{n} B"


def _plan_line(spec, runs) -> str:
    from ironbird.campaign.plan import count_by_fault

    counts = count_by_fault(runs)
    return (
        f"campaign {spec.name}: {len(runs)} runs planned ({len(spec.scenarios)} scenario"
        f"{'s' if len(spec.scenarios) != 1 else ''} x {len(spec.fault_types)} classes, "
        f"{spec.runs_per_case} run{'s' if spec.runs_per_case != 1 else ''} per case; "
        + ", ".join(f"{k} {v}" for k, v in counts.items())
        + f"), level full, {len(spec.signals)} signals at {spec.rate_hz:g} Hz"
    )


def cmd_campaign(args) -> int:
    from ironbird.campaign.execute import run_campaign, start_worker_server
    from ironbird.campaign.plan import plan
    from ironbird.campaign.spec import load_spec

    if not args.dry_run and args.scheduler is None and args.workers != 0:
        start_worker_server()  # the workers' fork server imports the model while the spec loads
    spec = load_spec(args.spec, args.out)
    if args.dry_run:
        runs = plan(spec)
        if args.json:
            print(
                json_text(
                    {
                        "planned": len(runs),
                        "output": str(spec.output_dir),
                        "digest": spec.digest,
                        "runs": [r.to_dict() for r in runs],
                    }
                )
            )
            return 0
        print(_plan_line(spec, runs))
        for r in runs:
            fs = ", ".join(
                f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in r.fault_settings.items()
            )
            extra = ", ".join(
                f"{k}={v:.6g}" if isinstance(v, float) else f"{k}={v}" for k, v in r.params.items()
            )
            print(
                f"  {r.run_id} {r.scenario:16s} {r.fault:8s} {fs}"
                + (f" | {extra}" if extra else "")
                + (f" | INVALID: {r.invalid}" if r.invalid else "")
            )
        print(f"  output: {spec.output_dir}")
        return 0
    quiet = args.quiet or getattr(args, "log_quiet", 0)
    if not args.json and not quiet:
        log.info("%s", _plan_line(spec, plan(spec)))
    again = f"ironbird campaign {args.spec}" + (f" --out {args.out}" if args.out else "")
    # a Ctrl-C that escapes run_campaign (e.g. during the pool's shutdown): ironbird.cli.main prints
    args.interrupted_note = (
        f"the dataset in {spec.output_dir} keeps every run finished (its manifest says which); "
        f"continue with  {again} --resume"
    )
    from ironbird.campaign.dataset import StorageError

    try:
        s = run_campaign(
            spec, workers=args.workers, scheduler=args.scheduler, resume=args.resume, progress=not quiet
        )
    except StorageError as e:
        fix = {
            errno.ENOSPC: "free space on its file system",
            errno.EDQUOT: "raise the quota or free space",
            errno.EROFS: "make it writable (or choose another --out)",
            errno.EACCES: "make it writable (or choose another --out)",
            errno.EPERM: "make it writable (or choose another --out)",
        }.get(e.errno, "fix the folder")
        new = not (Path(e.folder) / "campaign.json").exists()
        log.error(
            "%s; %s, then %s",
            e,
            fix,
            f"run  {again}" if new else f"continue with  {again} --resume",
        )
        return 3
    # interrupted only if something is left to do: a Ctrl-C after the last run changes nothing
    s["interrupted"] = bool(s["interrupted"] and s["pending"])
    code = (
        130 if s["interrupted"] else (1 if s["pending"] or any(f["retryable"] for f in s["failures"]) else 0)
    )
    if args.json:
        keys = (
            "planned",
            "done",
            "failed",
            "pending",
            "sim_seconds_per_wall_second",
            "bytes",
            "executed",
            "skipped",
            "simulated_s",
            "wall_s",
            "output",
            "manifest",
            "executor",
            "resumed",
            "interrupted",
            "time_split",
            "by_fault",
            "failures",
        )
        print(json_text({k: s[k] for k in keys}))
        return code
    print(
        f"campaign {s['campaign']}: {s['planned']} planned, {s['done']} done, {s['failed']} "
        f"failed"
        + (f", {s['pending']} pending" if s["pending"] else "")
        + (f" ({s['skipped']} already in the dataset)" if s["resumed"] else "")
    )
    print(
        f"  this session: {s['executed']} runs, {s['simulated_s']:g} s simulated in "
        f"{s['wall_s']:.2f} s wall: {s['sim_seconds_per_wall_second']:.2f} sim-s per wall-s "
        f"({s['executor']})"
    )
    ts = s["time_split"]
    w = ts["worker_s"]
    print(
        f"  time: worker seconds: start-up {w['startup']:.2f}, maps {w['maps']:.2f}, kernel "
        f"{w['kernel']:.2f}, writing {w['writing']:.2f}, idle {ts['worker_idle_s']:.2f}; campaign process "
        f"writing {ts['campaign_process_s']['writing']:.2f}; kernel {ts['kernel_sim_s_per_s']:.1f} "
        f"sim-s/s per worker, end to end {100 * ts['kernel_share']:.0f} % of it"
    )
    print(
        "  by class: "
        + ", ".join(
            f"{k} {v['done']}/{v['planned']}" + (f" ({v['failed']} failed)" if v["failed"] else "")
            for k, v in s["by_fault"].items()
        )
    )
    print(
        f"  dataset {s['output']}: {s['files']} run files, {_size(s['bytes'])} "
        f"({s['bytes']} bytes); manifest {s['manifest']}"
    )
    if s["removed"]:
        print(
            f"  resume removed {len(s['removed'])} leftover file(s): "
            + ", ".join(s["removed"][:5])
            + (" ..." if len(s["removed"]) > 5 else "")
        )
    if s["failures"]:
        print("  failed runs:")
        for f in s["failures"][:20]:
            reason = f["reason"] if len(f["reason"]) <= 240 else f["reason"][:240] + " ..."
            print(
                f"    {f['run_id']} {f['fault']} {f['scenario']}: {reason}"
                + (" [retried by --resume]" if f["retryable"] else "")
            )
        if len(s["failures"]) > 20:
            print(f"    ... {len(s['failures']) - 20} more in {s['output']}/failed/")
    if s["interrupted"]:
        log.warning(
            "campaign interrupted: %d runs left to do; the dataset keeps the %d finished; "
            "continue with  %s --resume",
            s["pending"],
            s["done"] + s["failed"],
            again,
        )
    return code


def _workers(text: str) -> int:
    import argparse

    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0, got {text!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0, got {text!r}")
    return n


def register(subparsers) -> None:
    """Add ``campaign`` to the ``ironbird`` subcommands."""
    s = subparsers.add_parser(
        "campaign",
        help="run a data campaign: many labelled fault runs into a Parquet dataset",
        description="Expand a campaign spec (TOML, docs/campaign.md) into its runs -- scenarios x "
        "fault classes x grids, with seeded parameter dispersions -- simulate them in "
        "batches on local worker processes or a Dask cluster and write a Parquet "
        "dataset partitioned by fault type, with per-run labels and a manifest.",
    )
    s.add_argument("spec", metavar="SPEC", help="campaign spec file (.toml)")
    s.add_argument(
        "--scheduler",
        metavar="ADDR",
        help="run on an existing Dask distributed cluster, e.g. tcp://10.0.0.5:8786 "
        "(needs ironbird[campaign]; workers must see the output folder)",
    )
    s.add_argument(
        "--workers",
        type=_workers,
        metavar="N",
        help="local worker processes (default: one per CPU; 0 = in this process)",
    )
    s.add_argument(
        "--resume",
        action="store_true",
        help="continue an interrupted campaign in its output folder (same spec)",
    )
    s.add_argument("--out", metavar="DIR", help="output folder (overrides campaign.output_dir)")
    s.add_argument("--dry-run", action="store_true", help="print the planned runs, run nothing")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.add_argument(
        "--json",
        action="store_true",
        help='print {"planned", "done", "failed", "sim_seconds_per_wall_second", "bytes", ...} as JSON',
    )
    s.set_defaults(func=cmd_campaign)
