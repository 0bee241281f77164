"""``ironbird validate`` and ``ironbird calibrate`` subcommands.

Wire into ``ironbird.cli.build_parser`` with::

    from ironbird.analysis.cli_validation import register
    register(sub)          # sub = p.add_subparsers(...)

Handlers catch nothing: ``cli.main`` reports InputError / InputErrors.  Progress goes to stderr.
"""

from __future__ import annotations

import json
import sys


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
        scenario, params=args.params, report_dir=args.report, measured=args.measured, progress=sys.stderr
    )
    print(dumps_json(rep) if args.json else format_text(rep))
    return 0


def cmd_calibrate(args) -> int:
    from ironbird.analysis.calibrate import calibrate, format_calibration

    stages = [s.strip() for s in args.stages.split(",") if s.strip()]
    rep = calibrate(
        args.data,
        stages=stages,
        params=args.params,
        out=args.out,
        scenario=args.scenario,
        progress=sys.stderr,
    )
    if args.json:
        from ironbird.results import jsonable

        print(json.dumps(jsonable({k: v for k, v in rep.items() if k != "params"}, finite=False)))
    else:
        print(format_calibration(rep))
    return 0


def register(subparsers) -> None:
    """Add the ``validate`` and ``calibrate`` subcommands to an argparse subparsers object."""
    s = subparsers.add_parser("validate", help="real-time model vs high-fidelity model (paper 6.2)")
    s.add_argument(
        "--scenario",
        default="all",
        help="current_loop|speed_loop|position_loop|flight_profile|full_stroke|all "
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

    s = subparsers.add_parser("calibrate", help="three-stage least-squares tuning (paper 6.2)")
    s.add_argument(
        "data",
        help="reference record: ironbird Parquet/CSV of a hifi run or measured "
        "data (one file per stage: current,speed,position; or a directory "
        "holding <stage>.parquet/.csv)",
    )
    s.add_argument(
        "--stages",
        default="current,speed,position",
        help="comma-separated subset of current,speed,position (in this order)",
    )
    s.add_argument("--params", metavar="FILE", help="starting parameter set (default: reference)")
    s.add_argument(
        "--scenario",
        default=None,
        help="scenario of a single-file DATA (default: the record's metadata, else "
        "the stage's standard test)",
    )
    s.add_argument("--out", metavar="F.toml", required=True, help="write the calibrated set here")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_calibrate)
