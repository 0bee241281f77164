"""Every option and positional argument of every subcommand has help text."""

import argparse

from ironbird.cli import build_parser


def _walk(parser, path=("ironbird",)):
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _walk(sub, (*path, name))


def _undocumented(parser):
    out = []
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._VersionAction, argparse._SubParsersAction)):
            continue
        if not (action.help or "").strip() or action.help == argparse.SUPPRESS:
            out.append(action.option_strings[0] if action.option_strings else action.dest)
    return out


def test_every_option_of_every_subcommand_has_help():
    missing = {" ".join(path): bad for path, p in _walk(build_parser()) if (bad := _undocumented(p))}
    assert missing == {}


def test_the_walk_reaches_every_subcommand():
    paths = {" ".join(path) for path, _ in _walk(build_parser())}
    for cmd in ("simulate", "dynamics", "calibrate", "bench-batch", "campaign", "serve", "validate", "demo"):
        assert f"ironbird {cmd}" in paths
    assert len(paths) >= 15
