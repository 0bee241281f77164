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

The checks themselves live in :mod:`ironbird.params.checks`; this module reads files.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from pathlib import Path

from ironbird.config import toml as tomlfile
from ironbird.config.fields import Errors
from ironbird.errors import InputError, close_match, cut
from ironbird.params.checks import check_flat, merge_overrides, suggest, unknown_parameter
from ironbird.params.paramset import ParameterSet
from ironbird.params.schema import Spec, groups, load_schema

REFERENCE_PATH = Path(__file__).with_name("sets") / "reference.toml"
REFERENCE_SOURCE = "reference"  # ParameterSet.source of the shipped set


def read_toml(path: str | Path) -> dict:
    """The parsed TOML document; InputError for a missing/unreadable file or a syntax error."""
    return tomlfile.read_toml(path, "parameter")


def flatten(doc: Mapping, source: str, schema: Mapping[str, Spec]) -> tuple[dict, list[InputError]]:
    """``{"group.key": raw value}`` of a nested document, and the errors of its structure
    (unknown group, a group that is not a table, a value outside any group)."""
    by_group = groups(schema)
    flat: dict = {}
    errors = Errors(source)
    for group, table in doc.items():
        if group not in by_group:
            if isinstance(table, dict):
                errors.err(
                    group,
                    f"unknown parameter group [{cut(group)}]",
                    allowed=", ".join(by_group),
                    suggestion=close_match(group, by_group),
                )
            else:
                err = unknown_parameter(source, group, table, suggest("", group, schema), "", schema)
                errors.err(
                    group,
                    err.problem.replace("unknown parameter", "unknown parameter outside any [group] table"),
                    value=table,
                    unit=err.unit,
                    allowed=err.allowed,
                    suggestion=err.suggestion,
                )
            continue
        if not isinstance(table, dict):
            errors.err(group, f"must be a table [{group}] of parameters", value=table)
            continue
        for key, value in table.items():
            flat[f"{group}.{key}"] = value
    return flat, errors.errors


def load_params(path: str | os.PathLike[str] | None = None, overrides: Iterable[str] = ()) -> ParameterSet:
    """Read, override and validate a parameter set.

    ``path`` None means the shipped reference set (``source == "reference"``).  ``overrides`` are
    ``"group.key=value"`` strings (the CLI's ``--set``).  Raises InputError / InputErrors naming
    file, key, value, unit and allowed range of every problem found.
    """
    file_path = REFERENCE_PATH if path is None else Path(path)
    source = str(file_path)
    schema = load_schema()
    errors = Errors(source)
    flat, structure_errors = flatten(read_toml(file_path), source, schema)
    errors.extend(structure_errors)
    values, value_errors = check_flat(flat, source, schema)
    errors.extend(value_errors)
    values, applied = merge_overrides(values, source, (), overrides, errors.errors)
    errors.raise_if_any()
    return ParameterSet._trusted(values, REFERENCE_SOURCE if path is None else source, applied)
