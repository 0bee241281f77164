"""Command line of the real-time executive and the benchmark: ``ironbird rt`` and ``ironbird bench``.

``register(subparsers)`` adds both subcommands to the ``ironbird`` parser (each sets
``func``); ``ironbird.cli.main`` runs them and reports input errors.
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import sys

log = logging.getLogger("ironbird.rt")


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number: {text!r}")
    return v


def _count(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1: {text!r}")
    return v


# ---- ironbird rt --------------------------------------------------------------------------------------
def cmd_rt(args) -> int:
    from ironbird.results import json_text
    from ironbird.rt.executive import Executive, OverrunPolicy
    from ironbird.rt.rig import load_rig

    rig_name = args.rig or ("single" if args.pacing == "step" else "half_wing")
    rig = load_rig(rig_name)
    kernel = args.kernel or ("rows" if args.pacing == "step" else "lanes")
    runtime = rig.build(kernel=kernel)
    policy = OverrunPolicy(args.policy, args.stop_after)
    status = None if (args.quiet or getattr(args, "log_quiet", 0)) else sys.stderr
    console = pub = None
    stepped = runtime
    if args.console is not None:  # the operator console: telemetry ring + mailbox (rt.telemetry)
        from ironbird.console.launch import ConsoleSession

        console = ConsoleSession(args.console, args.console_token, args.console_record_dir)
        pub = console.publisher(runtime)
        stepped = pub.wrap(runtime)
    ex = Executive(
        stepped,
        pacing=args.pacing,
        policy=policy,
        realtime=not args.no_realtime,
        priority=args.priority,
        cpu=args.cpu,
        lock_memory=not args.no_mlock,
        spin_us=args.spin_us,
        status=status,
        start_hook=None if pub is None else (lambda rep: pub.attach(rep, ex.period_num, ex.period_den)),
    )
    try:
        rep = ex.run(args.duration)
    finally:
        if console is not None:
            console.close()
            pub.close()
    if args.json:
        print(json_text(rep.to_json_dict()))
    else:
        print(rep.format())
    return 0


# ---- ironbird dc-reversal -----------------------------------------------------------------------------
def cmd_dc_reversal(args) -> int:
    from ironbird.results import json_text
    from ironbird.rt.dcbus import format_reversal, plot_reversal, reversal, reversal_json

    quiet = args.quiet or getattr(args, "log_quiet", 0)
    r = reversal(args.rig, args.hold, args.end, kernel=args.kernel, progress=None if quiet else sys.stderr)
    if args.plot:
        plot_reversal(r, args.plot)
        log.info("wrote %s", args.plot)
    print(json_text(reversal_json(r)) if args.json else format_reversal(r))
    return 0


# ---- ironbird bench -----------------------------------------------------------------------------------
def cmd_bench(args) -> int:
    from ironbird.bench.step import format_bench, plot_bench, run_bench, to_json
    from ironbird.params import load_params
    from ironbird.results import json_text

    params = load_params(args.params, args.set or ())
    rep = run_bench(
        levels=args.levels,
        runs=args.runs,
        params=params,
        progress=None if getattr(args, "log_quiet", 0) else sys.stderr,
        ablations=not args.quick,
        capacity_check=not args.quick,
        subprocesses=not (args.quick or args.no_subprocess),
        cold=not args.no_cold,
        realtime=not args.no_realtime,
    )
    if args.plot:
        plot_bench(rep, args.plot)
    if args.json:
        print(json_text(json.loads(json.dumps(to_json(rep)))))
        return 0
    print(format_bench(rep))
    if args.plot:
        log.info("wrote %s", args.plot)
    return 0


def register(subparsers) -> None:
    """Add ``rt`` and ``bench`` to an ``argparse`` subparsers object."""
    s = subparsers.add_parser(
        "rt",
        help="run a rig in real time (frames synchronised to the clock)",
        description="Run a rig of actuator models synchronised to wall-clock "
        "time on a built-in scripted manoeuvre; live status on stderr, "
        "statistics on stdout.",
    )
    s.add_argument(
        "--rig",
        metavar="F",
        help="shipped rig name (half_wing, single) or rig .toml "
        "file (default: half_wing; single with --pacing step)",
    )
    s.add_argument(
        "--duration", metavar="S", type=_positive, default=10.0, help="seconds of real time (default 10)"
    )
    s.add_argument(
        "--pacing",
        choices=("frame", "step"),
        default="frame",
        help="frame: 24 steps per 2 ms frame (default); step: every 83.3 us step on "
        "its own deadline (one model)",
    )
    s.add_argument(
        "--kernel",
        choices=("lanes", "rows"),
        default=None,
        help="lanes: the EMAs of one level through the lane kernel (core.soa; default with frame "
        "pacing); rows: one actuator after the other (same bits; default with step pacing, where "
        "one EMA would pay the lane packing every step)",
    )
    s.add_argument(
        "--policy",
        choices=("skip", "catchup"),
        default="skip",
        help="after an overrun: skip late frames and resynchronise to the grid "
        "(default) or catch up the missed frames",
    )
    s.add_argument(
        "--stop-after",
        metavar="N",
        type=_count,
        default=None,
        help="stop after N overruns (default: never, count them)",
    )
    s.add_argument(
        "--spin-us",
        metavar="US",
        type=float,
        default=None,
        help="spin this long before each release after the absolute sleep (default 200 frame / 50 step)",
    )
    s.add_argument("--priority", type=int, default=50, help="SCHED_FIFO priority (default 50)")
    s.add_argument(
        "--cpu", type=int, default=None, help="CPU to pin to (default: the last allowed CPU; -1: do not pin)"
    )
    s.add_argument(
        "--no-realtime", action="store_true", help="do not request SCHED_FIFO, affinity or mlockall"
    )
    s.add_argument("--no-mlock", action="store_true", help="do not lock memory")
    s.add_argument("--quiet", action="store_true", help="no live status line")
    s.add_argument("--json", action="store_true", help="print the statistics as JSON")
    from ironbird.console.launch import add_console_options

    add_console_options(s, "the loop")
    s.set_defaults(func=cmd_rt)

    s = subparsers.add_parser(
        "dc-reversal",
        help="every EMA of a rig with a DC network reverses at once: bus sag, peak and regenerated power",
        description="Run a rig with a [dc_network] offline at 12 kHz: every EMA holds "
        "rod_position_m + command_amplitude_m, then at --hold all reverse to rod_position_m - "
        "command_amplitude_m at once; reports the peak power, the bus sag and rise, the regenerated "
        "energy and the rig energy balance.",
    )
    s.add_argument(
        "--rig", default="half_wing_dc", metavar="F", help="rig name or file (default half_wing_dc)"
    )
    s.add_argument(
        "--hold", type=_positive, default=0.6, metavar="S", help="time of the reversal (default 0.6 s)"
    )
    s.add_argument("--end", type=_positive, default=1.2, metavar="S", help="end of the run (default 1.2 s)")
    s.add_argument("--kernel", choices=("lanes", "rows"), default="lanes", help="EMA kernel (same bits)")
    s.add_argument("--plot", metavar="F.png", help="plot bus voltage, source current, chopper and EMA power")
    s.add_argument("--quiet", action="store_true", help="no progress lines")
    s.add_argument("--json", action="store_true", help="print the figures as JSON")
    s.set_defaults(func=cmd_dc_reversal)

    s = subparsers.add_parser(
        "bench", help="TET per fidelity level (Table 5, Figure 16), ablations, capacity, start-up"
    )
    s.add_argument(
        "--levels", nargs="+", metavar="L", help="levels to time (default: every level of ironbird levels)"
    )
    s.add_argument(
        "--runs",
        type=_count,
        default=100,
        help="runs of the 3 s tet_sequence per level (default 100, as the paper)",
    )
    s.add_argument("--params", metavar="FILE", help="parameter set (default: reference)")
    s.add_argument(
        "--set", action="append", metavar="GROUP.KEY=VALUE", help="override one parameter (repeatable)"
    )
    s.add_argument(
        "--quick", action="store_true", help="levels only: no ablations, capacity or subprocess measurements"
    )
    s.add_argument(
        "--no-subprocess", action="store_true", help="skip the interpreted run and the start-up measurements"
    )
    s.add_argument(
        "--no-cold", action="store_true", help="skip the cold-compile measurement (fresh NUMBA_CACHE_DIR)"
    )
    s.add_argument(
        "--no-realtime", action="store_true", help="do not pin / request SCHED_FIFO while measuring"
    )
    s.add_argument("--plot", metavar="F.png", help="draw the Figure 16 analog")
    s.add_argument("--json", action="store_true", help="print the report as JSON")
    s.set_defaults(func=cmd_bench)
