"""Signal generators of the scenario format.

Each generator is an immutable, already validated spec (built by :mod:`ironbird.scenarios.scenario`
from a TOML table) with one job: ``evaluate(t)`` returns the signal at the times ``t`` (a float64
array, seconds from the scenario start), vectorised with NumPy.  Windows are half-open: a step is at
``final`` from ``time_s`` inclusive, a pulse is back at ``initial`` from ``end_time_s`` inclusive, a
sine/chirp is active on ``[start_s, end_s)``.

``breakpoints()`` lists the instants where a piecewise signal changes slope or jumps and
``max_frequency_hz()`` its highest frequency; the loader uses both to choose the check grid on which
generated values are compared against ``core.layout.INPUT_RANGES``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

#: how a table (or CSV) is evaluated between its points; all hold the end values outside the table.
INTERPOLATIONS = ("linear", "previous", "smooth")


def interpolate(t: np.ndarray, times: np.ndarray, values: np.ndarray, interpolation: str) -> np.ndarray:
    """Evaluate the table ``(times, values)`` at ``t``, holding the end values outside it.

    ``linear``: piecewise linear.  ``previous``: zero-order hold, each value holds from its time
    (inclusive) to the next.  ``smooth``: raised-cosine blend between neighbouring points (C1, zero
    slope at every point, never leaves the range of its two end points).
    """
    t = np.asarray(t, dtype=np.float64)
    if len(times) == 1:
        return np.full(t.shape, values[0], dtype=np.float64)
    if interpolation == "linear":
        return np.interp(t, times, values)
    idx = np.searchsorted(times, t, side="right") - 1
    if interpolation == "previous":
        return values[np.clip(idx, 0, len(values) - 1)]
    if interpolation == "smooth":
        i = np.clip(idx, 0, len(times) - 2)
        t0, t1 = times[i], times[i + 1]
        u = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
        s = 0.5 - 0.5 * np.cos(np.pi * u)
        return values[i] + (values[i + 1] - values[i]) * s
    raise ValueError(f"unknown interpolation {interpolation!r}")


def _window(t: np.ndarray, start: float, end: float) -> np.ndarray:
    return (t >= start) & (t < end)


@dataclass(frozen=True)
class Constant:
    """``value`` at all times."""

    kind: ClassVar[str] = "constant"
    value: float

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        return np.full(np.shape(t), self.value, dtype=np.float64)

    def breakpoints(self) -> tuple[float, ...]:
        return ()

    def max_frequency_hz(self) -> float:
        return 0.0

    def to_dict(self) -> dict:
        return {"kind": self.kind, "value": self.value}


@dataclass(frozen=True)
class Step:
    """``initial`` before ``time_s``, ``final`` from ``time_s``; back to ``initial`` from
    ``end_time_s`` when given (a pulse)."""

    kind: ClassVar[str] = "step"
    time_s: float
    final: float
    initial: float = 0.0
    end_time_s: float | None = None

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        on = t >= self.time_s
        if self.end_time_s is not None:
            on &= t < self.end_time_s
        return np.where(on, self.final, self.initial).astype(np.float64, copy=False)

    def breakpoints(self) -> tuple[float, ...]:
        return (self.time_s,) if self.end_time_s is None else (self.time_s, self.end_time_s)

    def max_frequency_hz(self) -> float:
        return 0.0

    def to_dict(self) -> dict:
        d = {"kind": self.kind, "time_s": self.time_s, "initial": self.initial, "final": self.final}
        if self.end_time_s is not None:
            d["end_time_s"] = self.end_time_s
        return d


@dataclass(frozen=True)
class Ramp:
    """``initial`` until ``start_s``, linear to ``final`` at ``end_s``, then ``final``."""

    kind: ClassVar[str] = "ramp"
    start_s: float
    end_s: float
    final: float
    initial: float = 0.0

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        return np.interp(
            np.asarray(t, dtype=np.float64), (self.start_s, self.end_s), (self.initial, self.final)
        )

    def breakpoints(self) -> tuple[float, ...]:
        return (self.start_s, self.end_s)

    def max_frequency_hz(self) -> float:
        return 0.0

    def to_dict(self) -> dict:
        return {
            "kind": self.kind,
            "start_s": self.start_s,
            "end_s": self.end_s,
            "initial": self.initial,
            "final": self.final,
        }


@dataclass(frozen=True)
class Sine:
    """``offset + amplitude*sin(2*pi*frequency_hz*(t - start_s) + phase_rad)`` on
    ``[start_s, end_s)``, ``offset`` outside."""

    kind: ClassVar[str] = "sine"
    amplitude: float
    frequency_hz: float
    offset: float = 0.0
    phase_rad: float = 0.0
    start_s: float = 0.0
    end_s: float = math.inf

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        wave = self.amplitude * np.sin(2.0 * np.pi * self.frequency_hz * (t - self.start_s) + self.phase_rad)
        return np.where(_window(t, self.start_s, self.end_s), self.offset + wave, self.offset)

    def breakpoints(self) -> tuple[float, ...]:
        return (self.start_s, self.end_s)

    def max_frequency_hz(self) -> float:
        return self.frequency_hz

    def to_dict(self) -> dict:
        return {
            "kind": self.kind,
            "amplitude": self.amplitude,
            "frequency_hz": self.frequency_hz,
            "offset": self.offset,
            "phase_rad": self.phase_rad,
            "start_s": self.start_s,
            "end_s": self.end_s,
        }


@dataclass(frozen=True)
class Chirp:
    """Linear frequency sweep from ``f0_hz`` at ``start_s`` to ``f1_hz`` at ``end_s``:
    ``offset + amplitude*sin(phase_rad + 2*pi*(f0*tau + (f1 - f0)*tau**2/(2*T)))`` with
    ``tau = t - start_s``, ``T = end_s - start_s``, on ``[start_s, end_s)``; ``offset`` outside."""

    kind: ClassVar[str] = "chirp"
    amplitude: float
    f0_hz: float
    f1_hz: float
    start_s: float
    end_s: float
    offset: float = 0.0
    phase_rad: float = 0.0

    def phase(self, t: np.ndarray) -> np.ndarray:
        tau = np.asarray(t, dtype=np.float64) - self.start_s
        rate = (self.f1_hz - self.f0_hz) / (self.end_s - self.start_s)
        return self.phase_rad + 2.0 * np.pi * (self.f0_hz * tau + 0.5 * rate * tau * tau)

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=np.float64)
        wave = self.amplitude * np.sin(self.phase(t))
        return np.where(_window(t, self.start_s, self.end_s), self.offset + wave, self.offset)

    def breakpoints(self) -> tuple[float, ...]:
        return (self.start_s, self.end_s)

    def max_frequency_hz(self) -> float:
        return max(self.f0_hz, self.f1_hz)

    def to_dict(self) -> dict:
        return {
            "kind": self.kind,
            "amplitude": self.amplitude,
            "f0_hz": self.f0_hz,
            "f1_hz": self.f1_hz,
            "start_s": self.start_s,
            "end_s": self.end_s,
            "offset": self.offset,
            "phase_rad": self.phase_rad,
        }


class _Tabulated:
    """Points ``(times_s[i], values[i])`` joined by ``interpolation`` (the evaluation that
    :class:`Table` and :class:`Csv` share); end values held."""

    times_s: tuple[float, ...]
    values: tuple[float, ...]
    interpolation: str

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        return interpolate(
            t,
            np.asarray(self.times_s, dtype=np.float64),
            np.asarray(self.values, dtype=np.float64),
            self.interpolation,
        )

    def breakpoints(self) -> tuple[float, ...]:
        return self.times_s

    def max_frequency_hz(self) -> float:
        return 0.0


@dataclass(frozen=True)
class Table(_Tabulated):
    """Points ``(times_s[i], values[i])`` joined by ``interpolation``; end values held."""

    kind: ClassVar[str] = "table"
    times_s: tuple[float, ...]
    values: tuple[float, ...]
    interpolation: str = "linear"

    def to_dict(self) -> dict:
        return {
            "kind": self.kind,
            "times_s": list(self.times_s),
            "values": list(self.values),
            "interpolation": self.interpolation,
        }


@dataclass(frozen=True)
class Csv(_Tabulated):
    """A column of a CSV file against its time column, evaluated like a :class:`Table`.

    ``file`` is as written in the scenario; ``path`` is where it was read (resolved against the
    scenario file's directory) and ``sha256`` the digest of its bytes, for provenance.
    """

    kind: ClassVar[str] = "csv"
    file: str
    column: str
    time_column: str
    interpolation: str
    path: str
    sha256: str
    times_s: tuple[float, ...]
    values: tuple[float, ...]

    def to_dict(self) -> dict:
        # the resolved path, so that the stored dict can be loaded again from anywhere
        return {
            "kind": self.kind,
            "file": self.path,
            "column": self.column,
            "time_column": self.time_column,
            "interpolation": self.interpolation,
            "sha256": self.sha256,
        }


Signal = Constant | Step | Ramp | Sine | Chirp | Table | Csv
SIGNAL_KINDS = {cls.kind: cls for cls in (Constant, Step, Ramp, Sine, Chirp, Table, Csv)}
