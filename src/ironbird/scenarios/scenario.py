"""Scenario files: parsing, validation, evaluation into the per-step input array.

The format is described in ``FORMAT.md`` next to this file and in the package docstring.  Everything
wrong in one file is collected and raised together as :class:`ironbird.errors.InputErrors`; a file
that cannot be read or parsed as TOML raises a single :class:`ironbird.errors.InputError`.
"""

from __future__ import annotations

import csv
import hashlib
import io
import math
import os
import types
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ironbird.config.fields import BAD, REQUIRED, Errors, Field, read_number, table_schema
from ironbird.config.toml import parse_toml
from ironbird.core import layout
from ironbird.errors import InputError, InputErrors, close_match
from ironbird.scenarios.signals import (
    INTERPOLATIONS,
    SIGNAL_KINDS,
    Chirp,
    Constant,
    Csv,
    Ramp,
    Signal,
    Sine,
    Step,
    Table,
)

if TYPE_CHECKING:
    from ironbird.params.paramset import ParameterSet

FORMAT_VERSION = 1
MAX_DURATION_S = 86400.0
BUILTIN_DIR = Path(__file__).resolve().with_name("builtin")

UNITS = dict(zip(layout.INPUT_NAMES, layout.INPUT_UNITS))

#: value of every input that a scenario does not drive
DEFAULTS = dict.fromkeys(layout.INPUT_NAMES, 0.0)
DEFAULTS.update(mode=float(layout.MODE_POSITION), brake_release=1.0, rotor_condition=float(layout.ROTOR_FREE))
DEFAULTS.update(getattr(layout, "INPUT_DEFAULTS", {}))

#: discrete inputs: the names accepted in place of their numeric values
CHOICES = {
    "mode": {"position": layout.MODE_POSITION, "speed": layout.MODE_SPEED, "current": layout.MODE_CURRENT},
    "rotor_condition": {
        "free": layout.ROTOR_FREE,
        "blocked": layout.ROTOR_BLOCKED,
        "imposed": layout.ROTOR_IMPOSED,
    },
    "brake_release": {"engaged": 0, "released": 1},
}
#: signal kinds that can drive a discrete input (the others would produce in-between values)
DISCRETE_KINDS = ("constant", "step", "table", "csv")

#: the whole input array (steps x inputs) of one run is bounded: a duration_s at a step rate that
#: would need more is refused with a clear error instead of a MemoryError (2**27 float64 = 1 GiB;
#: at 12 kHz, 745 s of the 15 inputs)
MAX_INPUT_VALUES = 2**27

TOP_LEVEL_KEYS = ("scenario", "initial", "inputs")
#: [scenario] keys
SCENARIO_FIELDS = {
    f.name: f
    for f in (
        Field("name", "str", meaning="scenario name (default: the file name without .toml)", default=None),
        Field(
            "description",
            "description",
            meaning="first line: a one-line summary",
            default="",
            schema={"type": "string"},
        ),
        Field(
            "duration_s",
            "float",
            "s",
            0.0,
            MAX_DURATION_S,
            "simulated time span [0, duration_s]",
            lo_open=True,
        ),
        Field(
            "key_signals",
            "key_signals",
            meaning="what a plot shows (free strings)",
            default=(),
            schema={"type": "array", "items": {"type": "string", "pattern": r"\S"}},
        ),
        Field(
            "format_version",
            "choice",
            choices=(FORMAT_VERSION,),
            default=FORMAT_VERSION,
            meaning="version of this file format",
        ),
    )
}
SCENARIO_KEYS = tuple(SCENARIO_FIELDS)
#: [initial] keys
INITIAL_CONDITIONS = {
    f.name: f
    for f in (
        Field(
            "rod_position_m",
            "float",
            "m",
            -2.0,
            2.0,
            "rod position at t = 0; the model starts at rest there, the surface follows through the "
            "linkage; inside the rod endstops of the parameter set it runs with",
            0.0,
        ),
    )
}

# --- signal fields ----------------------------------------------------------------------------------
_DURATION = object()  # default: the scenario duration
_INTERP = object()  # default: "previous" on discrete inputs, "linear" otherwise
_INPUT_DEFAULT = object()  # default: the driven input's DEFAULTS value (0; brake_release 1)

_NUMBER = {"type": "number"}
_VALUE = {"type": ["number", "string"]}
#: JSON Schema of each signal field type; the reader checks more (times inside the duration,
#: values inside the input's range, names of discrete values)
_FIELD_TYPES = {
    "time": ("s", {"type": "number", "minimum": 0}),
    "value": ("input unit", _VALUE),
    "amplitude": ("input unit", _NUMBER),
    "frequency": ("Hz", {"type": "number", "exclusiveMinimum": 0}),
    "phase": ("rad", {"type": "number", "minimum": -2 * math.pi, "maximum": 2 * math.pi}),
    "times": ("s", {"type": "array", "minItems": 1, "items": {"type": "number", "minimum": 0}}),
    "values": ("input unit", {"type": "array", "minItems": 1, "items": _VALUE}),
    "interpolation": ("1", {"enum": list(INTERPOLATIONS)}),
    "text": ("1", {"type": "string", "pattern": r"\S"}),
}


def _sf(name: str, ftype: str, default=REQUIRED, meaning: str = "") -> Field:
    unit, schema = _FIELD_TYPES[ftype]
    return Field(name, ftype, unit, meaning=meaning, default=default, schema=schema)


#: kind -> {field: Field}; Field.type is the signal field type (a key of _FIELD_TYPES)
SIGNAL_FIELDS = {
    kind: {f.name: f for f in fields}
    for kind, fields in {
        "constant": (_sf("value", "value"),),
        "step": (
            _sf("time_s", "time"),
            _sf("final", "value"),
            _sf("initial", "value", _INPUT_DEFAULT, "value before time_s (default: the input's default)"),
            _sf("end_time_s", "time", None, "back to initial here (default: never)"),
        ),
        "ramp": (
            _sf("start_s", "time"),
            _sf("end_s", "time"),
            _sf("final", "value"),
            _sf("initial", "value", _INPUT_DEFAULT, "value before start_s (default: the input's default)"),
        ),
        "sine": (
            _sf("amplitude", "amplitude"),
            _sf("frequency_hz", "frequency"),
            _sf("offset", "value", 0.0),
            _sf("phase_rad", "phase", 0.0),
            _sf("start_s", "time", 0.0),
            _sf("end_s", "time", _DURATION, "default: the scenario duration"),
        ),
        "chirp": (
            _sf("amplitude", "amplitude"),
            _sf("f0_hz", "frequency"),
            _sf("f1_hz", "frequency"),
            _sf("start_s", "time", 0.0),
            _sf("end_s", "time", _DURATION, "default: the scenario duration"),
            _sf("offset", "value", 0.0),
            _sf("phase_rad", "phase", 0.0),
        ),
        "table": (
            _sf("times_s", "times"),
            _sf("values", "values"),
            _sf(
                "interpolation",
                "interpolation",
                _INTERP,
                "default: previous on discrete inputs, linear otherwise",
            ),
        ),
        "csv": (
            _sf("file", "text", meaning="CSV file (relative to the scenario file)"),
            _sf("column", "text"),
            _sf("time_column", "text", "time_s"),
            _sf(
                "interpolation",
                "interpolation",
                _INTERP,
                "default: previous on discrete inputs, linear otherwise",
            ),
            _sf("sha256", "text", None, "digest of the CSV file (checked when given)"),
        ),
    }.items()
}
assert set(SIGNAL_FIELDS) == set(SIGNAL_KINDS)

_CHECK_RATE_HZ = 12000.0  # load-time range check: at least this dense ...
_CHECK_POINTS_PER_PERIOD = 32  # ... and this many points per period of the fastest sine/chirp
_CHECK_MAX_POINTS = 2_000_000


def _fmt_range(lo: float, hi: float) -> str:
    return f"[{lo:g}, {hi:g}]"


def _choices_text(name: str) -> str:
    return ", ".join(f"{k} ({v})" for k, v in CHOICES[name].items())


class _Ctx(Errors):
    """What the parser of one file knows: where it reads from, the duration, the errors so far."""

    def __init__(self, source: str, base_dir: Path | None):
        super().__init__(source)
        self.base_dir = base_dir
        self.duration: float | None = None

    # --- scalar readers; each returns BAD after recording an error ----------------------------
    def number(self, key: str, raw: Any, unit: str | None, allowed: str | None, what: str = "a number"):
        return read_number(self, key, raw, unit, allowed, what)

    def bounded(
        self, key: str, raw: Any, unit: str, lo: float, hi: float, allowed: str, problem: str = "out of range"
    ):
        x = self.number(key, raw, unit, allowed)
        if x is not BAD and not lo <= x <= hi:
            return self.err(key, problem, value=x, unit=unit, allowed=allowed)
        return x

    def text(self, key: str, raw: Any, allowed: str = "a non-empty string"):
        if not isinstance(raw, str) or not raw.strip():
            self.err(key, "must be a non-empty string", value=raw, allowed=allowed)
            return BAD
        return raw


# --- field readers: (ctx, key, raw, input name) -> value or BAD ----------------------------------
def _read_time(ctx: _Ctx, key: str, raw: Any, name: str):
    if ctx.duration is None:
        return ctx.bounded(key, raw, "s", 0.0, math.inf, ">= 0", "time before the scenario start")
    return ctx.bounded(
        key,
        raw,
        "s",
        0.0,
        ctx.duration,
        _fmt_range(0.0, ctx.duration),
        "time outside the scenario [0, duration_s]",
    )


def _read_value(ctx: _Ctx, key: str, raw: Any, name: str):
    unit = UNITS[name]
    if name in CHOICES:
        choices = CHOICES[name]
        allowed = _choices_text(name)
        if isinstance(raw, str):
            if raw in choices:
                return float(choices[raw])
            ctx.err(
                key,
                f"unknown {name} name",
                value=raw,
                allowed=allowed,
                suggestion=close_match(raw.lower(), choices),
            )
            return BAD
        x = ctx.number(key, raw, unit, allowed, what="a number or a name")
        if x is not BAD and x not in choices.values():
            ctx.err(key, f"not one of the {name} values", value=x, unit=unit, allowed=allowed)
            return BAD
        return x
    lo, hi = layout.INPUT_RANGES[name]
    return ctx.number(key, raw, unit, _fmt_range(lo, hi))


def _read_amplitude(ctx: _Ctx, key: str, raw: Any, name: str):
    lo, hi = layout.INPUT_RANGES[name]
    span = hi - lo
    return ctx.bounded(
        key,
        raw,
        UNITS[name],
        -span,
        span,
        _fmt_range(-span, span),
        "amplitude larger than the whole input range",
    )


def _read_frequency(ctx: _Ctx, key: str, raw: Any, name: str):
    x = ctx.number(key, raw, "Hz", "> 0")
    if x is not BAD and not x > 0.0:
        ctx.err(key, "frequency must be positive", value=x, unit="Hz", allowed="> 0")
        return BAD
    return x


def _read_phase(ctx: _Ctx, key: str, raw: Any, name: str):
    return ctx.bounded(key, raw, "rad", -2 * math.pi, 2 * math.pi, _fmt_range(-2 * math.pi, 2 * math.pi))


def _read_times(ctx: _Ctx, key: str, raw: Any, name: str):
    if not isinstance(raw, list) or not raw:
        ctx.err(
            key,
            "must be a non-empty array of times",
            value=raw,
            unit="s",
            allowed=_fmt_range(0.0, ctx.duration) if ctx.duration else ">= 0",
        )
        return BAD
    out, ok = [], True
    for i, item in enumerate(raw):
        t = _read_time(ctx, f"{key}[{i}]", item, name)
        if t is BAD:
            ok = False
            continue
        if out and t <= out[-1]:
            upper = f"{ctx.duration:g}]" if ctx.duration is not None else "inf)"
            ctx.err(
                f"{key}[{i}]",
                f"times must be strictly increasing ({key}[{i - 1}] = {out[-1]!r})",
                value=t,
                unit="s",
                allowed=f"({out[-1]:g}, {upper}",
            )
            ok = False
        out.append(t)
    return tuple(out) if ok else BAD


def _read_values(ctx: _Ctx, key: str, raw: Any, name: str):
    if not isinstance(raw, list) or not raw:
        ctx.err(key, "must be a non-empty array of values", value=raw, unit=UNITS[name])
        return BAD
    out = [_read_value(ctx, f"{key}[{i}]", item, name) for i, item in enumerate(raw)]
    return BAD if any(v is BAD for v in out) else tuple(out)


def _read_interpolation(ctx: _Ctx, key: str, raw: Any, name: str):
    if isinstance(raw, str) and raw in INTERPOLATIONS:
        return raw
    ctx.err(
        key,
        "unknown interpolation",
        value=raw,
        allowed=", ".join(INTERPOLATIONS),
        suggestion=close_match(raw, INTERPOLATIONS) if isinstance(raw, str) else None,
    )
    return BAD


def _read_text(ctx: _Ctx, key: str, raw: Any, name: str):
    return ctx.text(key, raw)


_READERS = {
    "time": _read_time,
    "value": _read_value,
    "amplitude": _read_amplitude,
    "frequency": _read_frequency,
    "phase": _read_phase,
    "times": _read_times,
    "values": _read_values,
    "interpolation": _read_interpolation,
    "text": _read_text,
}


def _allowed_for(ctx: _Ctx, ftype: str, name: str) -> tuple[str | None, str | None]:
    """(allowed text, unit) of a field type, for 'missing field' messages."""
    lo, hi = layout.INPUT_RANGES[name]
    if ftype in ("time", "times"):
        return (_fmt_range(0.0, ctx.duration) if ctx.duration is not None else ">= 0"), "s"
    if ftype in ("value", "values"):
        return (_choices_text(name), None) if name in CHOICES else (_fmt_range(lo, hi), UNITS[name])
    if ftype == "amplitude":
        return _fmt_range(lo - hi, hi - lo), UNITS[name]
    if ftype == "frequency":
        return "> 0", "Hz"
    if ftype == "phase":
        return _fmt_range(-2 * math.pi, 2 * math.pi), "rad"
    if ftype == "interpolation":
        return ", ".join(INTERPOLATIONS), None
    return "a non-empty string", None


# --- CSV ------------------------------------------------------------------------------------------
def _read_csv(ctx: _Ctx, key: str, f: dict, name: str):
    """Read ``f["column"]`` against ``f["time_column"]`` of ``f["file"]``; (times, values, path,
    sha256) or BAD."""
    path = Path(os.path.expanduser(f["file"]))
    if not path.is_absolute() and ctx.base_dir is not None:
        path = ctx.base_dir / path
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        ctx.err(f"{key}.file", f"CSV file not found: {path}", value=f["file"])
        return BAD
    except OSError as e:
        ctx.err(f"{key}.file", f"cannot read CSV file {path}: {e.strerror or e}", value=f["file"])
        return BAD
    digest = hashlib.sha256(data).hexdigest()
    if f["sha256"] is not None and f["sha256"].lower() != digest:
        ctx.err(
            f"{key}.sha256",
            f"CSV file {path} has changed since the digest was recorded",
            value=f["sha256"],
            allowed=digest,
        )
        return BAD
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        ctx.err(f"{key}.file", f"CSV file {path} is not UTF-8 text ({e.reason})", value=f["file"])
        return BAD
    reader = csv.reader(io.StringIO(text))
    header = None
    rows: list[tuple[int, list[str]]] = []
    for row in reader:
        if not row or all(not c.strip() for c in row) or row[0].lstrip().startswith("#"):
            continue
        if header is None:
            header = [c.strip() for c in row]
        else:
            rows.append((reader.line_num, row))
    if header is None:
        ctx.err(f"{key}.file", f"CSV file {path} is empty (no header row)", value=f["file"])
        return BAD
    cols = {}
    for field in ("time_column", "column"):
        col = f[field]
        if col not in header:
            ctx.err(
                f"{key}.{field}",
                f"no such column in CSV file {path}",
                value=col,
                allowed=", ".join(header),
                suggestion=close_match(col, header),
            )
        else:
            cols[field] = header.index(col)
    if len(cols) < 2:
        return BAD
    if not rows:
        ctx.err(f"{key}.file", f"CSV file {path} has a header but no data rows", value=f["file"])
        return BAD
    parsed = {}
    for field, j in cols.items():
        unit = "s" if field == "time_column" else UNITS[name]
        vals = np.empty(len(rows))
        for k, (line, row) in enumerate(rows):
            cell = row[j].strip() if j < len(row) else ""
            try:
                v = float(cell)
            except ValueError:
                v = math.nan
                problem = f"{path} line {line}: not a number in column {f[field]!r}"
            else:
                problem = f"{path} line {line}: non-finite value in column {f[field]!r}"
            if not math.isfinite(v):
                ctx.err(f"{key}.{field}", problem, value=cell, unit=unit, allowed="finite numbers")
                return BAD
            vals[k] = v
        parsed[field] = vals
    times, values = parsed["time_column"], parsed["column"]
    bad = np.nonzero(np.diff(times) <= 0.0)[0]
    if bad.size:
        k = int(bad[0]) + 1
        ctx.err(
            f"{key}.time_column",
            f"{path} line {rows[k][0]}: times in column {f['time_column']!r} must be strictly "
            f"increasing (previous {times[k - 1]!r})",
            value=float(times[k]),
            unit="s",
            allowed=f"> {times[k - 1]:g}",
        )
        return BAD
    return tuple(times.tolist()), tuple(values.tolist()), str(path), digest


# --- one signal component -------------------------------------------------------------------------
def _parse_signal(ctx: _Ctx, key: str, raw: dict, name: str) -> Signal | None:
    kind = raw.get("kind", REQUIRED)
    kinds = ", ".join(SIGNAL_KINDS)
    if kind is REQUIRED:
        ctx.err(f"{key}.kind", "missing field 'kind'", allowed=kinds)
        return None
    if not isinstance(kind, str) or kind not in SIGNAL_KINDS:
        ctx.err(
            f"{key}.kind",
            "unknown signal kind",
            value=kind,
            allowed=kinds,
            suggestion=close_match(kind, SIGNAL_KINDS) if isinstance(kind, str) else None,
        )
        return None
    if name in CHOICES and kind not in DISCRETE_KINDS:
        ctx.err(
            f"{key}.kind",
            f"a '{kind}' signal cannot drive the discrete input {name!r}",
            value=kind,
            allowed=", ".join(DISCRETE_KINDS),
        )
        return None
    fields = SIGNAL_FIELDS[kind]
    ok = True
    for field in raw:
        if field != "kind" and field not in fields:
            ctx.err(
                f"{key}.{field}",
                f"unknown field of a '{kind}' signal",
                allowed=", ".join(["kind", *fields]),
                suggestion=close_match(field, fields),
            )
            ok = False
    f: dict[str, Any] = {}
    for field, spec in fields.items():
        ftype, default = spec.type, spec.default
        if field in raw:
            value = _READERS[ftype](ctx, f"{key}.{field}", raw[field], name)
        elif default is REQUIRED:
            allowed, unit = _allowed_for(ctx, ftype, name)
            ctx.err(
                f"{key}.{field}", f"missing required field of a '{kind}' signal", unit=unit, allowed=allowed
            )
            value = BAD
        elif default is _DURATION:
            value = ctx.duration if ctx.duration is not None else math.inf
        elif default is _INTERP:
            value = "previous" if name in CHOICES else "linear"
        elif default is _INPUT_DEFAULT:
            value = DEFAULTS[name]
        else:
            value = default
        if value is BAD:
            ok = False
        f[field] = value
    if not ok:
        return None

    def after(later: str, earlier: str) -> bool:
        if f[later] is not None and not f[later] > f[earlier]:
            upper = f"{ctx.duration:g}]" if ctx.duration is not None else "inf)"
            ctx.err(
                f"{key}.{later}",
                f"must be after {earlier} = {f[earlier]!r} s",
                value=f[later],
                unit="s",
                allowed=f"({f[earlier]:g}, {upper}",
            )
            return False
        return True

    if kind == "constant":
        return Constant(f["value"])
    if kind == "step":
        return (
            Step(f["time_s"], f["final"], f["initial"], f["end_time_s"])
            if after("end_time_s", "time_s")
            else None
        )
    if kind == "ramp":
        return Ramp(f["start_s"], f["end_s"], f["final"], f["initial"]) if after("end_s", "start_s") else None
    if kind == "sine":
        return (
            Sine(f["amplitude"], f["frequency_hz"], f["offset"], f["phase_rad"], f["start_s"], f["end_s"])
            if after("end_s", "start_s")
            else None
        )
    if kind == "chirp":
        return (
            Chirp(
                f["amplitude"], f["f0_hz"], f["f1_hz"], f["start_s"], f["end_s"], f["offset"], f["phase_rad"]
            )
            if after("end_s", "start_s")
            else None
        )
    if kind == "table":
        if len(f["values"]) != len(f["times_s"]):
            ctx.err(
                f"{key}.values",
                f"{len(f['values'])} values for {len(f['times_s'])} times",
                value=len(f["values"]),
                allowed=f"{len(f['times_s'])} values (one per time)",
            )
            return None
        return Table(f["times_s"], f["values"], f["interpolation"])
    # csv
    got = _read_csv(ctx, key, f, name)
    if got is BAD:
        return None
    times, values, path, digest = got
    return Csv(f["file"], f["column"], f["time_column"], f["interpolation"], path, digest, times, values)


# --- generated-value checks -----------------------------------------------------------------------
def check_values(source: str, name: str, t: np.ndarray, v: np.ndarray) -> InputError | None:
    """The error for the worst value of input ``name`` outside its range (or, for a discrete input,
    not one of its values), or None when all of ``v`` is acceptable."""
    lo, hi = layout.INPUT_RANGES[name]
    unit = UNITS[name]
    inside = (v >= lo) & (v <= hi)
    if not inside.all():
        excess = np.where(np.isnan(v), np.inf, np.maximum(lo - v, v - hi))
        k = int(np.argmax(excess))
        return InputError(
            source,
            f"inputs.{name}",
            f"generated value out of range at t = {t[k]:.6g} s",
            value=float(v[k]),
            unit=unit,
            allowed=_fmt_range(lo, hi),
        )
    if name in CHOICES:
        valid = np.isin(v, np.array(sorted(set(CHOICES[name].values())), dtype=np.float64))
        if not valid.all():
            k = int(np.argmin(valid))
            return InputError(
                source,
                f"inputs.{name}",
                f"generated value at t = {t[k]:.6g} s is not one of the {name} "
                "values (summed components or a table with interpolation other than "
                "'previous'?)",
                value=float(v[k]),
                unit=unit,
                allowed=_choices_text(name),
            )
    return None


def _check_grid(duration: float, components: tuple[Signal, ...]) -> np.ndarray:
    """Times on which the load-time range check evaluates an input: every breakpoint and a point
    one third into every interval, and a dense grid when there are oscillating components (exact for
    piecewise signals)."""
    fmax = max(c.max_frequency_hz() for c in components)
    parts = [np.array([0.0, duration])]
    parts += [np.asarray(c.breakpoints(), dtype=np.float64) for c in components]
    if fmax > 0.0:
        dt = min(1.0 / _CHECK_RATE_HZ, 1.0 / (_CHECK_POINTS_PER_PERIOD * fmax))
        n = min(int(math.ceil(duration / dt)) + 1, _CHECK_MAX_POINTS)
        parts.append(np.linspace(0.0, duration, n))
    t = np.unique(np.concatenate(parts))
    t = t[(t >= 0.0) & (t <= duration)]
    # one third into every interval: a linear or smooth segment between two different discrete
    # values (0..2, so differing by 1 or 2) is not at an allowed value there
    return np.sort(np.concatenate([t, t[:-1] + (t[1:] - t[:-1]) / 3.0]))


def _evaluate(components: tuple[Signal, ...], t: np.ndarray) -> np.ndarray:
    total = components[0].evaluate(t).astype(np.float64, copy=True)
    for c in components[1:]:
        total += c.evaluate(t)
    return total


# --- the scenario ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Scenario:
    """A validated scenario: what is commanded and imposed over ``[0, duration_s]``.

    Build it with :func:`load_scenario`, :func:`parse_scenario` or :meth:`from_dict`, which
    validate; the constructor does not.  ``signals`` maps each input the scenario drives to its
    components (summed); every other input keeps its :data:`DEFAULTS` value.  ``initial`` holds
    every initial condition of :data:`INITIAL_CONDITIONS`, defaults filled in.
    """

    name: str
    description: str
    duration_s: float
    key_signals: tuple[str, ...]
    initial: Mapping[str, float]
    source: str
    signals: Mapping[str, tuple[Signal, ...]]

    @property
    def summary(self) -> str:
        """The first line of the description (a one-line summary for listings)."""
        for line in self.description.splitlines():
            if line.strip():
                return line.strip()
        return ""

    def n_steps(self, step_rate_hz: float) -> int:
        """``round(duration_s * step_rate_hz)``, the number of rows of :meth:`inputs`."""
        allowed = f">= {0.5 / self.duration_s:g} (at least one step in {self.duration_s:g} s)"
        if (
            isinstance(step_rate_hz, bool)
            or not isinstance(step_rate_hz, (int, float, np.number))
            or not math.isfinite(step_rate_hz)
            or step_rate_hz <= 0
        ):
            raise InputError(
                self.source,
                "step_rate_hz",
                "must be a positive finite number",
                value=step_rate_hz,
                unit="Hz",
                allowed=allowed,
            )
        n = int(round(self.duration_s * float(step_rate_hz)))
        if n < 1:
            raise InputError(
                self.source,
                "step_rate_hz",
                "too low for the scenario duration",
                value=step_rate_hz,
                unit="Hz",
                allowed=allowed,
            )
        if n * layout.N_INPUTS > MAX_INPUT_VALUES:
            longest = MAX_INPUT_VALUES // layout.N_INPUTS / float(step_rate_hz)
            raise InputError(
                self.source,
                "scenario.duration_s",
                f"at {float(step_rate_hz):g} Hz, {n} steps x {layout.N_INPUTS} inputs "
                f"would need {n * layout.N_INPUTS} input values; one run holds at most "
                f"{MAX_INPUT_VALUES} ({MAX_INPUT_VALUES * 8 // 2**20} MiB): shorten "
                "or split the scenario",
                value=self.duration_s,
                unit="s",
                allowed=f"(0, {longest:.6g}]",
            )
        return n

    def check_params(self, params: ParameterSet) -> None:
        """Raise InputError when the scenario cannot run with ``params`` (a ParameterSet): the
        input array at its step rate must fit :data:`MAX_INPUT_VALUES` (:meth:`n_steps`) and the
        initial rod position must suit it (:meth:`check_initial`)."""
        self.n_steps(params["controller.step_rate_hz"])
        self.check_initial(params)

    def check_initial(self, params: ParameterSet) -> None:
        """Raise InputError unless the initial rod position lies inside the rod endstops of
        ``params`` (which the parameter rules keep inside the linkage range)."""
        x0 = self.initial.get("rod_position_m", 0.0)
        lo, hi = params["endstops.rod_min_m"], params["endstops.rod_max_m"]
        if not lo <= x0 <= hi:
            raise InputError(
                self.source,
                "initial.rod_position_m",
                f"outside the rod endstops of the parameter set {params.source} "
                "(endstops.rod_min_m, endstops.rod_max_m)",
                value=x0,
                unit="m",
                allowed=f"[{lo!r}, {hi!r}]",
            )

    def times(self, step_rate_hz: float) -> np.ndarray:
        """``t_k = k / step_rate_hz`` for ``k = 0 .. n_steps - 1``."""
        return np.arange(self.n_steps(step_rate_hz), dtype=np.float64) / float(step_rate_hz)

    def signal(self, name: str, t: np.ndarray) -> np.ndarray:
        """Input ``name`` (a ``core.layout.INPUTS`` name) at the times ``t``, unchecked."""
        if name not in UNITS:
            raise InputError(
                self.source,
                name,
                "unknown input",
                allowed=", ".join(UNITS),
                suggestion=close_match(name, UNITS),
            )
        t = np.asarray(t, dtype=np.float64)
        comps = self.signals.get(name)
        if not comps:
            return np.full(t.shape, DEFAULTS[name], dtype=np.float64)
        return _evaluate(comps, t)

    def inputs_at(self, t: np.ndarray) -> np.ndarray:
        """The input rows at the 1-D times ``t``: shape ``(len(t), layout.N_INPUTS)``, float64,
        C-contiguous.  Raises InputErrors when a generated value leaves its range."""
        t = np.ascontiguousarray(t, dtype=np.float64).reshape(-1)
        out = np.empty((t.size, layout.N_INPUTS), dtype=np.float64)
        errors = []
        for i, name in enumerate(layout.INPUT_NAMES):
            out[:, i] = v = self.signal(name, t)
            if name in self.signals:
                e = check_values(self.source, name, t, v)
                if e is not None:
                    errors.append(e)
        if errors:
            raise InputErrors(errors)
        return out

    def inputs(self, step_rate_hz: float) -> np.ndarray:
        """Row ``k`` holds the inputs at ``t_k = k / step_rate_hz``; ``n_steps =
        round(duration_s * step_rate_hz)`` rows, ``layout.N_INPUTS`` columns (``layout.INPUTS``
        order), float64, C-contiguous."""
        return self.inputs_at(self.times(step_rate_hz))

    def to_dict(self) -> dict:
        """Plain (JSON/TOML-ready) form for metadata; :meth:`from_dict` reads it back."""
        inputs = {}
        for name, comps in self.signals.items():
            dicts = [c.to_dict() for c in comps]
            inputs[name] = dicts[0] if len(dicts) == 1 else dicts
        return {
            "scenario": {
                "name": self.name,
                "description": self.description,
                "duration_s": self.duration_s,
                "key_signals": list(self.key_signals),
                "format_version": FORMAT_VERSION,
            },
            "initial": dict(self.initial),
            "inputs": inputs,
            "source": self.source,
        }

    @classmethod
    def from_dict(cls, data: Mapping, source: str | None = None) -> Scenario:
        """Rebuild (and revalidate) a scenario from :meth:`to_dict` output or a parsed TOML dict."""
        data = dict(data)
        stored = data.pop("source", None)
        return parse_scenario(data, source or (str(stored) if stored else "<dict>"))


def parse_scenario(
    data: Mapping, source: str, base_dir: Path | None = None, default_name: str | None = None
) -> Scenario:
    """Validate a parsed scenario document (the dict ``tomllib`` returns) into a :class:`Scenario`.

    ``source`` names the document in error messages; relative CSV paths resolve against
    ``base_dir``; ``default_name`` is used when ``[scenario]`` has no ``name``.
    """
    ctx = _Ctx(source, base_dir)
    for k in data:
        if k not in TOP_LEVEL_KEYS:
            ctx.err(
                k,
                "unknown top-level table",
                allowed=", ".join(TOP_LEVEL_KEYS),
                suggestion=close_match(k, TOP_LEVEL_KEYS),
            )

    # [scenario]
    head = data.get("scenario")
    name, description, duration, key_signals = default_name, "", None, ()
    if head is None:
        ctx.err("scenario", "missing [scenario] table", allowed=", ".join(SCENARIO_KEYS))
        head = {}
    elif not isinstance(head, dict):
        ctx.err("scenario", "must be a table", value=head, allowed=", ".join(SCENARIO_KEYS))
        head = {}
    ctx.unknown_keys("scenario", head, SCENARIO_KEYS)
    if "format_version" in head and (
        isinstance(head["format_version"], bool) or head["format_version"] != FORMAT_VERSION
    ):
        ctx.err(
            "scenario.format_version",
            "unsupported format version",
            value=head["format_version"],
            allowed=str(FORMAT_VERSION),
        )
    if "name" in head:
        got = SCENARIO_FIELDS["name"].read(ctx, "scenario.name", head["name"])
        name = None if got is BAD else got.strip()
    elif name is None:
        ctx.err("scenario.name", "missing required key", allowed=SCENARIO_FIELDS["name"].allowed())
    if "description" in head:
        if isinstance(head["description"], str):
            description = head["description"].strip()
        else:
            ctx.err("scenario.description", "must be a string", value=head["description"])
    allowed_d = SCENARIO_FIELDS["duration_s"].allowed()
    if "duration_s" not in head:
        ctx.err("scenario.duration_s", "missing required key", unit="s", allowed=allowed_d)
    else:
        d = ctx.number("scenario.duration_s", head["duration_s"], "s", allowed_d)
        if d is not BAD:
            if 0.0 < d <= MAX_DURATION_S:
                duration = ctx.duration = d
            else:
                ctx.err(
                    "scenario.duration_s",
                    "duration must be positive" if d <= 0 else "duration too long",
                    value=d,
                    unit="s",
                    allowed=allowed_d,
                )
    if "key_signals" in head:
        ks = head["key_signals"]
        if not isinstance(ks, list) or not all(isinstance(s, str) and s.strip() for s in ks):
            ctx.err("scenario.key_signals", "must be an array of non-empty strings", value=ks)
        else:
            key_signals = tuple(s.strip() for s in ks)

    # [initial]
    initial = {k: f.default for k, f in INITIAL_CONDITIONS.items()}
    raw_initial = data.get("initial", {})
    if not isinstance(raw_initial, dict):
        ctx.err("initial", "must be a table", value=raw_initial, allowed=", ".join(INITIAL_CONDITIONS))
        raw_initial = {}
    for k, raw in raw_initial.items():
        if k not in INITIAL_CONDITIONS:
            ctx.err(
                f"initial.{k}",
                "unknown initial condition",
                allowed=", ".join(INITIAL_CONDITIONS),
                suggestion=close_match(k, INITIAL_CONDITIONS),
            )
            continue
        x = INITIAL_CONDITIONS[k].read(ctx, f"initial.{k}", raw)
        if x is not BAD:
            initial[k] = x

    # [inputs]
    signals: dict[str, tuple[Signal, ...]] = {}
    raw_inputs = data.get("inputs", {})
    if not isinstance(raw_inputs, dict):
        ctx.err(
            "inputs",
            "must be a table of input signals",
            value=raw_inputs,
            allowed=", ".join(layout.INPUT_NAMES),
        )
        raw_inputs = {}
    for input_name, raw in raw_inputs.items():
        key = f"inputs.{input_name}"
        if input_name not in UNITS:
            ctx.err(
                key,
                "unknown input",
                allowed=", ".join(layout.INPUT_NAMES),
                suggestion=close_match(input_name, layout.INPUT_NAMES),
            )
            continue
        if isinstance(raw, dict):
            items = [(key, raw)]
        elif isinstance(raw, list) and raw and all(isinstance(r, dict) for r in raw):
            items = [(f"{key}[{i}]", r) for i, r in enumerate(raw)]
        elif isinstance(raw, (int, float, str)) and not isinstance(raw, list):
            items = None
        else:
            ctx.err(
                key,
                "must be a signal table, a non-empty array of signal tables (summed) or a constant",
                value=raw,
                allowed="kind = " + " | ".join(SIGNAL_KINDS),
            )
            continue
        if items is None:  # shorthand: input = <number or name>
            v = _read_value(ctx, key, raw, input_name)
            comps = None if v is BAD else (Constant(v),)
        else:
            parsed = [_parse_signal(ctx, k, r, input_name) for k, r in items]
            comps = None if any(p is None for p in parsed) else tuple(parsed)
        if comps is None:
            continue
        signals[input_name] = comps
        if duration is not None:
            t = _check_grid(duration, comps)
            e = check_values(source, input_name, t, _evaluate(comps, t))
            if e is not None:
                ctx.errors.append(e)

    if ctx.errors:  # always InputErrors, even for one problem
        raise InputErrors(ctx.errors)
    return Scenario(
        name=name,
        description=description,
        duration_s=duration,
        key_signals=key_signals,
        initial=types.MappingProxyType(initial),
        source=source,
        signals=types.MappingProxyType(signals),
    )


# --- loading --------------------------------------------------------------------------------------
def _load_file(path: Path, source: str) -> Scenario:
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise InputError(
            source,
            "(file)",
            "scenario file not found",
            value=str(path),
            allowed="an existing .toml file or a built-in name (" + ", ".join(builtin_names()) + ")",
        ) from None
    except OSError as e:
        raise InputError(
            source, "(file)", f"cannot read the scenario file: {e.strerror or e}", value=str(path)
        ) from None
    return parse_scenario(
        parse_toml(raw, source), source, base_dir=path.resolve().parent, default_name=path.stem
    )


def builtin_names() -> list[str]:
    """Names of the scenarios shipped in ``ironbird/scenarios/builtin`` (sorted)."""
    return sorted(p.stem for p in BUILTIN_DIR.glob("*.toml"))


def load_scenario(name_or_path: str | os.PathLike) -> Scenario:
    """A built-in scenario by name (also ``"builtin:<name>"``), or a scenario ``.toml`` file.

    A plain string that is a built-in name selects the built-in; anything else is a path.
    """
    names = builtin_names()
    if not isinstance(name_or_path, os.PathLike):
        if not isinstance(name_or_path, str):
            raise InputError(
                "scenario",
                "name",
                "must be a built-in name or a path",
                value=name_or_path,
                allowed=", ".join(names),
            )
        s = name_or_path.strip()
        bare = s[len("builtin:") :] if s.startswith("builtin:") else s
        if bare in names:
            return _load_file(BUILTIN_DIR / f"{bare}.toml", f"builtin:{bare}")
        looks_like_path = s.endswith(".toml") or os.sep in s or "/" in s or Path(s).exists()
        if s.startswith("builtin:") or not looks_like_path:
            raise InputError(
                "scenario",
                "name",
                "neither a built-in scenario nor a .toml file",
                value=s,
                allowed=", ".join(names) + " or a path to a .toml file",
                suggestion=close_match(bare, names),
            )
    path = Path(name_or_path).expanduser()
    return _load_file(path, str(path))


def describe_builtins() -> list[tuple[str, float, str]]:
    """``(name, duration_s, summary)`` of every built-in scenario, in :func:`builtin_names` order,
    for listings: the summary is the one-line first line of the description
    (``Scenario.summary``); ``load_scenario(name).description`` has the full text."""
    out = []
    for n in builtin_names():
        sc = load_scenario(n)
        out.append((n, sc.duration_s, sc.summary))
    return out


def json_schema() -> dict:
    """JSON Schema (draft 2020-12 body) of a scenario file.  The loader checks more: times inside
    the duration, generated values inside each input's range, CSV files and columns."""
    kinds = []
    for kind, fields in SIGNAL_FIELDS.items():
        table = table_schema(
            [Field("kind", "choice", choices=(kind,), meaning=f"a '{kind}' signal"), *fields.values()]
        )
        table["properties"]["kind"] = {"const": kind}
        kinds.append(table)
    signal = {"$ref": "#/$defs/signal"}
    inputs = {
        name: {"$ref": "#/$defs/input", "description": f"{text} [{unit}]"}
        for name, unit, text in layout.INPUTS
    }
    return {
        "$defs": {
            "signal": {"oneOf": kinds},
            "input": {"anyOf": [_VALUE, signal, {"type": "array", "minItems": 1, "items": signal}]},
        },
        "type": "object",
        "additionalProperties": False,
        "required": ["scenario"],
        "description": "ironbird scenario: what is commanded and imposed over [0, duration_s]",
        "properties": {
            "scenario": table_schema(SCENARIO_FIELDS),
            "initial": table_schema(INITIAL_CONDITIONS, "initial conditions"),
            "inputs": {
                "type": "object",
                "properties": inputs,
                "additionalProperties": False,
                "description": "one signal (or constant, or array of summed signals) per input",
            },
        },
    }
