"""Errors for bad user input (parameter, scenario, rig files and CLI overrides).

Every message names the source (file or ``--set``), the key, the offending value, the unit and the
allowed range or choices, so that a user can fix the input without reading code.  An echoed
value is cut to :data:`MAX_ECHO` characters, so that a hostile file still gives a one-screen message.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from typing import Any

MAX_ECHO = 120  # characters of an offending value shown in a message
MAX_LISTED = 40  # errors listed in the message of InputErrors (all are kept in .errors)


def echo(value: object) -> str:
    """``repr(value)``, cut to :data:`MAX_ECHO` characters (with the full length), and a short
    description for what has no printable repr (an integer of thousands of digits, a structure
    nested too deeply)."""
    try:
        text = repr(value)
    except (ValueError, RecursionError):
        if isinstance(value, int):
            return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
        return f"a {type(value).__name__} nested too deeply to print"
    return cut(text)


def cut(text: str) -> str:
    """``text`` cut to :data:`MAX_ECHO` characters, saying how long it was."""
    if len(text) > MAX_ECHO:
        return f"{text[:MAX_ECHO]}... ({len(text)} characters)"
    return text


class InputError(ValueError):
    """A user-supplied value is unusable.  ``str(err)`` is a complete, one-line explanation."""

    def __init__(
        self,
        source: str,
        key: str,
        problem: str,
        *,
        value: Any = None,
        unit: str | None = None,
        allowed: str | None = None,
        suggestion: str | None = None,
    ) -> None:
        self.source = source
        self.key = key
        self.problem = problem
        self.value = value
        self.unit = unit
        self.allowed = allowed
        self.suggestion = suggestion
        parts = [f"{source}: {cut(str(key))}: {problem}"]
        if value is not None:
            parts.append(f"got {echo(value)}" + (f" {unit}" if unit and unit != "1" else ""))
        if allowed is not None:
            parts.append(f"allowed: {allowed}" + (f" {unit}" if unit and unit != "1" else ""))
        if suggestion is not None:
            parts.append(f"did you mean {echo(suggestion)}?")
        super().__init__("; ".join(parts))


class InputErrors(ValueError):
    """Several input errors found in one file; all are kept in ``errors``, the message lists the
    first :data:`MAX_LISTED` and counts the rest."""

    def __init__(self, errors: Iterable[InputError]) -> None:
        self.errors = list(errors)
        lines = [str(e) for e in self.errors[:MAX_LISTED]]
        if len(self.errors) > MAX_LISTED:
            lines.append(f"... and {len(self.errors) - MAX_LISTED} more errors in the same input")
        super().__init__("\n".join(lines))


def close_match(word: str, choices: Iterable[str]) -> str | None:
    """The closest of ``choices`` to a mistyped ``word``, or None when nothing is close."""
    found = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return found[0] if found else None
