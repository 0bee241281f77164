"""``ironbird console --attach NAME``: the operator console of a running loop (its own process).

``register(subparsers)`` adds the subcommand (the ``--console`` options of ``serve``, ``rt`` and
``demo`` are ``console.launch.add_console_options``).
"""

from __future__ import annotations

import os
import signal
import sys

from ironbird.errors import InputError


def cmd_console(args) -> int:
    from ironbird.console.app import open_listener, serve_console, url_of
    from ironbird.console.launch import parse_console_address, resolve_token
    from ironbird.console.state import ConsoleState
    from ironbird.rt.telemetry import Segment

    host, port = parse_console_address(args.bind, "--bind")
    token = resolve_token(host, args.token, "--token")
    try:
        seg = Segment.attach(args.attach)
    except FileNotFoundError:
        raise InputError(
            "--attach",
            "segment",
            "no running loop publishes telemetry under this name",
            value=args.attach,
            allowed="the name `ironbird serve/rt --console` prints (ls /dev/shm/ironbird-*)",
        ) from None
    except ValueError as exc:
        raise InputError("--attach", "segment", str(exc), value=args.attach) from None
    try:
        sock = open_listener(host, port)
    except OSError as exc:
        raise InputError(
            "--bind", "address", f"cannot listen: {exc.strerror or exc}", value=args.bind
        ) from None
    try:
        os.nice(10)  # the console yields the CPU to the real-time loop
    except OSError:
        pass
    state = ConsoleState(seg, args.record_dir)
    print(
        f"console: {url_of(sock, token)}  (rig {state.meta['rig']}, telemetry {seg.name}"
        + (", token required" if token else "")
        + ")",
        file=sys.stderr,
        flush=True,
    )
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    try:
        serve_console(state, sock, token, watch_pid=args.watch_pid)
    except KeyboardInterrupt:
        pass
    finally:
        if state.recorder is not None:
            print(f"console: recording stopped: {state.stop_recording()['path']}", file=sys.stderr)
        seg.close()
    return 0


def register(subparsers) -> None:
    from ironbird.console.launch import DEFAULT_PORT, TOKEN_ENV

    s = subparsers.add_parser(
        "console",
        help="the operator console (web page) of a running `serve` or `rt --console`",
        description="Attach a web console to a loop that publishes telemetry (ironbird serve/rt/demo "
        "--console print the name): live tiles, plots, loop health, fault injection, recorder.",
    )
    s.add_argument(
        "--attach",
        required=True,
        metavar="NAME",
        help="the loop's telemetry segment (printed by serve/rt --console; /dev/shm/NAME)",
    )
    s.add_argument(
        "--bind",
        default=f"127.0.0.1:{DEFAULT_PORT + 1}",
        metavar="[HOST:]PORT",
        help=f"where the page is served (default 127.0.0.1:{DEFAULT_PORT + 1}; 0: any free port)",
    )
    s.add_argument(
        "--token",
        default=None,
        metavar="TOKEN",
        help=f"token every request must carry ('auto': a random one, printed; default ${TOKEN_ENV}); "
        "required for a non-loopback --bind",
    )
    s.add_argument("--record-dir", default="ironbird_console", metavar="DIR", help="recorder output folder")
    s.add_argument("--watch-pid", type=int, default=None, metavar="PID", help="exit when process PID is gone")
    s.set_defaults(func=cmd_console)
