"""The parameter schema: what every parameter is, its type, SI unit and allowed closed range.

``schema.toml`` holds one table per parameter, ``[group.key]``, with ``type`` ("float", "int" or
"bool"), ``unit`` (SI; "1" = dimensionless), ``min``/``max`` (closed range; absent for bool) and a
one-line ``meaning``.  :func:`load_schema` turns it into ``{"group.key": Spec}`` in file order,
each a :class:`ironbird.config.fields.Field`; :func:`json_schema` is the JSON Schema of a
parameter file (every group and key required, nothing else allowed).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from pathlib import Path

from ironbird.config.fields import Field, format_number, table_schema  # noqa: F401 (re-export)
from ironbird.config.toml import read_toml
from ironbird.errors import InputError

SCHEMA_PATH = Path(__file__).with_name("schema.toml")
TYPES = ("float", "int", "bool")


Spec = Field  # a parameter's field: name "group.key", type float/int/bool, SI unit, closed range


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
    return Field(name, typ, unit, lo, hi, meaning)


def parse_schema(path: str | Path = SCHEMA_PATH) -> dict[str, Spec]:
    """Read a schema file into ``{"group.key": Spec}`` (file order).  Raises InputError if malformed."""
    source = str(path)
    doc = read_toml(path, "parameter schema")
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


def json_schema() -> dict:
    """JSON Schema (draft 2020-12 body) of a complete parameter file: ``[group]`` tables of keys."""
    by_group: dict[str, list[Field]] = {}
    for spec in _shipped_schema().values():
        by_group.setdefault(spec.group, []).append(spec)
    props = {}
    for group, specs in by_group.items():
        table = table_schema([Field(s.key, s.type, s.unit, s.min, s.max, s.meaning) for s in specs])
        props[group] = table
    return {
        "type": "object",
        "properties": props,
        "required": list(props),
        "additionalProperties": False,
        "description": "ironbird parameter set: every group and parameter of the schema, SI units",
    }
