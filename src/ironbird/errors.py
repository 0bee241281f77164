"""Errors for bad user input (parameter, scenario, rig files and CLI overrides).

Every message names the source (file or ``--set``), the key, the offending value, the unit and the
allowed range or choices, so that a user can fix the input without reading code.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from typing import Any


class InputError(ValueError):
    """A user-supplied value is unusable.  ``str(err)`` is a complete, one-line explanation."""

    def __init__(self, source: str, key: str, problem: str, *, value: Any = None, unit: str | None = None,
                 allowed: str | None = None, suggestion: str | None = None) -> None:
        self.source = source
        self.key = key
        self.problem = problem
        self.value = value
        self.unit = unit
        self.allowed = allowed
        self.suggestion = suggestion
        parts = [f"{source}: {key}: {problem}"]
        if value is not None:
            parts.append(f"got {value!r}" + (f" {unit}" if unit and unit != "1" else ""))
        if allowed is not None:
            parts.append(f"allowed: {allowed}" + (f" {unit}" if unit and unit != "1" else ""))
        if suggestion is not None:
            parts.append(f"did you mean {suggestion!r}?")
        super().__init__("; ".join(parts))


class InputErrors(ValueError):
    """Several input errors found in one file; all are reported, none is lost."""

    def __init__(self, errors: Iterable[InputError]) -> None:
        self.errors = list(errors)
        super().__init__("\n".join(str(e) for e in self.errors))


def close_match(word: str, choices: Iterable[str]) -> str | None:
    """The closest of ``choices`` to a mistyped ``word``, or None when nothing is close."""
    found = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return found[0] if found else None
