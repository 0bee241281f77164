"""The output of a simulation run: a time vector, named SI signals with units, and metadata.

``Results`` is a small immutable container.  Every signal is a 1-D float64 array with one sample per
entry of ``time_s`` and a unit string (SI, ``"1"`` for dimensionless).  ``metadata`` is a
JSON-serialisable dict (scenario, parameter set, level, step rate, version, status counts, ...) that
the writers in :mod:`ironbird.io` store next to the data.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Iterable, Mapping
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import ArrayLike

from ironbird.errors import close_match

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

TIME_NAME = "time_s"
TIME_UNIT = "s"

# Names and units end up in CSV headers ("name [unit]"), Parquet columns and MATLAB variables.
_BAD_NAME = re.compile(r"[\s,\[\]\"'#]")
_BAD_UNIT = re.compile(r"[\r\n,\[\]\"]")


def jsonable(obj: Any, *, finite: bool = True) -> Any:
    """``obj`` in JSON's types, for ``json.dumps``: dicts rebuilt (keys kept), lists, tuples, sets
    and NumPy arrays as lists, NumPy scalars as Python numbers and bools.  With ``finite`` NaN and
    +/-inf become None (strict JSON); without, they stay floats (``NaN``/``Infinity`` tokens).
    Anything else is returned as is (``json.dumps`` refuses what it cannot write)."""
    if isinstance(obj, dict):
        return {k: jsonable(v, finite=finite) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [jsonable(v, finite=finite) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist(), finite=finite)
    if isinstance(obj, np.generic):
        obj = obj.item()
    if finite and isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def json_text(obj: Any, *, finite: bool = True, indent: int | None = None) -> str:
    """The ``--json`` output of a command: ``obj`` through :func:`jsonable`, a dict with
    ``"ironbird_version"`` added first (every command's JSON names the version that made it)."""
    from ironbird._version import __version__

    if isinstance(obj, dict):
        obj = {"ironbird_version": __version__, **obj}
    return json.dumps(jsonable(obj, finite=finite), indent=indent)


def _readonly_f64(values: ArrayLike, what: str) -> np.ndarray:
    try:
        arr = np.array(values, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{what}: cannot convert to float64 ({exc})") from None
    if arr.ndim != 1:
        raise ValueError(f"{what}: must be 1-D, got shape {arr.shape}")
    arr.flags.writeable = False
    return arr


class Results:
    """Time vector plus named, unit-tagged signals of one simulation run."""

    __slots__ = ("_signals", "_time", "_units", "metadata")

    def __init__(
        self,
        time_s: ArrayLike,
        signals: Mapping[str, ArrayLike],
        units: Mapping[str, str],
        metadata: dict | None = None,
    ) -> None:
        time = _readonly_f64(time_s, f"Results: {TIME_NAME}")
        if not np.all(np.isfinite(time)):
            raise ValueError(f"Results: {TIME_NAME}: contains non-finite values")
        if time.size > 1 and not np.all(np.diff(time) > 0.0):
            raise ValueError(f"Results: {TIME_NAME}: must be strictly increasing")

        sigs: dict[str, np.ndarray] = {}
        for name, values in signals.items():
            if not isinstance(name, str) or not name or _BAD_NAME.search(name):
                raise ValueError(
                    f"Results: signal name {name!r} is invalid "
                    "(non-empty, no whitespace, commas, brackets, quotes or '#')"
                )
            if name == TIME_NAME:
                raise ValueError(f"Results: signal {name!r}: name is reserved for the time vector")
            arr = _readonly_f64(values, f"Results: signal {name!r}")
            if arr.shape != time.shape:
                raise ValueError(
                    f"Results: signal {name!r}: length {arr.size} does not match "
                    f"{TIME_NAME} length {time.size}"
                )
            sigs[name] = arr

        unit_map: dict[str, str] = {}
        for name in sigs:
            if name not in units:
                raise ValueError(
                    f"Results: signal {name!r}: no unit given "
                    "(use SI, e.g. 'm', 'rad/s', 'A', or '1' for dimensionless)"
                )
            unit = units[name]
            if not isinstance(unit, str) or not unit or _BAD_UNIT.search(unit):
                raise ValueError(
                    f"Results: signal {name!r}: invalid unit {unit!r} "
                    "(non-empty string without commas, brackets, quotes or newlines; "
                    "'1' for dimensionless)"
                )
            unit_map[name] = unit
        extra = [n for n in units if n not in sigs and n != TIME_NAME]
        if extra:
            raise ValueError(
                f"Results: unit given for unknown signal {extra[0]!r}" + _suggest(extra[0], sigs)
            )

        meta = dict(metadata) if metadata is not None else {}
        try:
            json.dumps(jsonable(meta, finite=False))
        except (TypeError, ValueError) as exc:
            raise ValueError(f"Results: metadata is not JSON-serialisable ({exc})") from None

        self._time = time
        self._signals = sigs
        self._units = unit_map
        self.metadata = meta

    # --- access -------------------------------------------------------------------------------
    @property
    def time_s(self) -> np.ndarray:
        """Sample times [s] (read-only float64 array, strictly increasing)."""
        return self._time

    @property
    def names(self) -> tuple[str, ...]:
        """Signal names in recording order (each carries its unit: :meth:`unit`)."""
        return tuple(self._signals)

    @property
    def units(self) -> dict[str, str]:
        """Copy of the name -> unit mapping (signals only, insertion order)."""
        return dict(self._units)

    def _check(self, name: str) -> None:
        if name not in self._signals:
            raise KeyError(f"unknown signal {name!r}" + _suggest(name, self._signals))

    def __getitem__(self, name: str) -> np.ndarray:
        self._check(name)
        return self._signals[name]

    def unit(self, name: str) -> str:
        """The SI unit of signal ``name`` (KeyError with a close match for an unknown name)."""
        self._check(name)
        return self._units[name]

    def __contains__(self, name: object) -> bool:
        return name in self._signals

    def __len__(self) -> int:
        return int(self._time.size)

    def __repr__(self) -> str:
        n = len(self._signals)
        shown = ", ".join(list(self._signals)[:4]) + (f", ... ({n - 4} more)" if n > 4 else "")
        rate = ""
        if self._time.size > 1 and self.duration_s > 0:
            rate = f" at {(self._time.size - 1) / self.duration_s:.6g} Hz"
        meta = self.metadata
        about = [
            f"{k} {meta[k]}" for k in ("scenario_name", "level") if isinstance(meta.get(k), (str, int, float))
        ]
        return (
            f"Results({len(self)} samples, {self.duration_s:g} s{rate}, {n} signals: {shown}"
            + (f"; {', '.join(about)}" if about else "")
            + ")"
        )

    @property
    def duration_s(self) -> float:
        """Recorded span [s]: last sample time minus first (0 for empty results)."""
        return float(self._time[-1] - self._time[0]) if self._time.size else 0.0

    def at(self, name: str, t_s: ArrayLike) -> float | np.ndarray:
        """Linear interpolation of signal ``name`` at time(s) ``t_s`` (within the recorded span)."""
        values = self[name]
        if self._time.size == 0:
            raise ValueError(f"signal {name!r}: results are empty")
        t = np.asarray(t_s, dtype=np.float64)
        t0, t1 = self._time[0], self._time[-1]
        if np.any(~np.isfinite(t)) or np.any(t < t0) or np.any(t > t1):
            raise ValueError(f"signal {name!r}: time {t_s!r} s outside recorded span [{t0:g}, {t1:g}] s")
        out = np.interp(t, self._time, values)
        return float(out) if out.ndim == 0 else out

    def final(self, name: str) -> float:
        """The last recorded value of signal ``name`` in its unit (ValueError if empty)."""
        values = self[name]
        if values.size == 0:
            raise ValueError(f"signal {name!r}: results are empty")
        return float(values[-1])

    # --- derived results ----------------------------------------------------------------------
    def select(self, names: Iterable[str]) -> Results:
        """New Results with only the signals ``names`` (a name or an iterable), same times,
        units and metadata."""
        names = [names] if isinstance(names, str) else list(names)
        return Results(
            self._time, {n: self[n] for n in names}, {n: self._units[n] for n in names}, self.metadata
        )

    def decimate(self, every: int) -> Results:
        """Keep every ``every``-th sample, starting with the first."""
        if isinstance(every, bool) or not isinstance(every, (int, np.integer)) or every < 1:
            raise ValueError(f"decimate: every must be a positive integer, got {every!r}")
        return Results(
            self._time[::every], {n: v[::every] for n, v in self._signals.items()}, self._units, self.metadata
        )

    def to_pandas(self) -> pd.DataFrame:
        """DataFrame with a ``time_s`` column then one column per signal; units in ``attrs``."""
        import pandas as pd

        df = pd.DataFrame({TIME_NAME: self._time, **self._signals})
        df.attrs["units"] = {TIME_NAME: TIME_UNIT, **self._units}
        df.attrs["metadata"] = self.metadata
        return df

    def plot(
        self,
        signals: Iterable[str] | str | None = None,
        path: str | os.PathLike[str] | None = None,
        title: str | None = None,
    ) -> Figure:
        """A matplotlib Figure of ``signals`` (default: the scenario's key signals, else the first
        4), one panel per unit; saved to ``path`` (.png, .svg, .pdf) only when given
        (:func:`ironbird.plots.plot_results`)."""
        from ironbird.plots import plot_results

        names = None if signals is None else ([signals] if isinstance(signals, str) else list(signals))
        return plot_results(self, path, names, title)

    def summary(self) -> dict:
        """``{name: {"min", "max", "final", "unit"}}`` (NaN-aware min/max)."""
        out = {}
        for name, v in self._signals.items():
            if v.size == 0 or np.all(np.isnan(v)):
                lo = hi = fin = float("nan")
            else:
                lo, hi, fin = float(np.nanmin(v)), float(np.nanmax(v)), float(v[-1])
            out[name] = {"min": lo, "max": hi, "final": fin, "unit": self._units[name]}
        return out


def _suggest(name: str, choices: Iterable[str]) -> str:
    match = close_match(name, choices) if isinstance(name, str) else None
    return f"; did you mean {match!r}?" if match else ""
