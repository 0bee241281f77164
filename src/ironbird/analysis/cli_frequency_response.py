"""``ironbird frequency-response``: Bode of the position loop, dynamic stiffness, the three-way
check (real-time, hifi, linear model), on the command line (``analysis.frequency_response``)."""

from __future__ import annotations

import logging
import math

log = logging.getLogger("ironbird.analysis")


def _floats(text: str | None, option: str, unit: str | None = None) -> list[float]:
    from ironbird.analysis.frequency_response import parse_quantity
    from ironbird.errors import InputError

    if text is None:
        return []
    out = []
    for item in (s.strip() for s in text.split(",")):
        if not item:
            continue
        if unit is None:
            try:
                out.append(float(item))
            except ValueError:
                raise InputError(option, item, "not a number", value=item, unit="Hz") from None
        else:
            out.append(parse_quantity(item, option, unit))
    return out


def _range(text: str) -> tuple[float, float]:
    from ironbird.errors import InputError

    parts = text.split(":")
    try:
        lo, hi = (float(s) for s in parts)
    except ValueError:
        raise InputError(
            "--range", text, "expected LO:HI in Hz, e.g. 0.1:100", value=text, unit="Hz"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
        raise InputError(
            "--range", text, "expected 0 < LO < HI", value=text, unit="Hz", allowed="0 < LO < HI"
        )
    return lo, hi


def cmd_frequency_response(args) -> int:
    from ironbird.analysis import frequency_response as fr
    from ironbird.errors import InputError
    from ironbird.fmu.exporter import parse_faults
    from ironbird.io import check_output
    from ironbird.params import load_params
    from ironbird.results import json_text
    from ironbird.sim.levels import get_level

    if args.out:
        check_output(args.out, "--out", (".parquet", ".csv"))
    params = load_params(args.params, args.set or ())
    level = get_level(args.level)
    faults = parse_faults(args.fault or (), level)
    tests = fr.TESTS if args.test == "all" else (args.test,)
    conditions = tuple(c.strip() for c in args.conditions.split(",") if c.strip())
    for c in conditions:
        if c not in fr.CONDITIONS:
            from ironbird.errors import close_match

            raise InputError(
                "--conditions",
                c,
                "unknown condition",
                value=c,
                allowed=", ".join(fr.CONDITIONS),
                suggestion=close_match(c, fr.CONDITIONS),
            )
    lo, hi = _range(args.range)
    grid = fr.frequency_grid(lo, hi, args.points_per_decade) if not args.frequencies else None
    explicit = _floats(args.frequencies, "--frequencies")
    x0 = args.rod_position
    lo_stop, hi_stop = params["endstops.rod_min_m"], params["endstops.rod_max_m"]
    if not lo_stop < x0 < hi_stop:
        raise InputError(
            "--rod-position",
            str(x0),
            "outside the rod endstops",
            value=x0,
            unit="m",
            allowed=f"({lo_stop:g}, {hi_stop:g})",
        )
    cmd_f = stiff_f = ()
    if "command" in tests:
        cmd_f = tuple(fr.check_frequencies(explicit or fr.command_grid(grid, params), "command", params))
    if "stiffness" in tests:
        stiff_f = tuple(fr.check_frequencies(explicit or grid, "stiffness", params))
    amps = fr.check_amplitudes(
        _floats(args.amplitudes, "--amplitudes", "m") or fr.DEFAULT_AMPLITUDES_M, "command", params, x0
    )
    moments = fr.check_amplitudes(
        _floats(args.moments, "--moments", "N*m") or fr.DEFAULT_MOMENTS_NM, "stiffness", params, x0
    )
    hifi_f = tuple(fr.check_frequencies(_floats(args.hifi, "--hifi"), "command", params)) if args.hifi else ()
    sat_f = (
        ()
        if args.saturation == "none"
        else tuple(fr.check_frequencies(_floats(args.saturation, "--saturation"), "command", params))
    )
    for name, v in (("--settle", args.settle), ("--measure", args.measure)):
        if not (math.isfinite(v) and 0.0 <= v <= 600.0):
            raise InputError(name, str(v), "out of range", value=v, unit="s", allowed="[0, 600]")
    setup = fr.Setup(
        params,
        args.level,
        x0,
        args.preload,
        faults,
        fr.Dwell(settle_s=args.settle, measure_s=args.measure),
        keep_record=bool(args.out),
    )
    plan = fr.Plan(tests, cmd_f, stiff_f, tuple(amps), tuple(moments), conditions, hifi_f, sat_f)
    args.interrupted_note = "stopped during the sweep; nothing was written"
    rep = fr.frequency_response(setup, plan)
    written = []
    if args.plots:
        written += [str(p) for p in fr.write_plots(rep, args.plots)]
    if args.out:
        from ironbird.io import write_results

        write_results(fr.raw_results(rep), args.out)
        written.append(args.out)
    for p in written:
        log.info("wrote %s", p)
    if args.json:
        print(json_text(fr.to_json(rep) | {"outputs": written}))
    else:
        print(fr.format_text(rep))
    return 0


def register(subparsers) -> None:
    """Add ``frequency-response`` to the ``ironbird`` subcommands."""
    from ironbird.analysis.frequency_response import CONDITIONS, DEFAULT_AMPLITUDES_M, DEFAULT_MOMENTS_NM
    from ironbird.core.catalog import FAULTS

    s = subparsers.add_parser(
        "frequency-response",
        help="Bode of the position loop, dynamic stiffness, linear model with Nyquist margins",
        description="Stepped sines on the real-time model (any level, with faults): rod position "
        "and surface angle over the rod position command (-3 dB bandwidth, -90 deg frequency, phase "
        "lag at 1/2/5 Hz, amplitude of rate or current saturation) and the dynamic stiffness against "
        "a hinge moment (position loop closed, brake engaged, drive unpowered), against a linear "
        "model built from the parameters (python-control: Nyquist, gain and phase margins) and, at "
        "--hifi frequencies, the high-fidelity model.",
    )
    s.add_argument(
        "--test",
        choices=("command", "stiffness", "all"),
        default="all",
        help="command: command to position; stiffness: dynamic stiffness; all (default)",
    )
    s.add_argument("--params", metavar="FILE", help="parameter set (default: reference)")
    s.add_argument(
        "--set",
        action="append",
        metavar="GROUP.KEY=VALUE",
        help="override one parameter (repeatable), e.g. kinematics.rod_end_backlash_m=1e-4",
    )
    s.add_argument(
        "--level",
        default="full",
        help="fidelity level of the real-time model (default full; "
        "V15-V22 hold their fault on, see `ironbird levels`)",
    )
    s.add_argument(
        "--fault",
        action="append",
        metavar="NAME=SEVERITY",
        help="a fault input held during every dwell (repeatable), as export-fmu: an input name or "
        f"a code ({', '.join(f.code for f in FAULTS)}); MTBCKL=1, REBCKL=1 select the backlash "
        "wear, whose size is kinematics.rod_end_backlash_m (--set)",
    )
    s.add_argument(
        "--range",
        default="0.1:100",
        metavar="LO:HI",
        help="frequency range [Hz] of the log grid (default 0.1:100; 1, 2 and 5 Hz always in it; the "
        "command test's grid stops below the FCC setpoint's Nyquist frequency, at 0.9 x 100 Hz)",
    )
    s.add_argument(
        "--points-per-decade", type=int, default=4, metavar="N", help="grid points per decade (default 4)"
    )
    s.add_argument("--frequencies", metavar="F,F,...", help="explicit frequencies [Hz] instead of the grid")
    s.add_argument(
        "--amplitudes",
        metavar="A,A,...",
        help="command amplitudes, in m or with a unit (mm, um); default "
        + ",".join(f"{a * 1e3:g}mm" for a in DEFAULT_AMPLITUDES_M),
    )
    s.add_argument(
        "--moments",
        metavar="M,M,...",
        help="hinge-moment amplitudes, in N*m or with a unit (kN*m); default "
        + ",".join(f"{m:g}" for m in DEFAULT_MOMENTS_NM),
    )
    s.add_argument(
        "--conditions",
        default=",".join(CONDITIONS),
        help="stiffness conditions: closed (position loop), brake (engaged), unpowered (0 A); default all",
    )
    s.add_argument(
        "--rod-position", type=float, default=0.0, metavar="M", help="operating point: rod position [m]"
    )
    s.add_argument(
        "--preload",
        type=float,
        default=0.0,
        metavar="NM",
        help="constant hinge moment [N*m] under every dwell (closes a backlash)",
    )
    s.add_argument(
        "--hifi",
        metavar="F,F,...",
        help="also run the high-fidelity model at these frequencies [Hz] (smallest amplitude and "
        "moment, position loop closed; slow: ~20 s per simulated second)",
    )
    s.add_argument(
        "--saturation",
        default="1,2,5",
        metavar="F,F,...|none",
        help="frequencies [Hz] at which to find the command amplitude where the rate or the "
        "current saturates (bisection; default 1,2,5)",
    )
    s.add_argument(
        "--settle",
        type=float,
        default=0.25,
        metavar="S",
        help="settling time per dwell [s] (at least one period; default 0.25)",
    )
    s.add_argument(
        "--measure",
        type=float,
        default=0.5,
        metavar="S",
        help="measured window per dwell [s] (at least two whole periods; default 0.5)",
    )
    s.add_argument("--plots", metavar="DIR", help="write DIR/bode.png, DIR/stiffness.png, DIR/nyquist.png")
    s.add_argument(
        "--out",
        metavar="FILE",
        help="the raw dwells (real-time model, 1 kHz) as .parquet or .csv, the report in its metadata",
    )
    s.add_argument("--json", action="store_true", help="print the report as JSON")
    s.set_defaults(func=cmd_frequency_response)
