"""The ``ironbird`` command line: thin -- parse, call the library, print."""

from __future__ import annotations

import argparse
import json
import sys
import time

from ironbird.errors import InputError, InputErrors


def _load_params(args):
    from ironbird.params import load_params

    return load_params(getattr(args, "params", None), getattr(args, "set", None) or ())


def cmd_simulate(args) -> int:
    params = _load_params(args)
    t0 = time.perf_counter()
    if args.model == "hifi":
        from ironbird.hifi.model import simulate_hifi
        from ironbird.scenarios import load_scenario

        if args.level != "full":
            raise InputError(
                "--level",
                "level",
                "applies to the real-time model only (the high-fidelity model has one level)",
                value=args.level,
                allowed="full (the default) with --model hifi",
            )
        scenario = load_scenario(args.scenario)
        # a progress line every 5 % on stderr for runs that take a while (the hifi runs at
        # about 1/20 of real time on the built-in scenarios)
        res = simulate_hifi(scenario, params, progress=sys.stderr if scenario.duration_s >= 0.5 else None)
    else:
        from ironbird.sim.simulate import simulate

        res = simulate(args.scenario, params, level=args.level)
    wall = time.perf_counter() - t0
    md = res.metadata
    written = []
    if args.out:
        from ironbird.io import write_results

        write_results(res, args.out)
        written.append(args.out)
    if args.plot:
        from ironbird.plots import plot_results

        plot_results(res, args.plot, title=f"{md['scenario_name']} ({md['level']}/{md['version']})")
        written.append(args.plot)
    if args.json:
        print(
            json.dumps(
                {
                    "scenario": md["scenario_name"],
                    "level": md["level"],
                    "steps": md["steps"],
                    "states": md["states"],
                    "energy_balance_relative_error": md["energy_balance_relative_error"],
                    "status_counts": md["status_counts"],
                    "wall_s": wall,
                }
            )
        )
        return 0
    e = md["energy_j"]
    sim_s = md["steps"] / md["step_rate_hz"]
    print(
        f"{md['scenario_name']}: {sim_s:g} s simulated, level {md['level']} ({md['version']}, "
        f"{md['states']} states), {md['steps']} steps in {md['wall_s']:.3f} s "
        f"({sim_s / max(md['wall_s'], 1e-9):.3g}x real time)"
    )
    for name in md["key_signals"]:
        if name in res:
            v = res[name]
            print(f"  {name:28s} final {v[-1]: .6g} {res.unit(name):6s} range [{v.min():.6g}, {v.max():.6g}]")
    losses = sum(v for k, v in e.items() if k not in ("e_dc", "e_load", "stored_start", "stored_end"))
    print(
        f"  energy: DC {e['e_dc']:.4g} J = losses {losses:.4g} J + stored change "
        f"{e['stored_end'] - e['stored_start']:.4g} J + load work {e['e_load']:.4g} J "
        f"(closing error {md['energy_balance_relative_error']:.2e})"
    )
    counts = ", ".join(f"{k} {v}" for k, v in md["status_counts"].items() if v and k != "steps")
    print(f"  status: {counts or 'nothing to report'}")
    for path in written:
        print(f"  wrote {path}")
    return 0


def cmd_params(args) -> int:
    from ironbird.params import check_file, format_params

    if args.action == "check":
        if not args.file:
            raise InputError("ironbird params check", "FILE", "a parameter file is required")
        print(check_file(args.file))
        return 0
    args.params = args.file
    print(format_params(_load_params(args)))
    return 0


def cmd_scenarios(args) -> int:
    from ironbird.scenarios import describe_builtins

    rows = describe_builtins()
    if args.json:
        print(json.dumps([{"name": n, "duration_s": d, "description": t} for n, d, t in rows]))
        return 0
    for name, duration, text in rows:
        print(f"{name:15s} {duration:7.3f} s  {text}")
    return 0


def cmd_levels(args) -> int:
    from ironbird.sim.levels import LEVELS

    for lev in LEVELS.values():
        print(f"{lev.name:9s} {lev.version:4s} {len(lev.states):2d} states  {lev.description}")
        print(f"{'':15s}states: {', '.join(lev.states)}")
    return 0


def cmd_dynamics(args) -> int:
    from ironbird.analysis.dynamics import dynamics_report

    rep = dynamics_report(_load_params(args), level=args.level)
    if args.json:
        print(
            json.dumps(
                {
                    "tau_position_s": rep["tau_position_s"],
                    "tau_position_phases_s": rep["tau_position_phases_s"],
                    "rows": [
                        {k: r[k] for k in ("effect", "seconds", "ratio", "paper_ratio")} for r in rep["rows"]
                    ],
                }
            )
        )
        return 0
    ph = rep["tau_position_phases_s"]
    print(
        f"position closed-loop time constant (simulated 0.5 mm step, 63 %): "
        f"{rep['tau_position_s'] * 1e3:.3f} ms stepped on a setpoint sample (the loop alone); "
        f"over the {ph['phases']} phases of the sampling period: mean {ph['mean'] * 1e3:.3f} ms, "
        f"range {ph['min'] * 1e3:.3f} .. {ph['max'] * 1e3:.3f} ms (the wait for the 200 Hz "
        f"setpoint and 500 Hz loop samples)"
    )
    from ironbird.sim.coefficients import lever_arm_fit

    fit = lever_arm_fit(_load_params(args))
    print(
        f"lever arm: {fit.lever_arm_ratio:.3f} ratio over the stroke; cubic fit (eq. 5) max "
        f"relative error {fit.max_relative_error * 100:.3f} % (paper: 0.2 %), rms "
        f"{fit.rms_error_m * 1e6:.2f} um"
    )
    print(f"{'effect':58s} {'seconds':>11s} {'ratio':>10s} {'paper':>10s} {'dev':>7s}  source")
    for r in rep["rows"]:
        dev = r["ratio"] / r["paper_ratio"] - 1.0
        print(
            f"{r['effect']:58s} {r['seconds']:11.4g} {r['ratio']:10.4g} {r['paper_ratio']:10.4g} "
            f"{dev * 100:+6.1f}%  {r['source']}"
        )
    return 0


def cmd_schema(args) -> int:
    from ironbird.config.schema import dumps

    text = dumps(args.kind)
    if args.out:
        from pathlib import Path

        Path(args.out).write_text(text)
        print(f"wrote {args.out}")
    else:
        sys.stdout.write(text)
    return 0


def _level_help() -> str:
    from ironbird.sim.levels import LEVELS

    plain = ", ".join(n for n, lev in LEVELS.items() if not lev.fault_inputs)
    faults = "; ".join(
        f"{n} = {lev.description[len('full + ') :]} ({', '.join(f'{k}={v:g}' for k, v in lev.fault_inputs)})"
        for n, lev in LEVELS.items()
        if lev.fault_inputs
    )
    text = (
        f"fidelity level (default full): {plain} (V1 = reference, V11 = lean, V14 = full); "
        f"Table 5 fault levels, the full model with its fault input held on: {faults}"
    )
    return text.replace("%", "%%")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ironbird", description="Real-time EMA simulator for a hybrid iron bird")
    sub = p.add_subparsers(dest="command", required=True)

    def params_opts(sp, with_file=True):
        if with_file:
            sp.add_argument("--params", metavar="FILE", help="parameter set (default: reference)")
        sp.add_argument(
            "--set",
            action="append",
            metavar="GROUP.KEY=VALUE",
            help="override one parameter (repeatable), e.g. motor.resistance_ohm=0.4",
        )

    s = sub.add_parser("simulate", help="run a scenario on the real-time or the high-fidelity model")
    s.add_argument("scenario", help="built-in scenario name or scenario .toml file")
    params_opts(s)
    s.add_argument(
        "--model",
        choices=("rt", "hifi"),
        default="rt",
        help="rt: the real-time model at --level (default); hifi: the high-fidelity "
        "reference model (continuous-time, Radau), same outputs, units and writers",
    )
    s.add_argument("--level", default="full", help=_level_help())
    s.add_argument("--out", metavar="FILE", help="write results (.parquet, .csv or .mat)")
    s.add_argument("--plot", metavar="FILE.png", help="plot the scenario's key signals")
    s.add_argument("--json", action="store_true", help="print a JSON summary")
    s.set_defaults(func=cmd_simulate)

    s = sub.add_parser("params", help="show or check a parameter set")
    s.add_argument("action", choices=("show", "check"))
    s.add_argument("file", nargs="?", help="parameter file (default for show: reference)")
    params_opts(s, with_file=False)
    s.set_defaults(func=cmd_params)

    s = sub.add_parser("scenarios", help="list the built-in scenarios")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_scenarios)

    s = sub.add_parser("levels", help="list the fidelity levels and their states")
    s.set_defaults(func=cmd_levels)

    s = sub.add_parser("dynamics", help="Table 2 time scales of a parameter set")
    params_opts(s)
    s.add_argument("--level", default="full")
    s.add_argument("--json", action="store_true")
    s.set_defaults(func=cmd_dynamics)

    from ironbird.config.schema import KINDS

    s = sub.add_parser(
        "schema",
        help="write the JSON Schema of a configuration file kind",
        description="JSON Schema (draft 2020-12) of a file kind, for editors to "
        "complete and check the TOML files: " + "; ".join(f"{k}: {what}" for k, (_, what) in KINDS.items()),
    )
    s.add_argument("kind", choices=tuple(KINDS))
    s.add_argument("--out", metavar="FILE.json", help="write to this file (default: standard output)")
    s.set_defaults(func=cmd_schema)

    for register in _extensions():
        register(sub)
    return p


def _extensions():
    """Subcommands that live beside their library code (each module has ``register(sub)``)."""
    from ironbird.analysis.cli_validation import register as validation
    from ironbird.bench.batch import register as bench_batch
    from ironbird.campaign.cli import register as campaign
    from ironbird.fmu.cli import register as fmu
    from ironbird.link.cli import register as link
    from ironbird.rt.cli import register as rt

    return (rt, validation, fmu, link, campaign, bench_batch)


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (InputError, InputErrors) as err:
        print(f"ironbird: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
