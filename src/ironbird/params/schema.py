"""The parameter schema: what every parameter is, its type, SI unit and allowed closed range.

``schema.toml`` holds one table per parameter, ``[group.key]``, with ``type`` ("float", "int" or
"bool"), ``unit`` (SI; "1" = dimensionless), ``min``/``max`` (closed range; absent for bool) and a
one-line ``meaning``.  :func:`load_schema` turns it into ``{"group.key": Spec}`` in file order.
"""

from __future__ import annotations

import functools
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from ironbird.errors import InputError

SCHEMA_PATH = Path(__file__).with_name("schema.toml")
TYPES = ("float", "int", "bool")


def format_number(x) -> str:
    """Exact, compact text of a parameter value: ``repr`` for floats, ``str`` for ints, TOML bools."""
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, float):
        return repr(x)
    return str(x)


@dataclass(frozen=True)
class Spec:
    """One parameter of the schema.

    ``min``/``max`` are the closed allowed range in ``unit`` (None for bool parameters).
    """

    group: str
    key: str
    type: str
    unit: str
    min: float | int | None
    max: float | int | None
    meaning: str

    @property
    def name(self) -> str:
        """The full dotted key, e.g. ``"motor.resistance_ohm"``."""
        return f"{self.group}.{self.key}"

    def allowed(self) -> str:
        """The allowed values as text, e.g. ``"[0.0001, 100.0]"`` or ``"true or false"``."""
        if self.type == "bool":
            return "true or false"
        kind = "integer in " if self.type == "int" else ""
        return f"{kind}[{format_number(self.min)}, {format_number(self.max)}]"


def _parse_spec(source: str, group: str, key: str, table: dict) -> Spec:
    name = f"{group}.{key}"
    typ = table.get("type")
    if typ not in TYPES:
        raise InputError(source, name, "schema: bad type", value=typ, allowed=" | ".join(TYPES))
    unit = table.get("unit")
    meaning = table.get("meaning")
    if not isinstance(unit, str) or not isinstance(meaning, str):
        raise InputError(source, name, "schema: unit and meaning must be strings")
    lo, hi = table.get("min"), table.get("max")
    if typ == "bool":
        lo = hi = None
    else:
        for bound in (lo, hi):
            if isinstance(bound, bool) or not isinstance(bound, (int, float)) or not math.isfinite(bound):
                raise InputError(source, name, "schema: min and max must be finite numbers", value=bound)
        if lo > hi:
            raise InputError(source, name, "schema: min > max", value=(lo, hi))
        if typ == "float":
            lo, hi = float(lo), float(hi)
    return Spec(group, key, typ, unit, lo, hi, meaning)


def parse_schema(path: str | Path = SCHEMA_PATH) -> dict[str, Spec]:
    """Read a schema file into ``{"group.key": Spec}`` (file order).  Raises InputError if malformed."""
    source = str(path)
    with open(path, "rb") as fh:
        doc = tomllib.load(fh)
    specs: dict[str, Spec] = {}
    for group, keys in doc.items():
        if not isinstance(keys, dict):
            raise InputError(source, group, "schema: expected a table of parameters")
        for key, table in keys.items():
            if not isinstance(table, dict):
                raise InputError(source, f"{group}.{key}", "schema: expected a [group.key] table")
            spec = _parse_spec(source, group, key, table)
            specs[spec.name] = spec
    return specs


@functools.cache
def _shipped_schema() -> dict[str, Spec]:
    return parse_schema(SCHEMA_PATH)


def load_schema() -> dict[str, Spec]:
    """The shipped schema, ``{"group.key": Spec}`` in file order (a fresh dict; Specs are frozen)."""
    return dict(_shipped_schema())


def groups(schema: Mapping[str, Spec]) -> dict[str, list[str]]:
    """``{group: [key, ...]}`` in schema order."""
    out: dict[str, list[str]] = {}
    for spec in schema.values():
        out.setdefault(spec.group, []).append(spec.key)
    return out
