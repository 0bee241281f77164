"""``ironbird validate``, ``ironbird calibrate`` and ``ironbird import-measured`` subcommands.

Wire into ``ironbird.cli.build_parser`` with::

    from ironbird.analysis.cli_validation import register
    register(sub)          # sub = p.add_subparsers(...)

Handlers catch nothing: ``cli.main`` reports InputError / InputErrors and stops cleanly on Ctrl-C.
Progress goes to stderr (none with ``ironbird -q``); ``--json`` names the ironbird version.
"""

from __future__ import annotations

import json
import sys

from ironbird.results import json_text


def _progress(args):
    """Where progress lines go: standard error, or nowhere with ``ironbird -q``."""
    return None if getattr(args, "log_quiet", 0) else sys.stderr


def cmd_validate(args) -> int:
    from ironbird.analysis.validate import dumps_json, format_text, run_validation

    if args.faults:
        from ironbird.analysis import fault_validation as fv

        codes = [c.strip() for c in args.fault.split(",") if c.strip()] if args.fault else None
        rep = fv.run_fault_validation(args.params, codes, report_dir=args.report, progress=sys.stderr)
        print(fv.dumps_json(rep) if args.json else fv.format_text(rep))
        return 0

    scenario = args.scenario
    if args.measured is not None and scenario == "all":
        scenario = "full_stroke"
    rep = run_validation(
        scenario, params=args.params, report_dir=args.report, measured=args.measured, progress=_progress(args)
    )
    print(json_text(json.loads(dumps_json(rep)), finite=False) if args.json else format_text(rep))
    return 0


def _names(text):
    return [s.strip() for s in (text or "").split(",") if s.strip()]


def _windows(items):
    """{scenario: (t0, t1)} of ``--window SCENARIO=T0:T1`` options."""
    from ironbird.errors import InputError

    out = {}
    for item in items or ():
        name, _, span = item.partition("=")
        try:
            t0, t1 = (float(v) for v in span.split(":"))
        except ValueError:
            raise InputError(
                "--window", item, "not SCENARIO=T0:T1", allowed="e.g. current_loop=0:0.005"
            ) from None
        if not (t1 > t0 >= 0.0):
            raise InputError("--window", item, "needs 0 <= T0 < T1", unit="s")
        out[name.strip()] = (t0, t1)
    return out


def cmd_calibrate(args) -> int:
    from ironbird.analysis.calibration import calibrate, format_calibration, load_data

    heldout = load_data(args.validate) if args.validate else ()
    rep = calibrate(
        args.data,
        stages=_names(args.stages),
        params=args.params,
        out=args.out,
        scenario=args.scenario,
        parameters=_names(args.parameters),
        offsets=_names(args.offsets),
        delays=_names(args.delays),
        n_boot=args.bootstrap,
        fit_unidentifiable=args.fit_unidentifiable,
        report_dir=args.report,
        validate=heldout,
        progress=_progress(args),
    )
    if args.json:
        keep = {k: v for k, v in rep.items() if k not in ("params", "start", "validation")}
        keep["validation"] = [
            {k: v for k, v in x.items() if k in ("name", "signals")} for x in rep.get("validation", [])
        ]
        print(json_text(keep, finite=False))
    else:
        print(format_calibration(rep))
    return 0


def cmd_import_measured(args) -> int:
    from ironbird.io import write_results
    from ironbird.io.measured import import_measured

    rec = import_measured(args.file, args.map, rate_hz=args.rate, progress=sys.stderr)
    try:
        path = write_results(rec, args.out)
    except ValueError as exc:
        from ironbird.errors import InputError

        raise InputError(args.out, "--out", str(exc)) from None
    rates = ", ".join(f"{k} {v:g} Hz" for k, v in rec.metadata["source_rate_hz"].items())
    print(
        f"{args.file}: {len(rec.names)} signals ({rates}) -> {rec.time_s.size} samples at "
        f"{rec.metadata['rate_hz']:g} Hz, t = [{rec.time_s[0]:.6g}, {rec.time_s[-1]:.6g}] s"
    )
    for n in rec.names:
        c = rec.metadata["channels"][n]
        filled = rec.metadata["filled_samples"][n]
        print(
            f"  {n:28s} <- {c['channel']!r} [{c['unit']}] x {c['scale']:g} + {c['offset']:g}"
            + (f", delay {c['delay_s']:g} s" if c["delay_s"] else "")
            + (f", {filled} missing samples interpolated" if filled else "")
            + f"   range [{float(rec[n].min()):.6g}, {float(rec[n].max()):.6g}] {rec.units[n]}"
        )
    print(f"wrote {path}")
    return 0


def register(subparsers) -> None:
    """Add the ``validate`` and ``calibrate`` subcommands to an argparse subparsers object."""
    s = subparsers.add_parser("validate", help="real-time model vs high-fidelity model (paper 6.2)")
    s.add_argument(
        "--scenario",
        default="all",
        help="current_loop|speed_loop|position_loop|flight_profile|full_stroke|loaded_chirp|all "
        "(default all; with --measured: full_stroke)",
    )
    s.add_argument("--params", metavar="FILE", help="parameter set (default: reference)")
    s.add_argument("--report", metavar="DIR", help="write DIR/validation.md with overlay plots")
    s.add_argument("--json", action="store_true", help="print the metrics as JSON")
    s.add_argument(
        "--measured",
        metavar="FILE",
        help="compare a measured record (CSV with 'name [unit]' headers or ironbird "
        "Parquet) with the real-time model instead of the high-fidelity model",
    )
    s.add_argument(
        "--faults",
        action="store_true",
        help="instead of the scenarios: every failure mode at two severities and all at once (V22) "
        "on both models; signal NRMSE and signature errors (with --report: DIR/fault_validation.md)",
    )
    s.add_argument(
        "--fault",
        metavar="CODES",
        help="with --faults: only these comma-separated codes (EMDMD,EMSE,EMTTS,MBDO,MTEL,MTBCKL,REBCKL,V22)",
    )
    s.set_defaults(func=cmd_validate)

    s = subparsers.add_parser(
        "calibrate",
        help="three-stage calibration (paper 6.2): electrical, mechanical+friction, structural+loading",
    )
    s.add_argument(
        "data",
        help="reference records: ironbird Parquet/CSV of hifi runs or imported measured data "
        "(import-measured); a file, a comma-separated list or a directory; each record's "
        "scenario (metadata scenario_name or its file name) says which stage uses it",
    )
    s.add_argument(
        "--stages",
        default="electrical,mechanical,structural",
        help="comma-separated subset of electrical,mechanical,structural (run in this order; "
        "current,speed,position are accepted too)",
    )
    s.add_argument("--params", metavar="FILE", help="starting parameter set (default: reference)")
    s.add_argument(
        "--parameters",
        metavar="LIST",
        help="fit only these parameters (comma-separated schema keys of the chosen stages; "
        "default: each stage's set)",
    )
    s.add_argument("--offsets", metavar="SIGNALS", help="fit a sensor offset of these signals (nuisance)")
    s.add_argument(
        "--delays", metavar="SIGNALS", help="fit a time offset of these channels (nuisance, +-5 ms)"
    )
    s.add_argument(
        "--bootstrap", type=int, default=400, metavar="N", help="block-bootstrap resamples for the intervals"
    )
    s.add_argument(
        "--noise-replicates",
        type=int,
        default=100,
        metavar="N",
        help="sensor-noise bootstrap replicates (model runs) for the intervals; 0: block bootstrap only",
    )
    s.add_argument(
        "--passes",
        type=int,
        default=1,
        metavar="N",
        help="run the stage sequence N times, each from the last result (the stages are coupled)",
    )
    s.add_argument(
        "--window",
        action="append",
        metavar="SCENARIO=T0:T1",
        help="fit only this time span [s] of the scenario's record (repeatable)",
    )
    s.add_argument(
        "--refine-quantised",
        action="store_true",
        help="a second pass on the model with its ADC quantisation (default: the smooth model only)",
    )
    s.add_argument(
        "--fit-unidentifiable",
        action="store_true",
        help="fit parameters the identifiability check finds not identifiable (default: keep them)",
    )
    s.add_argument("--report", metavar="DIR", help="write DIR/calibration.md and .html with overlays")
    s.add_argument(
        "--validate",
        metavar="RECORDS",
        help="held-out records (scenarios not used in the fit): the calibrated model against them "
        "with the validation goals, in the output and the report",
    )
    s.add_argument(
        "--scenario",
        default=None,
        help="scenario of a single-file DATA (default: the record's metadata, else its file name)",
    )
    s.add_argument("--out", metavar="F.toml", required=True, help="write the calibrated set here")
    s.add_argument(
        "--json",
        action="store_true",
        help="print the calibration report (stages, fitted values, errors) as JSON",
    )
    s.set_defaults(func=cmd_calibrate)

    s = subparsers.add_parser(
        "import-measured",
        help="a test-bench log (CSV, Parquet, .mat, TDMS, MDF4) as an ironbird record",
        description="Read a measured-data file under a channel map (TOML: which channel is which "
        "ironbird signal, its unit, offset/scale and the time base), convert to SI, resample to "
        "the model's time base with anti-aliasing and write an ironbird record.",
    )
    s.add_argument("file", help="the measured-data file (.csv/.txt, .parquet, .mat, .tdms, .mf4)")
    s.add_argument("--map", metavar="MAP.toml", required=True, help="the channel map")
    s.add_argument("--out", metavar="F.parquet", required=True, help="the record (.parquet, .csv or .mat)")
    s.add_argument(
        "--rate",
        type=float,
        default=None,
        metavar="HZ",
        help="new sample rate (default: the map's [resample] rate_hz, else 12 kHz)",
    )
    s.set_defaults(func=cmd_import_measured)
