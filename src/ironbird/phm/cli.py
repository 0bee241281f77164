"""``ironbird phm``: make-benchmark, score, baseline, verify (``docs/phm.md``).

Wiring: ``ironbird.cli._extensions()`` returns this module's :func:`register`.  Errors are
``InputError`` (printed by ``ironbird.cli.main`` as ``ironbird: error: ...``, exit code 2).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ironbird.errors import InputError

SPEC_DIR = Path("examples") / "benchmarks"


def _repo_specs() -> Path:
    import ironbird

    return Path(ironbird.__file__).resolve().parents[2] / SPEC_DIR


def resolve_spec(name: str) -> Path:
    """A benchmark spec: a .toml path, or NAME of examples/benchmarks/NAME.toml (in the current
    folder or in the ironbird source tree)."""
    p = Path(name).expanduser()
    if p.suffix == ".toml":
        if not p.exists():
            raise InputError(str(p), "NAME", "no such benchmark spec file")
        return p
    for d in (SPEC_DIR, _repo_specs()):
        q = d / f"{name}.toml"
        if q.exists():
            return q
    known = sorted({q.stem for d in (SPEC_DIR, _repo_specs()) if d.is_dir() for q in d.glob("*.toml")})
    from ironbird.errors import close_match

    raise InputError(
        "ironbird phm make-benchmark",
        "NAME",
        "unknown benchmark",
        value=name,
        allowed=", ".join(known) + " or a spec .toml path" if known else "a spec .toml path",
        suggestion=close_match(name, known),
    )


def cmd_make(args) -> int:
    from ironbird.phm.make import make_benchmark

    spec = resolve_spec(args.name)
    m = make_benchmark(
        spec,
        args.out,
        workers=args.workers,
        keep_campaign=args.keep_campaign,
        progress=not args.quiet,
        healthy_holdout=args.healthy_holdout,
    )
    g = m["generation"]
    rate = g["sim_seconds_per_wall_second"]
    print(
        f"benchmark {m['name']} v{m['version']}: {m['units']} units "
        f"({', '.join(f'{k} {v}' for k, v in m['by_split'].items())}), {m['simulated_s']:g} s simulated "
        f"in {g['wall_s']:.1f} s ({'resumed' if rate is None else f'{rate:.2f} sim-s/wall-s'}) -> {args.out}"
    )
    print(f"digest {m['benchmark_digest']}  ironbird {m['ironbird_version']}  {len(m['files'])} files hashed")
    return 0


def cmd_score(args) -> int:
    from ironbird.phm.score import read_predictions, report_text, score

    r = score(read_predictions(args.predictions), args.benchmark, source=str(args.predictions))
    print(json.dumps(r, indent=1, default=float) if args.json else report_text(r))
    return 0


def cmd_baseline(args) -> int:
    from ironbird.phm.baseline import run_baseline
    from ironbird.phm.score import report_text

    _pred, r = run_baseline(args.benchmark, out=args.out, progress=not args.quiet, test_on=args.test_on)
    if args.plots:
        from ironbird.phm.plots import plot_scores

        for p in plot_scores(r, args.plots):
            print(f"wrote {p}", file=sys.stderr)
    print(json.dumps(r, indent=1, default=float) if args.json else report_text(r))
    if not args.json:
        b = r["baseline"]
        print(
            f"baseline: detection threshold {b['tau']:.3f} (validation: largest healthy unit score "
            f"{b['validation_scores']['healthy_max']:.3f}), detector trained without "
            f"{', '.join(b['detector_without']) or 'no class'} and the incipient units"
        )
        for c, o in r.get("observability", {}).items():
            print(f"observability {c}: {o['verdict']}")
    return 0


def cmd_verify(args) -> int:
    from ironbird.phm.make import load_manifest, verify

    m = load_manifest(args.benchmark)
    bad = verify(args.benchmark)
    if bad:
        print(f"{len(bad)} of {len(m['files'])} files differ from the manifest: {', '.join(bad[:10])}")
        return 1
    print(f"benchmark {m['name']} v{m['version']}: all {len(m['files'])} files match the manifest")
    return 0


def _workers(text: str) -> int:
    import argparse

    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0, got {text!r}") from None
    if n < 0:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 0, got {text!r}")
    return n


def _positive(text: str) -> int:
    import argparse

    n = _workers(text)
    if n < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number >= 1, got {text!r}")
    return n


def register(subparsers) -> None:
    """Add ``phm`` to the ``ironbird`` subcommands."""
    s = subparsers.add_parser(
        "phm",
        help="the EMA health-monitoring benchmark: make it, score predictions, run the baseline",
        description="An open EMA health-monitoring benchmark (docs/phm.md): measurable inputs, "
        "separate truth labels, fixed splits by unit, detection/diagnosis/severity/prognosis metrics.",
    )
    sub = s.add_subparsers(dest="phm_command", metavar="COMMAND", required=True)
    m = sub.add_parser("make-benchmark", help="generate a benchmark folder from a shipped spec")
    m.add_argument(
        "name", metavar="NAME", help="small, large (examples/benchmarks/NAME.toml) or a spec .toml path"
    )
    m.add_argument("--out", metavar="DIR", required=True, help="benchmark folder to write")
    m.add_argument(
        "--workers", type=_workers, metavar="N", help="local worker processes (default: one per CPU)"
    )
    m.add_argument(
        "--keep-campaign", action="store_true", help="keep the raw campaign dataset in DIR/campaign*"
    )
    m.add_argument(
        "--healthy-holdout",
        type=_positive,
        metavar="N",
        help="instead: the spec's healthy-only held-out set, N units per manoeuvre with new unit seeds "
        "(the false-alarm rate: baseline --test-on DIR)",
    )
    m.add_argument("--quiet", action="store_true", help="no progress output")
    m.set_defaults(func=cmd_make)
    c = sub.add_parser("score", help="score predictions (JSON, docs/phm.md) against a benchmark")
    c.add_argument("predictions", metavar="PREDICTIONS", help="predictions .json")
    c.add_argument("--benchmark", metavar="DIR", required=True, help="benchmark folder")
    c.add_argument("--json", action="store_true", help="print every metric as JSON")
    c.set_defaults(func=cmd_score)
    b = sub.add_parser("baseline", help="train and score the physics-feature baseline (needs ironbird[phm])")
    b.add_argument("--benchmark", metavar="DIR", required=True, help="benchmark folder")
    b.add_argument("--out", metavar="DIR", help="write predictions.json and scores.json here")
    b.add_argument("--plots", metavar="DIR", help="write the confusion-matrix and detection plots (PNG) here")
    b.add_argument(
        "--test-on",
        metavar="HOLDOUT",
        help="train and tune on the benchmark, then predict and score a held-out set of it "
        "(make-benchmark --healthy-holdout) instead of its test split",
    )
    b.add_argument("--json", action="store_true", help="print every metric as JSON")
    b.add_argument("--quiet", action="store_true", help="no progress output")
    b.set_defaults(func=cmd_baseline)
    v = sub.add_parser("verify", help="check every file of a benchmark against its manifest's sha256")
    v.add_argument("--benchmark", metavar="DIR", required=True, help="benchmark folder")
    v.set_defaults(func=cmd_verify)
