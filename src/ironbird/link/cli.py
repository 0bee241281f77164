"""Command line of the link: ``ironbird icd``, ``ironbird serve``, ``ironbird peer``, ``ironbird demo``.

``register(subparsers)`` adds the four subcommands to the ``ironbird`` parser (each sets
``func``); ``ironbird.cli.main`` runs them and reports input errors.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys

from ironbird.errors import InputError


def _positive(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"must be a positive number: {text!r}")
    return v


def _interruptible(fn):
    """Ctrl-C or SIGTERM outside the real-time loops (set-up, waiting for the server): passed on
    to ``ironbird.cli.main``, which stops with one line (exit 130 / 143) and no traceback."""
    return fn


def _load_rig_icd(args):
    from ironbird.link.icd import generate_icd, load_icd
    from ironbird.rt.rig import load_rig

    rig = load_rig(args.rig)
    icd = load_icd(args.icd, rig) if args.icd else generate_icd(rig)
    return rig, icd


# ---- ironbird icd ---------------------------------------------------------------------------------------
def cmd_icd(args) -> int:
    from ironbird.link.icd import LinkSettings, describe_catalog, generate_icd, load_icd, with_link, write_icd

    if args.list:
        print(describe_catalog())
        return 0
    from ironbird.rt.rig import load_rig

    rig = load_rig(args.rig)
    if args.check:
        icd = load_icd(args.check, rig)
        icd = with_link(icd, format=args.format, vectorize=args.vectorize)
        print(f"OK: {args.check}: {icd.summary()}, checked against rig {rig.name} ({rig.source})")
        if args.villas_config:
            _villas_config(args, icd)
        return 0
    icd = generate_icd(rig, args.pattern, LinkSettings())
    icd = with_link(
        icd, timeout_s=args.timeout, safe_state=args.safe_state, format=args.format, vectorize=args.vectorize
    )
    if args.villas_config:
        _villas_config(args, icd)
        if not args.out:
            return 0
    if not args.out:
        from ironbird.link.icd import format_icd

        sys.stdout.write(format_icd(icd))
        return 0
    write_icd(icd, args.out)
    print(f"wrote {args.out}: rig {rig.name}, {icd.summary()}, names like {icd.inputs[0].name!r}")
    return 0


def _villas_config(args, icd) -> None:
    from ironbird.link.server import parse_address
    from ironbird.link.villas import write_villas_config

    text = write_villas_config(
        icd,
        args.villas_config,
        server=parse_address(args.server, "--server"),
        gateway=parse_address(args.gateway, "--gateway"),
        simulator=parse_address(args.simulator, "--simulator"),
        simulator_in=parse_address(args.simulator_in, "--simulator-in"),
        simulator_format=args.simulator_format,
    )
    if args.villas_config == "-":
        sys.stdout.write(text)
    else:
        print(
            f"wrote {args.villas_config}: VILLASnode gateway, {icd.link.format}, "
            f"{len(icd.outputs)} + {len(icd.inputs)} signals (run: villas-node {args.villas_config})",
            file=sys.stderr,
        )


# ---- ironbird serve ------------------------------------------------------------------------------------
@_interruptible
def cmd_serve(args) -> int:
    from ironbird.link.icd import with_link
    from ironbird.link.server import parse_address, serve
    from ironbird.rt.executive import OverrunPolicy

    rig, icd = _load_rig_icd(args)
    icd = with_link(
        icd, timeout_s=args.timeout, safe_state=args.safe_state, format=args.format, vectorize=args.vectorize
    )
    bind = parse_address(args.bind, "--bind")
    peer = parse_address(args.peer, "--peer")
    status = None if (args.quiet or args.json or getattr(args, "log_quiet", 0)) else sys.stderr
    # SIGTERM and SIGINT (even when started with SIGINT ignored, e.g. in the background) stop the
    # loop cleanly: the executive catches KeyboardInterrupt and the statistics are printed
    console = None
    if args.console is not None:  # the operator console (ironbird.console), checked before the loop
        from ironbird.console.launch import ConsoleSession

        console = ConsoleSession(args.console, args.console_token, args.console_record_dir)
    prev = signal.signal(signal.SIGTERM, _raise_interrupt)
    prev_int = signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        rep = serve(
            rig,
            icd,
            bind,
            peer,
            duration_s=args.duration,
            status=status,
            realtime=not args.no_realtime,
            policy=OverrunPolicy(args.policy),
            cpu=args.cpu,
            priority=args.priority,
            spin_us=args.spin_us,
            lock_memory=not args.no_mlock,
            on_ready=None if args.json else _announce,
            telemetry=None if console is None else console.publisher,
        )
    finally:
        if console is not None:
            console.close()
        signal.signal(signal.SIGTERM, prev)
        signal.signal(signal.SIGINT, prev_int)
    if args.json:
        from ironbird.results import json_text

        print(json_text(rep.to_json_dict()))
    else:
        print(rep.format())
    return 0


def _announce(server) -> None:
    from ironbird.link.server import format_address

    print(
        f"serving rig {server.runtime.name}: {server.icd.summary()}; bound "
        f"{format_address(server.bind)}, peer {format_address(server.peer)}; Ctrl-C to stop",
        file=sys.stderr,
        flush=True,
    )


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


# ---- ironbird peer ------------------------------------------------------------------------------------
@_interruptible
def cmd_peer(args) -> int:
    from ironbird.link.manoeuvres import describe, get_manoeuvre, parse_fault
    from ironbird.link.peer import FlightPlayer, Peer, fly
    from ironbird.link.server import parse_address

    if args.list:
        print(describe())
        return 0
    man = get_manoeuvre(args.manoeuvre)
    faults = [parse_fault(f) for f in args.fault or ()]
    rig, icd = _load_rig_icd(args)
    if args.record:
        from pathlib import Path

        from ironbird.io import SUFFIXES

        if Path(args.record).suffix.lower() not in SUFFIXES:
            raise InputError(
                "--record", "file", "unknown file type", value=args.record, allowed=", ".join(SUFFIXES)
            )
    peer = Peer(
        icd,
        server=parse_address(args.server, "--server"),
        bind=parse_address(args.bind, "--bind"),
        vectorize=args.vectorize,
    )
    player = FlightPlayer(man, rig, icd, faults)
    try:
        res = fly(
            peer,
            player,
            args.duration or man.duration_s,
            record=bool(args.record),
            align=not args.no_align,
            lead_us=args.lead_us,
            status=None if (args.quiet or args.json or getattr(args, "log_quiet", 0)) else sys.stderr,
            realtime=not args.no_realtime,
            first_timeout_s=args.wait,
        )
    finally:
        peer.close()
    if args.record:
        from ironbird.io import write_results

        write_results(res.results, args.record)
    if args.json:
        from ironbird.results import json_text

        print(json_text(res.to_json_dict()))
    else:
        print(res.format())
        if args.record:
            print(f"  wrote {args.record} ({len(res.results.names)} signals x {len(res.results)} frames)")
    return 0


# ---- ironbird demo --------------------------------------------------------------------------------------
@_interruptible
def cmd_demo(args) -> int:
    from ironbird.console.launch import demo_console
    from ironbird.link.demo import run_demo

    out = run_demo(
        duration_s=args.duration,
        report_dir=None if args.no_report else args.report,
        status=None if (args.quiet or getattr(args, "log_quiet", 0)) else sys.stderr,
        manoeuvre=args.manoeuvre,
        realtime=not args.no_realtime,
        fmt=args.format,
        vectorize=args.vectorize,
        console=None
        if args.console is None
        else demo_console(args.console, args.console_token, args.console_record_dir),
    )
    if args.json:
        from ironbird.results import json_text

        print(json_text(out["summary"]))
    else:
        print(out["text"])
    return 0


# ---- parser ------------------------------------------------------------------------------------------------
def register(subparsers) -> None:
    """Add ``icd``, ``serve``, ``peer`` and ``demo`` to an ``argparse`` subparsers object."""
    from ironbird.console.launch import add_console_options
    from ironbird.link.formats import FORMATS, MAX_SAMPLES
    from ironbird.link.icd import DEFAULT_PATTERN, SAFE_STATES

    def wire(s, icd=True):
        what = "the ICD's, " if icd else ""
        s.add_argument("--format", choices=FORMATS, help=f"wire format (default: {what}villas.binary)")
        s.add_argument(
            "--vectorize",
            type=int,
            metavar="N",
            help=f"output samples per datagram, 1..{MAX_SAMPLES} (VILLASnode out.vectorize; "
            f"default: {what}1)",
        )

    def rig_icd(s, icd_required=False):
        s.add_argument(
            "--rig",
            metavar="F",
            default="half_wing",
            help="shipped rig name (half_wing, single) or rig .toml file (default half_wing)",
        )
        s.add_argument(
            "--icd",
            metavar="F",
            required=icd_required,
            help="interface control document .toml (default: generated from the rig)",
        )

    s = subparsers.add_parser(
        "icd",
        help="write (or check) the interface control document of a rig",
        description="Generate the ICD of a rig: every signal of the link, "
        "per direction, with its name, unit, type and index in the datagram.",
    )
    s.add_argument(
        "--rig",
        metavar="F",
        default="half_wing",
        help="shipped rig name or rig .toml file (default half_wing)",
    )
    s.add_argument(
        "--pattern",
        default=DEFAULT_PATTERN,
        help="signal names from {actuator} {ACTUATOR} {signal} {SIGNAL} "
        f"(default {DEFAULT_PATTERN!r}; e.g. 'EMA_{{ACTUATOR}}_{{SIGNAL}}')",
    )
    s.add_argument("--timeout", metavar="S", type=_positive, help="peer timeout written into [link]")
    s.add_argument("--safe-state", choices=SAFE_STATES, help="safe state written into [link]")
    wire(s, icd=False)
    s.add_argument("--out", metavar="F.toml", help="write here (default: print)")
    s.add_argument("--check", metavar="F.toml", help="check an existing ICD against the rig instead")
    s.add_argument("--list", action="store_true", help="list every signal an ICD may carry")
    s.add_argument(
        "--villas-config",
        metavar="F.conf",
        help="write a VILLASnode gateway configuration for this ICD (libconfig; F.json: JSON; -: print)",
    )
    s.add_argument(
        "--server",
        default="127.0.0.1:12000",
        metavar="HOST:PORT",
        help="villas config: `ironbird serve --bind`",
    )
    s.add_argument(
        "--gateway",
        default="127.0.0.1:12001",
        metavar="HOST:PORT",
        help="villas config: the gateway's address toward ironbird, `ironbird serve --peer`",
    )
    s.add_argument(
        "--simulator",
        default="127.0.0.1:12010",
        metavar="HOST:PORT",
        help="villas config: the other simulator's address (default 127.0.0.1:12010)",
    )
    s.add_argument(
        "--simulator-in",
        default="0.0.0.0:12011",
        metavar="HOST:PORT",
        help="villas config: where the gateway listens for the simulator (default 0.0.0.0:12011)",
    )
    s.add_argument("--simulator-format", choices=FORMATS, help="villas config: the simulator's format")
    s.set_defaults(func=cmd_icd)

    s = subparsers.add_parser(
        "serve",
        help="run a rig in real time behind a UDP link (villas.binary)",
        description="Run a rig on the real-time executive; every frame take "
        "the newest valid input datagram from the peer, step every model, send "
        "the output datagram.  Statistics on exit (Ctrl-C).",
    )
    rig_icd(s)
    s.add_argument(
        "--bind",
        default="127.0.0.1:12000",
        metavar="HOST:PORT",
        help="local address (default 127.0.0.1:12000, loopback)",
    )
    s.add_argument(
        "--peer",
        default="127.0.0.1:12001",
        metavar="HOST:PORT",
        help="the one peer: accepted source and output destination (default 127.0.0.1:12001)",
    )
    s.add_argument(
        "--timeout",
        metavar="S",
        type=_positive,
        help="peer silence before the safe state (default: the ICD's, 0.1 s)",
    )
    s.add_argument(
        "--safe-state",
        choices=SAFE_STATES,
        help="hold_brake: hold the last command, brakes engaged (default); hold: hold "
        "under position control; neutral: back to the rig positions, no load",
    )
    s.add_argument(
        "--duration", metavar="S", type=_positive, help="stop after S seconds (default: run until Ctrl-C)"
    )
    s.add_argument(
        "--policy",
        choices=("skip", "catchup"),
        default="skip",
        help="after an overrun: skip the late frames (default) or catch up",
    )
    s.add_argument(
        "--spin-us",
        metavar="US",
        type=float,
        default=None,
        help="spin before each release (default: the executive's)",
    )
    s.add_argument("--priority", type=int, default=50, help="SCHED_FIFO priority (default 50)")
    s.add_argument("--cpu", type=int, default=None, help="CPU to pin to (default: the last; -1: none)")
    s.add_argument("--no-realtime", action="store_true", help="no SCHED_FIFO, affinity or mlockall")
    s.add_argument("--no-mlock", action="store_true", help="do not lock memory")
    s.add_argument("--quiet", action="store_true", help="no live status line")
    wire(s)
    s.add_argument("--json", action="store_true", help="print the statistics as JSON")
    add_console_options(s, "the server")
    s.set_defaults(func=cmd_serve)

    s = subparsers.add_parser(
        "peer",
        help="fly a scripted manoeuvre against `ironbird serve`",
        description="The virtual flight peer: commands for every surface, "
        "aerodynamic hinge moments, fault injections; records what comes back.",
    )
    s.add_argument("--manoeuvre", default="demo", help="scripted flight (default demo; --list)")
    rig_icd(s)
    s.add_argument(
        "--server",
        default="127.0.0.1:12000",
        metavar="HOST:PORT",
        help="the server's address (default 127.0.0.1:12000)",
    )
    s.add_argument(
        "--bind",
        default="127.0.0.1:12001",
        metavar="HOST:PORT",
        help="local address, the server's --peer (default 127.0.0.1:12001)",
    )
    s.add_argument("--duration", metavar="S", type=_positive, help="default: the manoeuvre's")
    s.add_argument(
        "--fault",
        action="append",
        metavar="T:ACTUATOR.SIGNAL=V",
        help="inject a fault at T s (repeatable), e.g. 8:flap_inboard_fwd.efficiency_loss=0.3",
    )
    s.add_argument(
        "--record",
        metavar="F.parquet",
        help="record inputs sent and outputs received (.parquet, .csv or .mat)",
    )
    s.add_argument(
        "--no-align", action="store_true", help="do not phase-lock the sends to the server's frames"
    )
    s.add_argument(
        "--lead-us",
        type=float,
        default=500.0,
        help="phase lock: send this long before the server's next frame (default 500)",
    )
    s.add_argument(
        "--wait",
        type=_positive,
        default=60.0,
        metavar="S",
        help="wait this long for the server's first frame (default 60)",
    )
    s.add_argument("--no-realtime", action="store_true", help="do not request SCHED_FIFO")
    s.add_argument("--list", action="store_true", help="list the manoeuvres")
    s.add_argument("--quiet", action="store_true", help="no live status line")
    s.add_argument(
        "--vectorize",
        type=int,
        default=1,
        metavar="N",
        help=f"input samples per datagram, 1..{MAX_SAMPLES} (the server applies the newest; default 1)",
    )
    s.add_argument("--json", action="store_true", help="print the statistics as JSON")
    s.set_defaults(func=cmd_peer)

    s = subparsers.add_parser(
        "demo",
        help="serve the half wing and fly the demo manoeuvre on loopback",
        description="Start `ironbird serve` with the half_wing rig in a "
        "subprocess, fly the virtual peer in real time, write a report.",
    )
    s.add_argument(
        "--duration", metavar="S", type=_positive, default=20.0, help="seconds of flight (default 20)"
    )
    s.add_argument("--manoeuvre", default="demo", help="scripted flight (default demo)")
    s.add_argument(
        "--report",
        metavar="DIR",
        default="ironbird_demo",
        help="write report.md, PNG plots and the flight record into DIR (default ./ironbird_demo)",
    )
    s.add_argument("--no-report", action="store_true", help="write no report")
    s.add_argument("--no-realtime", action="store_true", help="no SCHED_FIFO for server and peer")
    s.add_argument("--quiet", action="store_true", help="no live status line")
    wire(s, icd=False)
    s.add_argument("--json", action="store_true", help="print the summary as JSON")
    add_console_options(s, "the demo's server")
    s.set_defaults(func=cmd_demo)
