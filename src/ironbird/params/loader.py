"""Reading and validating parameter files and ``--set group.key=value`` overrides.

:func:`load_params` reads a TOML parameter file (or the shipped reference set), applies overrides
and checks everything; all problems found are raised together (one :class:`InputError`, or
:class:`InputErrors` when there are several).  Rules:

* the file must be complete: every schema parameter present, no unknown group or key (a close match
  is suggested, including the right ``group.key`` for a key put in the wrong group);
* types follow the schema: an int is fine for a float key, a float is not fine for an int key,
  bool is never a number, strings are never numbers; NaN and inf are rejected;
* every value lies in its closed schema range, and the combination passes
  :func:`ironbird.params.checks.check_consistency`;
* the file is checked on its own (an override does not hide a file error); overrides are parsed
  to the schema type (bool: ``true``/``false``; int: integral) and the merged set is checked again.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path

from ironbird.config import toml as tomlfile
from ironbird.errors import InputError, InputErrors, close_match
from ironbird.params.checks import check_consistency, check_value
from ironbird.params.paramset import ParameterSet
from ironbird.params.schema import Spec, groups, load_schema

REFERENCE_PATH = Path(__file__).with_name("sets") / "reference.toml"
REFERENCE_SOURCE = "reference"  # ParameterSet.source of the shipped set


def raise_all(errors: list[InputError]) -> None:
    """Raise the collected errors (nothing when the list is empty)."""
    if len(errors) == 1:
        raise errors[0]
    if errors:
        raise InputErrors(errors)


def suggest(group: str, key: str, schema: Mapping[str, Spec]) -> str | None:
    """Best guess for an unknown ``group.key``: a key of the same group, else a dotted key elsewhere."""
    by_group = groups(schema)
    elsewhere = [f"{g}.{key}" for g, keys in by_group.items() if key in keys and g != group]
    if elsewhere:  # right key, wrong group
        return elsewhere[0]
    if group in by_group:
        hit = close_match(key, by_group[group])
        if hit:
            return hit
    bare = {s.key: s.name for s in schema.values()}
    hit = close_match(key, bare)
    if hit:
        return bare[hit]
    return close_match(f"{group}.{key}", schema)


def _unknown(source: str, name: str, value, hint: str | None, group: str,
             schema: Mapping[str, Spec]) -> InputError:
    """Unknown-key error; with a suggestion, it also shows the suggested key's unit and range."""
    spec = schema.get(hint if hint and "." in hint else f"{group}.{hint}") if hint else None
    if spec is None:
        return InputError(source, name, "unknown parameter", value=value, suggestion=hint)
    return InputError(source, name, f"unknown parameter (range shown is that of {spec.name})",
                      value=value, unit=spec.unit, allowed=spec.allowed(), suggestion=hint)


def read_toml(path: str | Path) -> dict:
    """The parsed TOML document; InputError for a missing/unreadable file or a syntax error."""
    return tomlfile.read_toml(path, "parameter")


def flatten(doc: Mapping, source: str, schema: Mapping[str, Spec]) -> tuple[dict, list[InputError]]:
    """``{"group.key": raw value}`` of a nested document, and the errors of its structure
    (unknown group, a group that is not a table, a value outside any group)."""
    by_group = groups(schema)
    flat: dict = {}
    errors: list[InputError] = []
    for group, table in doc.items():
        if group not in by_group:
            if isinstance(table, dict):
                errors.append(InputError(source, group, f"unknown parameter group [{group}]",
                                         allowed=", ".join(by_group), suggestion=close_match(group, by_group)))
            else:
                err = _unknown(source, group, table, suggest("", group, schema), "", schema)
                err.problem = err.problem.replace("unknown parameter", "unknown parameter outside any [group] table")
                errors.append(InputError(source, group, err.problem, value=table, unit=err.unit,
                                         allowed=err.allowed, suggestion=err.suggestion))
            continue
        if not isinstance(table, dict):
            errors.append(InputError(source, group, f"must be a table [{group}] of parameters", value=table))
            continue
        for key, value in table.items():
            flat[f"{group}.{key}"] = value
    return flat, errors


def check_flat(flat: Mapping, source: str, schema: Mapping[str, Spec]) -> tuple[dict, list[InputError]]:
    """Valid values of a flat mapping and the errors of the rest (unknown, missing, type, range)."""
    values: dict = {}
    errors: list[InputError] = []
    for name, raw in flat.items():
        spec = schema.get(name)
        if spec is None:
            group, _, key = str(name).partition(".")
            errors.append(_unknown(source, str(name), raw, suggest(group, key, schema), group, schema))
            continue
        try:
            values[name] = check_value(spec, raw, source)
        except InputError as err:
            errors.append(err)
    present = {str(n).partition(".")[0] for n in flat}
    for group, keys in groups(schema).items():
        if group not in present:
            errors.append(InputError(source, group, f"missing table [{group}] and its parameter(s): "
                                     + ", ".join(keys)))
            continue
        for key in keys:
            spec = schema[f"{group}.{key}"]
            if spec.name not in flat:
                errors.append(InputError(source, spec.name, "missing parameter", unit=spec.unit,
                                         allowed=spec.allowed()))
    return values, errors


def validate_flat(values: Mapping, source: str = "<memory>") -> dict:
    """A complete flat ``{"group.key": value}`` mapping, checked and coerced; raises InputError(s)."""
    schema = load_schema()
    checked, errors = check_flat(values, source, schema)
    errors += check_consistency(checked, schema, source)
    raise_all(errors)
    return checked


def _parse_text(spec: Spec, text: str, source: str):
    """Override text -> typed value (not yet range-checked)."""
    def bad(problem: str):
        return InputError(source, spec.name, problem, value=text, unit=spec.unit, allowed=spec.allowed())

    if spec.type == "bool":
        if text.lower() in ("true", "false"):
            return text.lower() == "true"
        raise bad("must be true or false")
    if spec.type == "int":
        try:
            return int(text)
        except ValueError:
            pass
        try:
            number = float(text)
        except ValueError:
            raise bad("must be an integer") from None
        if number.is_integer():
            return int(number)
        raise bad("must be an integer")
    try:
        return float(text)
    except ValueError:
        raise bad("must be a number") from None


def parse_override(text: str, schema: Mapping[str, Spec] | None = None) -> tuple[str, object]:
    """``"motor.resistance_ohm=0.4"`` -> ``("motor.resistance_ohm", 0.4)``, checked; raises InputError.

    The error source is ``"--set <text>"``.
    """
    schema = load_schema() if schema is None else schema
    source = f"--set {text}"
    name, eq, value_text = str(text).partition("=")
    name, value_text = name.strip(), value_text.strip()
    if not eq or not name:
        raise InputError(source, name or "(none)", "malformed override, expected GROUP.KEY=VALUE",
                         allowed="e.g. motor.resistance_ohm=0.4")
    spec = schema.get(name)
    if spec is None:
        group, dot, key = name.partition(".")
        hint = suggest(group, key, schema) if dot else suggest("", name, schema)
        if hint is not None and "." not in hint:
            hint = f"{group}.{hint}"
        raise _unknown(source, name, value_text, hint, group, schema)
    return name, check_value(spec, _parse_text(spec, value_text, source), source)


def _merge(values: dict, source: str, base: tuple[str, ...], overrides: Iterable[str],
           errors: list[InputError]) -> tuple[dict, tuple[str, ...]]:
    """Apply overrides to ``values`` (in place), check the result, append every problem to ``errors``."""
    schema = load_schema()
    applied = list(base)
    origins: dict[str, str] = {}
    for text in overrides:
        try:
            name, value = parse_override(text, schema)
        except InputError as err:
            errors.append(err)
            continue
        values[name] = value
        origins[name] = f"--set {text}"
        applied.append(str(text))
    errors += check_consistency(values, schema, source, origins)
    return values, tuple(applied)


def load_params(path: str | os.PathLike[str] | None = None, overrides: Iterable[str] = ()) -> ParameterSet:
    """Read, override and validate a parameter set.

    ``path`` None means the shipped reference set (``source == "reference"``).  ``overrides`` are
    ``"group.key=value"`` strings (the CLI's ``--set``).  Raises InputError / InputErrors naming
    file, key, value, unit and allowed range of every problem found.
    """
    file_path = REFERENCE_PATH if path is None else Path(path)
    source = str(file_path)
    schema = load_schema()
    flat, errors = flatten(read_toml(file_path), source, schema)
    values, value_errors = check_flat(flat, source, schema)
    errors += value_errors
    values, applied = _merge(values, source, (), overrides, errors)
    raise_all(errors)
    return ParameterSet._trusted(values, REFERENCE_SOURCE if path is None else source, applied)


def apply_overrides(ps: ParameterSet, overrides: Iterable[str]) -> ParameterSet:
    """``ps`` with more overrides applied (see :meth:`ParameterSet.with_overrides`)."""
    errors: list[InputError] = []
    values, applied = _merge(ps.values, ps.source, ps.overrides, overrides, errors)
    raise_all(errors)
    return ParameterSet._trusted(values, ps.source, applied)
