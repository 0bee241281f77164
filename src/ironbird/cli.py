"""The ``ironbird`` command line: thin -- parse, call the library, print."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import time

from ironbird._version import __version__
from ironbird.errors import InputError, InputErrors
from ironbird.results import json_text

log = logging.getLogger("ironbird")
#: a long simulate run says how far it got after its first chunk, then every PROGRESS_PERCENT of
#: the run or every PROGRESS_S seconds, whichever comes later (about 20 lines whatever the length)
PROGRESS_S = 2.0
PROGRESS_PERCENT = 5.0


def _load_params(args):
    from ironbird.params import load_params

    return load_params(getattr(args, "params", None), getattr(args, "set", None) or ())


def cmd_simulate(args) -> int:
    from ironbird.io import check_output
    from ironbird.plots import SUFFIXES as PLOT_SUFFIXES

    # every output name is checked before anything runs: a wrong suffix or a missing folder
    # costs nothing
    if args.out:
        check_output(args.out, "--out")
    if args.plot:
        check_output(args.plot, "--plot", PLOT_SUFFIXES)
    signals = _signal_list(args.signals)
    params = _load_params(args)
    if args.model == "hifi":
        res = _simulate_hifi(args, params, signals)
        md = res.metadata
        if args.out:
            from ironbird.io import write_results

            write_results(res, args.out)
        summary = {n: _Extent.of(res[n]) for n in md["key_signals"] if n in res}
        units = res.units
    else:
        res, md, summary, units = _simulate_stream(args, params, signals)
    if args.plot:
        from ironbird.plots import plot_results

        names = [n for n in md["key_signals"] if n in res.names] or list(res.names[:4])
        plot_results(res, args.plot, names, title=f"{md['scenario_name']} ({md['level']}/{md['version']})")
    for path in (args.out, args.plot):
        if path:
            log.info("wrote %s", path)
    if args.json:
        print(
            json_text(
                {
                    "scenario": md["scenario_name"],
                    "level": md["level"],
                    "level_requested": md.get("level_requested", md["level"]),
                    "version": md["version"],
                    "steps": md["steps"],
                    "states": md["states"],
                    "record_rate_hz": md.get("record_rate_hz", md.get("step_rate_hz")),
                    "energy_balance_relative_error": md["energy_balance_relative_error"],
                    "status_counts": md["status_counts"],
                    "wall_s": md["wall_s"],
                    "outputs": [p for p in (args.out, args.plot) if p],
                }
            )
        )
        return 0
    e = md["energy_j"]
    sim_s = md["steps"] / md["step_rate_hz"]
    asked = md.get("level_requested")
    level = md["level"] + (f" (asked as {asked})" if asked and asked != md["level"] else "")
    print(
        f"{md['scenario_name']}: {sim_s:g} s simulated, level {level} ({md['version']}, "
        f"{md['states']} states), {md['steps']} steps in {md['wall_s']:.3f} s "
        f"({sim_s / max(md['wall_s'], 1e-9):.3g}x real time)"
    )
    if md.get("record_decimation", 1) > 1:
        aa = md["anti_alias"]
        print(
            f"  recorded {len(units)} signals at {md['record_rate_hz']:g} Hz (every "
            f"{md['record_decimation']}th step, order-{aa['order']} Butterworth anti-alias at "
            f"{aa['cutoff_hz']:g} Hz)"
        )
    for name, ext in summary.items():
        print(f"  {name:28s} final {ext.final: .6g} {units[name]:6s} range [{ext.lo:.6g}, {ext.hi:.6g}]")
    losses = sum(v for k, v in e.items() if k not in ("e_dc", "e_load", "stored_start", "stored_end"))
    print(
        f"  energy: DC {e['e_dc']:.4g} J = losses {losses:.4g} J + stored change "
        f"{e['stored_end'] - e['stored_start']:.4g} J + load work {e['e_load']:.4g} J "
        f"(closing error {md['energy_balance_relative_error']:.2e})"
    )
    counts = ", ".join(f"{k} {v}" for k, v in md["status_counts"].items() if v and k != "steps")
    print(f"  status: {counts or 'nothing to report'}")
    return 0


def _signal_list(text: str | None) -> list[str] | None:
    if text is None:
        return None
    from ironbird.sim.simulate import check_signals

    return check_signals([s.strip() for s in text.split(",") if s.strip()])


class _Extent:
    """Running min, max and final value of a signal (the summary of a streamed run)."""

    __slots__ = ("final", "hi", "lo")

    def __init__(self) -> None:
        self.lo, self.hi, self.final = float("inf"), float("-inf"), float("nan")

    def add(self, v) -> None:
        if len(v):
            self.lo, self.hi, self.final = (
                min(self.lo, float(v.min())),
                max(self.hi, float(v.max())),
                float(v[-1]),
            )

    @classmethod
    def of(cls, v) -> _Extent:
        ext = cls()
        ext.add(v)
        return ext


def _simulate_hifi(args, params, signals):
    from ironbird.hifi.model import simulate_hifi
    from ironbird.scenarios import load_scenario

    for option, value, default in (
        ("--level", args.level, "full"),
        ("--record-rate", args.record_rate, None),
    ):
        if value != default:
            raise InputError(
                option,
                option.lstrip("-").replace("-", "_"),
                "applies to the real-time model only (the high-fidelity model has one level and "
                "records at its output rate)",
                value=value,
                allowed=f"{default or 'nothing'} with --model hifi",
            )
    scenario = load_scenario(args.scenario)
    # a progress line every 5 % on stderr for runs that take a while (the hifi runs at
    # about 1/20 of real time on the built-in scenarios)
    quiet = args.log_quiet or scenario.duration_s < 0.5
    res = simulate_hifi(scenario, params, progress=None if quiet else sys.stderr)
    return res.select(signals) if signals else res


#: a plot of a longer record shows its min/max envelope over buckets of records (about this many
#: points per line), so that --plot costs no memory that grows with the duration
PLOT_POINTS = 20000


def _plot_bucket(records: int, chunk_records: int) -> int:
    """Records per plotted bucket: 1 (every record) up to PLOT_POINTS records, else the smallest
    divisor of the chunk's record count that keeps about PLOT_POINTS points (2 per bucket)."""
    if records <= PLOT_POINTS:
        return 1
    need = -(-2 * records // PLOT_POINTS)
    # a record so long that even one bucket per chunk is too many: one bucket per chunk (2 points
    # per simulated second at most: 172 800 for a day)
    return next((b for b in range(max(need, 2), chunk_records + 1) if chunk_records % b == 0), chunk_records)


def _envelope(t, values: dict, bucket: int):
    """The min and max of each bucket of ``bucket`` records, at the bucket's first and last time
    (one point for a bucket of one record): a line through them draws the signal's envelope."""
    if bucket == 1:
        return t, values
    import numpy as np

    starts = np.arange(0, t.size, bucket)
    ends = np.minimum(starts + bucket, t.size) - 1
    keep = np.column_stack([np.ones(starts.size, dtype=bool), ends > starts]).ravel()
    tt = np.column_stack([t[starts], t[ends]]).ravel()[keep]
    out = {}
    for n, v in values.items():
        lo, hi = np.minimum.reduceat(v, starts), np.maximum.reduceat(v, starts)
        out[n] = np.column_stack([lo, hi]).ravel()[keep]
    return tt, out


def _simulate_stream(args, params, signals):
    """The real-time model in bounded memory: chunks written as they come, a running summary, the
    plotted signals kept (decimated to the record rate)."""
    from ironbird.results import Results
    from ironbird.sim.simulate import simulate_stream

    stream = simulate_stream(
        args.scenario, params, level=args.level, record_rate_hz=args.record_rate, signals=signals
    )
    md = stream.metadata
    key = [n for n in md["key_signals"] if n in stream.units]
    summary = {n: _Extent() for n in key}
    kept: dict[str, list] = {n: [] for n in key} if args.plot else {}
    times: list = []
    bucket = _plot_bucket(stream.records, stream.chunk_steps // stream.n_dec) if args.plot else 1
    duration = stream.scenario.duration_s
    wall0 = time.perf_counter()
    last = [wall0, -1.0]  # time and percentage of the last progress line

    def on_chunk(st, chunk) -> None:
        for n, ext in summary.items():
            ext.add(chunk[n])
        if kept:
            t, values = _envelope(chunk.time_s, {n: chunk[n] for n in kept}, bucket)
            times.append(t)
            for n in kept:
                kept[n].append(values[n])
        now = time.perf_counter()
        pct = 100.0 * st.steps_done / st.steps
        due = now - last[0] >= PROGRESS_S and pct - last[1] >= PROGRESS_PERCENT
        if st.steps_done < st.steps and (due or last[1] < 0):
            last[0], last[1] = now, pct
            done = st.steps_done / md["step_rate_hz"]
            log.info(
                "simulate %s: %.6g of %g s simulated (%.0f %%), %.3gx real time",
                md["scenario_name"], done, duration, pct, done / max(now - wall0, 1e-9),
            )  # fmt: skip

    def kept_line() -> str:
        done = stream.steps_done / md["step_rate_hz"]
        if not args.out:
            return f"{done:g} of {duration:g} s simulated; nothing written (no --out)"
        return f"kept {args.out}: the first {done:g} of {duration:g} s (its metadata says complete: false)"

    args.interrupted_note = kept_line
    if args.out:
        from ironbird.io import write_stream

        write_stream(stream, args.out, on_chunk=on_chunk)
    else:
        for chunk in stream:
            on_chunk(stream, chunk)
    import numpy as np

    if kept:
        res = Results(
            np.concatenate(times),
            {n: np.concatenate(v) for n, v in kept.items()},
            {n: stream.units[n] for n in kept},
            md,
        )
    else:
        res = Results(np.empty(0), {}, {}, md)
    return res, md, summary, stream.units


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
        print(json_text({"scenarios": [{"name": n, "duration_s": d, "description": t} for n, d, t in rows]}))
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
            json_text(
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
    p.add_argument("--version", action="version", version=f"ironbird {__version__}")
    g = p.add_argument_group("messages (on standard error; results go to standard output)")
    g.add_argument(
        "-v",
        "--verbose",
        dest="log_verbose",
        action="count",
        default=0,
        help="more diagnostics: the library's debug messages (before the command: ironbird -v simulate ...)",
    )
    g.add_argument(
        "-q",
        "--quiet",
        dest="log_quiet",
        action="count",
        default=0,
        help="only warnings and errors: no progress or 'wrote' lines (ironbird -q COMMAND ...)",
    )
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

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
    s.add_argument(
        "--out",
        metavar="FILE",
        help="write results: .parquet (streamed in row groups as the run goes), .csv (streamed, "
        "metadata in FILE.json beside it) or .mat (Simulink structure with time, written at the "
        "end); the folder must exist",
    )
    s.add_argument(
        "--plot", metavar="FILE", help="plot the scenario's key signals (.png, .svg or .pdf, from the suffix)"
    )
    s.add_argument(
        "--record-rate",
        type=float,
        metavar="HZ",
        help="record at HZ (a divisor of the 12 kHz step rate, e.g. 1000): continuous signals pass "
        "the campaigns' anti-alias filter (4th-order Butterworth at 0.4 x HZ, started in steady "
        "state) and are decimated; default: every step",
    )
    s.add_argument(
        "--signals",
        metavar="A,B,...",
        help="record only these signals (comma-separated output names, input_<name> for an "
        "input); default: every output and input",
    )
    s.add_argument("--json", action="store_true", help="print a JSON summary")
    s.set_defaults(func=cmd_simulate)

    s = sub.add_parser("params", help="show or check a parameter set")
    s.add_argument("action", choices=("show", "check"), help="show: print the set; check: validate a file")
    s.add_argument("file", nargs="?", help="parameter file (default for show: reference)")
    params_opts(s, with_file=False)
    s.set_defaults(func=cmd_params)

    s = sub.add_parser("scenarios", help="list the built-in scenarios")
    s.add_argument(
        "--json", action="store_true", help='print {"scenarios": [{"name", "duration_s", "description"}]}'
    )
    s.set_defaults(func=cmd_scenarios)

    s = sub.add_parser("levels", help="list the fidelity levels and their states")
    s.set_defaults(func=cmd_levels)

    s = sub.add_parser("dynamics", help="Table 2 time scales of a parameter set")
    params_opts(s)
    s.add_argument(
        "--level", default="full", help="fidelity level whose time scales to compute (default full)"
    )
    s.add_argument(
        "--json",
        action="store_true",
        help='print {"tau_position_s", "tau_position_phases_s", "rows"} as JSON',
    )
    s.set_defaults(func=cmd_dynamics)

    from ironbird.config.schema import KINDS

    s = sub.add_parser(
        "schema",
        help="write the JSON Schema of a configuration file kind",
        description="JSON Schema (draft 2020-12) of a file kind, for editors to "
        "complete and check the TOML files: " + "; ".join(f"{k}: {what}" for k, (_, what) in KINDS.items()),
    )
    s.add_argument("kind", choices=tuple(KINDS), help="the configuration file kind")
    s.add_argument("--out", metavar="FILE.json", help="write to this file (default: standard output)")
    s.set_defaults(func=cmd_schema)

    for register in _extensions():
        register(sub)
    return p


def _extensions():
    """Subcommands that live beside their library code (each module has ``register(sub)``)."""
    from ironbird.analysis.cli_frequency_response import register as frequency_response
    from ironbird.analysis.cli_validation import register as validation
    from ironbird.bench.batch import register as bench_batch
    from ironbird.campaign.cli import register as campaign
    from ironbird.console.cli import register as console
    from ironbird.fmu.cli import register as fmu
    from ironbird.link.cli import register as link
    from ironbird.phm.cli import register as phm
    from ironbird.rt.cli import register as rt

    return (rt, validation, frequency_response, fmu, link, campaign, phm, bench_batch, console)


class _StderrHandler(logging.StreamHandler):
    """Writes to the current ``sys.stderr`` (so that a test's capture sees it)."""

    @property  # type: ignore[override]
    def stream(self):
        return sys.stderr

    @stream.setter
    def stream(self, value) -> None:
        pass


class _Formatter(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        msg = record.getMessage()
        if record.levelno >= logging.ERROR:
            return f"ironbird: error: {msg}"
        if record.levelno >= logging.WARNING:
            return f"ironbird: warning: {msg}"
        if record.levelno < logging.INFO:
            return f"ironbird: debug: {record.name}: {msg}"
        return f"ironbird: {msg}"


def setup_logging(verbose: int = 0, quiet: int = 0) -> None:
    """Messages of the library (logger ``ironbird``) and Python warnings on standard error:
    INFO (progress, 'wrote ...') by default, DEBUG with -v, WARNING and above with -q."""
    level = logging.DEBUG if verbose > quiet else logging.WARNING if quiet > verbose else logging.INFO
    logging.captureWarnings(True)
    for name in ("ironbird", "py.warnings"):
        lg = logging.getLogger(name)
        for h in [h for h in lg.handlers if isinstance(h, _StderrHandler)]:
            lg.removeHandler(h)
        h = _StderrHandler()
        h.setFormatter(_Formatter())
        lg.addHandler(h)
        lg.setLevel(level)
        lg.propagate = False


class _Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that every command stops through the same path."""


def _on_sigterm(signum, frame):
    raise _Terminated()


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    setup_logging(args.log_verbose, args.log_quiet)
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread (an embedding application): leave signals alone
        previous = None
    try:
        return args.func(args)
    except (InputError, InputErrors) as err:
        log.error("%s", err)
        return 2
    except KeyboardInterrupt as exc:
        # Ctrl-C or SIGTERM: one line saying what was kept, no traceback
        term = isinstance(exc, _Terminated)
        note = getattr(args, "interrupted_note", None)
        note = note() if callable(note) else note
        sys.stderr.write(
            f"ironbird {args.command}: interrupted ({'SIGTERM' if term else 'Ctrl-C'}): "
            f"{note or 'stopped before anything was written'}\n"
        )
        sys.stderr.flush()
        return 143 if term else 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
