"""ParameterSet: a validated, read-only set of every schema parameter, and its TOML text.

Values are SI, keyed ``"group.key"`` (``ps["motor.resistance_ohm"]``, ohm).  A ParameterSet is
only ever built from values that passed every check of :mod:`ironbird.params.checks`; changing a
value means making a new set with :meth:`ParameterSet.with_overrides`.
"""

from __future__ import annotations

from collections.abc import ItemsView, Iterable, Iterator, Mapping
from typing import Any

from ironbird.config.fields import Errors
from ironbird.errors import close_match
from ironbird.params.checks import merge_overrides, validate_flat
from ironbird.params.schema import Spec, format_number, load_schema


class ParameterSet:
    """A complete, valid parameter set.

    Attributes: ``source`` (file path string, or ``"reference"`` for the shipped set),
    ``values`` (a fresh ``{"group.key": value}`` dict on each access; editing it changes nothing),
    ``overrides`` (tuple of the ``"group.key=value"`` strings applied on top of ``source``).
    """

    __slots__ = ("_overrides", "_schema", "_source", "_values")

    def __init__(
        self, values: Mapping[str, object], source: str = "<memory>", overrides: Iterable[str] = ()
    ) -> None:
        """Validate ``values`` (flat ``"group.key"`` mapping, every key) like a file; raise InputError(s)."""
        checked = validate_flat(values, source)
        self._setup(checked, source, tuple(overrides))

    @classmethod
    def _trusted(cls, values: dict[str, Any], source: str, overrides: tuple[str, ...]) -> ParameterSet:
        """Wrap values that the loader has already validated (no second pass)."""
        obj = cls.__new__(cls)
        obj._setup(values, source, overrides)
        return obj

    def _setup(self, values: dict[str, Any], source: str, overrides: tuple[str, ...]) -> None:
        schema = load_schema()
        self._schema = schema
        self._values = {k: values[k] for k in schema}  # schema order
        self._source = str(source)
        self._overrides = tuple(overrides)

    # --- read access ------------------------------------------------------------------------------
    @property
    def source(self) -> str:
        """Where the values came from: the file path, or a label such as ``reference``."""
        return self._source

    @property
    def values(self) -> dict[str, Any]:
        """A copy of every value, ``{"group.key": value}`` in SI units."""
        return dict(self._values)

    @property
    def overrides(self) -> tuple[str, ...]:
        """The ``group.key=value`` overrides applied on top of the source, in order."""
        return self._overrides

    def __getitem__(self, key: str) -> Any:
        try:
            return self._values[key]
        except KeyError:
            hint = close_match(key, self._values)
            raise KeyError(
                f"unknown parameter {key!r}" + (f"; did you mean {hint!r}?" if hint else "")
            ) from None

    def __contains__(self, key: object) -> bool:
        return key in self._values

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def get(self, key: str, default: Any = None) -> Any:
        """The value of ``"group.key"``, or ``default`` when the set has no such key."""
        return self._values.get(key, default)

    def items(self) -> ItemsView[str, Any]:
        """``("group.key", value)`` pairs in schema order."""
        return self._values.items()

    def spec(self, key: str) -> Spec:
        """The schema entry of ``key``."""
        self[key]  # KeyError with a suggestion when unknown
        return self._schema[key]

    def unit(self, key: str) -> str:
        """SI unit of ``key`` ("1" = dimensionless)."""
        return self.spec(key).unit

    def meaning(self, key: str) -> str:
        """The one-line meaning of ``key`` from the schema (what ``ironbird params show`` prints)."""
        return self.spec(key).meaning

    def group_names(self) -> list[str]:
        """The component groups (``supply``, ``inverter``, ``motor``, ...) in schema order."""
        return list(dict.fromkeys(s.group for s in self._schema.values()))

    def group(self, name: str) -> dict[str, Any]:
        """``{key: value}`` of one component group, e.g. ``ps.group("motor")["pole_pairs"]``."""
        out = {s.key: self._values[k] for k, s in self._schema.items() if s.group == name}
        if not out:
            hint = close_match(name, self.group_names())
            raise KeyError(
                f"unknown parameter group {name!r}" + (f"; did you mean {hint!r}?" if hint else "")
            )
        return out

    def to_nested(self) -> dict[str, dict[str, Any]]:
        """``{group: {key: value}}``, the nesting of a TOML parameter file."""
        return {g: self.group(g) for g in self.group_names()}

    # --- derived sets -------------------------------------------------------------------------------
    def with_overrides(self, overrides: Iterable[str]) -> ParameterSet:
        """A new set with ``"group.key=value"`` overrides applied (validated; raises InputError(s))."""
        errors = Errors(self._source)
        values, applied = merge_overrides(
            self.values, self._source, self._overrides, overrides, errors.errors
        )
        errors.raise_if_any()
        return ParameterSet._trusted(values, self._source, applied)

    def to_toml(self) -> str:
        """TOML text that :func:`ironbird.params.load_params` reads back to identical values."""
        lines = [
            "# ironbird parameter set, written by ParameterSet.to_toml()",
            f"# source: {_one_line(self._source)}",
        ]
        for text in self._overrides:
            lines.append(f"# override: {_one_line(text)}")
        lines.append("# units are SI; each line: key = value  # unit; meaning")
        for g, keys in self.to_nested().items():
            lines += ["", f"[{g}]"]
            for key, value in keys.items():
                spec = self._schema[f"{g}.{key}"]
                lines.append(f"{key} = {format_number(value)}  # {spec.unit}; {_one_line(spec.meaning)}")
        return "\n".join(lines) + "\n"

    # --- comparison / display --------------------------------------------------------------------------
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ParameterSet):
            return NotImplemented
        return self._values == other._values

    def __hash__(self) -> int:
        return hash(tuple(self._values.items()))

    def __repr__(self) -> str:
        extra = f", overrides={list(self._overrides)!r}" if self._overrides else ""
        return f"ParameterSet(source={self._source!r}, {len(self._values)} parameters{extra})"


def _one_line(text: str) -> str:
    return " ".join(str(text).split())
