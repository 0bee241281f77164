"""Parameter layer: schema, validated parameter sets, overrides, and the paper's Table 2.

Public API::

    load_schema() -> dict[str, Spec]                      # "group.key" -> Spec (type, unit, range)
    load_params(path=None, overrides=()) -> ParameterSet  # None: shipped reference set
    ParameterSet                                          # ps["motor.resistance_ohm"], .unit(), .group(), ...
    REFERENCE_PATH                                        # path of the shipped reference.toml
    format_params(ps) -> str                              # `ironbird params show`
    check_file(path) -> str                               # `ironbird params check FILE`
    table2_rows(ps, tau_position_s) -> list[dict]         # Table 2 of the paper

All values are SI.  Bad input raises :class:`ironbird.errors.InputError` (one problem) or
:class:`ironbird.errors.InputErrors` (several), naming source, key, value, unit and allowed range.
"""

from ironbird.params.checks import parse_override
from ironbird.params.dynamics import table2_rows
from ironbird.params.loader import REFERENCE_PATH, load_params
from ironbird.params.paramset import ParameterSet
from ironbird.params.report import check_file, format_params
from ironbird.params.schema import Spec, load_schema

__all__ = [
    "REFERENCE_PATH",
    "ParameterSet",
    "Spec",
    "check_file",
    "format_params",
    "load_params",
    "load_schema",
    "parse_override",
    "table2_rows",
]
