"""One description of a configuration key and one collector of errors, for every file kind.

A :class:`Field` declares one key of a parameter, scenario, rig, ICD or campaign file: its type,
SI unit, allowed range (closed unless ``lo_open``/``hi_open``), default, choices and meaning.
:meth:`Field.read` checks a raw TOML value against it and :meth:`Field.json_schema` states the
same rule as JSON Schema (draft 2020-12).  :class:`Errors` collects every problem of one file and
raises them together; :func:`read_table` reads a whole table of fields (unknown keys with a close
match, missing required keys, defaults).

Types: ``float`` (an integer is accepted and converted), ``int`` (a float is not), ``bool``,
``str`` (non-empty), ``name`` (an identifier matching ``pattern``), ``strlist`` (a string or an
array of strings) and ``choice`` (one of ``choices``).  A field whose check depends on the rest of
its file (a scenario time depends on the duration) has a file-specific ``type``, is read by its
file's own code and states its JSON Schema in ``schema``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

from ironbird.errors import InputError, InputErrors, close_match


class _Marker:
    def __init__(self, name: str):
        self._name = name

    def __repr__(self) -> str:
        return self._name


REQUIRED = _Marker("REQUIRED")  # Field.default of a key that must be given
BAD = _Marker("BAD")  # what a reader returns after recording an error

NAME_PATTERN = r"^[A-Za-z][A-Za-z0-9_]*$"
_NAME_TEXT = "a letter followed by letters, digits or underscores"


def format_number(x) -> str:
    """Exact, compact text of a value: ``repr`` for floats, ``str`` for ints, TOML booleans."""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, float):
        return repr(x)
    return str(x)


class Errors:
    """The problems found in one input (``source``: the file, or ``--set ...``), all kept."""

    def __init__(self, source: str):
        self.source = source
        self.errors: list[InputError] = []

    def err(self, key: str, problem: str, **kw) -> _Marker:
        """Record a problem of ``key`` (InputError keywords: value, unit, allowed, suggestion);
        returns :data:`BAD` so that a reader can ``return errors.err(...)``."""
        self.errors.append(InputError(self.source, key, problem, **kw))
        return BAD

    def extend(self, errors: Iterable[InputError]) -> None:
        self.errors.extend(errors)

    def absorb(self, exc: InputError | InputErrors) -> None:
        """Keep the error(s) of an exception raised by another reader (a referenced file)."""
        self.errors.extend(exc.errors if isinstance(exc, InputErrors) else [exc])

    def unknown_keys(self, prefix: str, table: Mapping, allowed: Iterable[str], what: str = "key") -> None:
        """An error for every key of ``table`` not in ``allowed``, with a close match."""
        allowed = tuple(allowed)
        for k in table:
            if k not in allowed:
                self.err(
                    f"{prefix}.{k}" if prefix else str(k),
                    f"unknown {what}",
                    allowed=", ".join(allowed),
                    suggestion=close_match(str(k), allowed),
                )

    def raise_if_any(self) -> None:
        """Raise the one error, or :class:`InputErrors` with all of them; nothing when none."""
        if len(self.errors) == 1:
            raise self.errors[0]
        if self.errors:
            raise InputErrors(self.errors)


def is_number(x) -> bool:
    """An int or float that is not a bool."""
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def finite_float(raw) -> float | None:
    """``raw`` as a finite float, or None (not a number, an integer too large for a float, NaN,
    infinite)."""
    if not is_number(raw):
        return None
    try:
        x = float(raw)
    except OverflowError:
        return None
    return x if math.isfinite(x) else None


def read_number(
    errors: Errors, key: str, raw, unit: str | None, allowed: str | None, what: str = "a number"
) -> float | _Marker:
    """``raw`` as a finite float, or :data:`BAD` after recording why not (not a number, an
    integer too large for a float, NaN or infinite)."""
    if not is_number(raw):
        return errors.err(key, f"must be {what}", value=raw, unit=unit, allowed=allowed)
    try:
        x = float(raw)
    except OverflowError:
        return errors.err(key, "number too large", value=raw, unit=unit, allowed=allowed)
    if not math.isfinite(x):
        return errors.err(key, "must be a finite number", value=raw, unit=unit, allowed=allowed)
    return x


@dataclass(frozen=True)
class Field:
    """One key of a configuration file (see the module docstring).

    ``name`` is the key as written (dotted for parameters, ``"motor.resistance_ohm"``); ``min``/
    ``max`` bound numbers (None: unbounded); ``default`` is :data:`REQUIRED` for a key that must be
    given; ``choices`` lists the values of a ``choice``; ``meaning`` is one line for people.
    """

    name: str
    type: str
    unit: str = "1"
    min: Any = None
    max: Any = None
    meaning: str = ""
    default: Any = REQUIRED
    choices: tuple = ()
    lo_open: bool = False
    hi_open: bool = False
    pattern: str = NAME_PATTERN
    schema: Mapping | None = field(default=None, compare=False)  # a dict: not hashed

    @property
    def group(self) -> str:
        """The part of a dotted name before the last dot (``"motor"``), else ``""``."""
        return self.name.rpartition(".")[0]

    @property
    def key(self) -> str:
        """The part of a dotted name after the last dot (``"resistance_ohm"``)."""
        return self.name.rpartition(".")[2]

    @property
    def required(self) -> bool:
        return self.default is REQUIRED

    def allowed(self) -> str:
        """The allowed values as text, e.g. ``"[0.0001, 100.0]"``, ``"integer in [1, 24]"``."""
        if self.type == "bool":
            return "true or false"
        if self.type == "choice":
            names = [str(c) for c in self.choices]
            return " or ".join(names) if len(names) <= 2 else f"{', '.join(names[:-1])} or {names[-1]}"
        if self.type == "name":
            return _NAME_TEXT
        if self.type == "strlist":
            return "a string or an array of strings"
        if self.type not in ("float", "int"):
            return "a non-empty string"
        kind = "integer in " if self.type == "int" else ""
        if self.min is None and self.max is None:
            return "an integer" if self.type == "int" else "a finite number"
        if self.max is None:
            return f"{kind}{'>' if self.lo_open else '>='} {format_number(self.min)}"
        if self.min is None:
            return f"{kind}{'<' if self.hi_open else '<='} {format_number(self.max)}"
        left, right = "(" if self.lo_open else "[", ")" if self.hi_open else "]"
        return f"{kind}{left}{format_number(self.min)}, {format_number(self.max)}{right}"

    def contains(self, x) -> bool:
        """Whether the number ``x`` lies in the allowed range."""
        if self.min is not None and not (x > self.min if self.lo_open else x >= self.min):
            return False
        return self.max is None or (x < self.max if self.hi_open else x <= self.max)

    def read(self, errors: Errors, key: str, raw, what: str = "") -> Any:
        """``raw`` checked and coerced (int -> float for float keys), or :data:`BAD` after
        recording an error; ``what`` prefixes the problem (``"value "``)."""
        unit, allowed = self.unit, self.allowed()

        def bad(problem: str, value=raw):
            return errors.err(key, what + problem, value=value, unit=unit, allowed=allowed)

        t = self.type
        if t == "bool":
            return raw if isinstance(raw, bool) else bad("must be a boolean (true or false)")
        if t == "choice":
            if any(raw == c and type(raw) is type(c) for c in self.choices):
                return raw
            return errors.err(
                key,
                what + "unknown choice",
                value=raw,
                allowed=allowed,
                suggestion=close_match(str(raw), map(str, self.choices)),
            )
        if t in ("str", "name"):
            if not isinstance(raw, str) or not raw.strip():
                return errors.err(key, what + "must be a non-empty string", value=raw)
            if t == "name" and not re.match(self.pattern, raw):
                return errors.err(key, what + "invalid name", value=raw, allowed=allowed)
            return raw
        if t == "strlist":
            raw = [raw] if isinstance(raw, str) else raw
            if not isinstance(raw, list) or not all(isinstance(s, str) for s in raw):
                return bad("must be a string or an array of strings")
            return tuple(raw)
        if t == "int":
            if not is_number(raw):
                return bad("must be an integer")
            if not isinstance(raw, int):
                return bad("must be an integer, not a float")
            return raw if self.contains(raw) else bad("out of range")
        if t != "float":
            raise TypeError(f"field {self.name!r} of type {t!r} is read by its file's own code")
        x = read_number(errors, key, raw, unit, allowed)
        if x is BAD:
            return BAD
        return x if self.contains(x) else bad("out of range", x)

    def json_schema(self) -> dict:
        """The JSON Schema (draft 2020-12) of this key's value."""
        if self.schema is not None:
            out = dict(self.schema)
        elif self.type == "bool":
            out = {"type": "boolean"}
        elif self.type == "choice":
            out = {"enum": list(self.choices)}
        elif self.type == "str":
            out = {"type": "string", "pattern": r"\S"}
        elif self.type == "name":
            out = {"type": "string", "pattern": self.pattern}
        elif self.type == "strlist":
            out = {"anyOf": [{"type": "string"}, {"type": "array", "items": {"type": "string"}}]}
        else:
            out = {"type": "integer" if self.type == "int" else "number"}
            if self.min is not None and math.isfinite(self.min):
                out["exclusiveMinimum" if self.lo_open else "minimum"] = self.min
            if self.max is not None and math.isfinite(self.max):
                out["exclusiveMaximum" if self.hi_open else "maximum"] = self.max
        text = self.meaning
        if self.unit not in ("1", "", None):
            text = f"{text} [{self.unit}]" if text else f"[{self.unit}]"
        if text:
            out["description"] = text
        if self.default is not REQUIRED and self.default is not None and self.schema is None:
            out["default"] = list(self.default) if isinstance(self.default, tuple) else self.default
        return out


def read_table(errors: Errors, prefix: str, table: Mapping, fields: Mapping[str, Field]) -> dict:
    """``{key: value}`` of the valid keys of ``table`` (every key checked against ``fields``) and
    the defaults of the keys not given (a default of None stays absent); unknown keys (with a
    close match) and missing required keys are recorded in ``errors``."""
    out: dict = {}
    for key, raw in table.items():
        full = f"{prefix}.{key}" if prefix else str(key)
        spec = fields.get(key)
        if spec is None:
            errors.err(
                full,
                "unknown key",
                value=None if isinstance(raw, (dict, list)) else raw,
                allowed=", ".join(fields),
                suggestion=close_match(str(key), fields),
            )
            continue
        value = spec.read(errors, full, raw)
        if value is not BAD:
            out[key] = value
    for key, spec in fields.items():
        if key in table:
            continue
        if spec.required:
            errors.err(
                f"{prefix}.{key}" if prefix else key,
                "missing key",
                unit=spec.unit if spec.type in ("float", "int") else None,
                allowed=spec.allowed(),
            )
        elif spec.default is not None:
            out[key] = spec.default
    return out


def table_schema(
    fields: Iterable[Field] | Mapping[str, Field],
    description: str = "",
    required: Iterable[str] | None = None,
) -> dict:
    """JSON Schema of a table of ``fields`` (no other keys; ``required`` default: the fields
    without a default)."""
    fields = list(fields.values()) if isinstance(fields, Mapping) else list(fields)
    req = [f.name for f in fields if f.required] if required is None else list(required)
    out: dict = {
        "type": "object",
        "properties": {f.name: f.json_schema() for f in fields},
        "additionalProperties": False,
    }
    if req:
        out["required"] = req
    if description:
        out["description"] = description
    return out
