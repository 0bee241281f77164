"""``simulate``: a whole scenario on the real-time model, inside compiled code, -> ``Results``."""

from __future__ import annotations

import math
import os
import time
from collections.abc import Iterable, Iterator
from typing import TYPE_CHECKING

import numpy as np

from ironbird._version import __version__
from ironbird.core import layout as L
from ironbird.sim.coefficients import lever_arm_fit
from ironbird.sim.model import Model

if TYPE_CHECKING:
    from ironbird.params import ParameterSet
    from ironbird.results import Results
    from ironbird.scenarios import Scenario


def energy_balance(
    e_dc: float, losses: float, stored_start: float, stored_end: float, load_work: float, dc_throughput: float
) -> float:
    """Relative closing error of E_dc = losses + delta(stored) + W_load, over the DC throughput."""
    residual = e_dc - (losses + (stored_end - stored_start) + load_work)
    return abs(residual) / max(dc_throughput, 1e-12)


def simulate(
    scenario: str | os.PathLike[str] | Scenario,
    params: ParameterSet | str | os.PathLike[str] | None = None,
    level: str = "full",
    overrides: Iterable[str] = (),
) -> Results:
    """Run a scenario (name, path or Scenario) on the real-time model; returns Results."""
    from ironbird.params import load_params
    from ironbird.results import Results
    from ironbird.scenarios import Scenario, load_scenario

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if params is None or isinstance(params, (str, bytes)) or hasattr(params, "__fspath__"):
        params = load_params(params, overrides)
    elif overrides:
        params = params.with_overrides(list(overrides))
    scenario.check_params(params)  # InputError before any compilation or allocation
    model = Model(params, level, rod_position_m=float(scenario.initial.get("rod_position_m", 0.0)))
    inputs = scenario.inputs(model.step_rate_hz)
    for name, value in model.level.fault_inputs:  # V15-V22: the level's fault, held on
        inputs[:, L.INPUT_NAMES.index(name)] = value
    stored0 = model.stored_energy()
    t0 = time.perf_counter()
    out = model.run(inputs)
    wall = time.perf_counter() - t0
    n = inputs.shape[0]
    dt = 1.0 / model.step_rate_hz
    breakdown = model.energy_breakdown()
    stored1 = model.stored_energy()
    losses = sum(v for k, v in breakdown.items() if k not in ("e_dc", "e_load"))
    balance = energy_balance(
        breakdown["e_dc"],
        losses,
        stored0,
        stored1,
        breakdown["e_load"],
        float(np.sum(np.abs(out[:, L.Y_PDC])) * dt),
    )
    signals = {name: out[:, i] for i, name in enumerate(L.OUTPUT_NAMES)}
    units = dict(zip(L.OUTPUT_NAMES, L.OUTPUT_UNITS))
    for i, (name, unit) in enumerate(zip(L.INPUT_NAMES, L.INPUT_UNITS)):
        signals["input_" + name] = inputs[:, i]
        units["input_" + name] = unit
    metadata = _run_metadata(scenario, params, model, level)
    metadata.update(
        steps=n,
        status_counts=model.status_counts(),
        energy_j={**breakdown, "stored_start": stored0, "stored_end": stored1},
        energy_balance_relative_error=balance,
        wall_s=wall,
    )
    return Results(np.arange(n) * dt, signals, units, metadata)


def _run_metadata(scenario: Scenario, params: ParameterSet, model: Model, level: str) -> dict:
    """The metadata of a run known before it starts (the rest is added when it ends)."""
    fit = lever_arm_fit(params)
    return {
        "scenario": scenario.to_dict(),
        "scenario_name": scenario.name,
        "key_signals": list(scenario.key_signals),
        "level": model.level.name,
        "level_requested": level,
        "version": model.level.version,
        "states": len(model.level.states),
        "state_names": list(model.level.states),
        "step_rate_hz": model.step_rate_hz,
        "parameters": params.to_nested(),
        "parameter_source": str(params.source),
        "parameter_overrides": list(params.overrides),
        "lever_arm_fit": {
            "max_relative_error": fit.max_relative_error,
            "rms_error_m": fit.rms_error_m,
            "ratio": fit.lever_arm_ratio,
        },
        "ironbird_version": __version__,
    }


# ---- long runs in bounded memory ---------------------------------------------------------------------
#: simulated seconds per chunk of a streamed run (one compiled call, one input block of 15 columns)
CHUNK_S = 1.0
#: the campaigns' default anti-alias filter order (Butterworth, cutoff 0.4 x the record rate)
ANTI_ALIAS_ORDER = 4


def recordable_signals() -> dict[str, str]:
    """Name -> unit of every signal a streamed run can record: the outputs, then ``input_<name>``
    for each input (the names and units of :func:`simulate`'s Results)."""
    units = dict(zip(L.OUTPUT_NAMES, L.OUTPUT_UNITS))
    units.update({"input_" + n: u for n, u in zip(L.INPUT_NAMES, L.INPUT_UNITS)})
    return units


def _discrete_signals() -> set[str]:
    from ironbird.core import catalog as C

    out = {s.name for s in C.OUTPUTS if s.kind != "continuous"}
    out |= {"input_" + s.name for s in C.INPUTS if s.kind != "continuous"}
    return out


def check_signals(signals: Iterable[str] | None) -> list[str]:
    """The signal names of a streamed run (None: every recordable signal); InputError names an
    unknown one with a close match."""
    from ironbird.errors import InputError, close_match

    units = recordable_signals()
    if signals is None:
        return list(units)
    names = [signals] if isinstance(signals, str) else list(signals)
    if not names:
        raise InputError("--signals", "signals", "no signal named", allowed=", ".join(units))
    for name in names:
        if name not in units:
            raise InputError(
                "--signals",
                "signals",
                "unknown signal",
                value=name,
                allowed=", ".join(units),
                suggestion=close_match(name, units),
            )
    return list(dict.fromkeys(names))


def record_decimation(record_rate_hz: float | None, step_rate_hz: float) -> int:
    """Steps per record: 1 for None (the full step rate); else the record rate must divide the
    step rate (InputError naming ``--record-rate`` otherwise)."""
    from ironbird.errors import InputError

    if record_rate_hz is None:
        return 1
    try:
        from ironbird.sim.recording import decimation

        return decimation(float(record_rate_hz), step_rate_hz)
    except (TypeError, ValueError):
        divisors = [step_rate_hz / k for k in (1, 2, 3, 4, 6, 12, 24, 120)]
        raise InputError(
            "--record-rate",
            "record_rate_hz",
            f"must divide the step rate {step_rate_hz:g} Hz",
            value=record_rate_hz,
            unit="Hz",
            allowed=f"{step_rate_hz:g}/k for a whole k >= 1, e.g. " + ", ".join(f"{d:g}" for d in divisors),
        ) from None


class Stream:
    """A run of the real-time model handed back in chunks: iterate it for :class:`Results` chunks
    (consecutive, each ``chunk_s`` of simulated time, signals filtered and decimated to the record
    rate); :attr:`metadata` is complete once the iteration has ended (status counts, energies and
    their balance, wall time).  Memory holds one chunk whatever the duration.  Build it with
    :func:`simulate_stream`; a Stream runs once.
    """

    def __init__(
        self,
        scenario: Scenario,
        params: ParameterSet,
        level: str,
        signals: list[str],
        record_rate_hz: float | None,
        anti_alias_order: int,
        chunk_s: float,
    ) -> None:
        from ironbird.sim.recording import anti_alias_sos

        self.scenario = scenario
        self.params = params
        scenario.check_initial(params)
        self.model = model = Model(
            params, level, rod_position_m=float(scenario.initial.get("rod_position_m", 0.0))
        )
        rate = model.step_rate_hz
        self.n_dec = record_decimation(record_rate_hz, rate)
        self.record_rate_hz = rate / self.n_dec
        self.steps = int(round(scenario.duration_s * rate))
        if self.steps < 1:
            raise ValueError(
                f"{scenario.source}: scenario.duration_s {scenario.duration_s!r} s is under one step"
            )
        if not (isinstance(chunk_s, (int, float)) and math.isfinite(chunk_s) and chunk_s > 0):
            raise ValueError(f"chunk_s: {chunk_s!r} s; allowed: a positive number of seconds")
        # chunks are whole records long, so every chunk starts on the record grid
        self.chunk_steps = max(1, int(round(chunk_s * self.record_rate_hz))) * self.n_dec
        order = anti_alias_order if self.n_dec > 1 else 0
        self.anti_alias_order = order
        self.sos = anti_alias_sos(order, self.record_rate_hz, rate)
        self.signals = signals
        all_units = recordable_signals()
        self.units = {n: all_units[n] for n in signals}
        index = {n: i for i, n in enumerate(L.OUTPUT_NAMES)}
        index.update({"input_" + n: L.N_OUTPUTS + i for i, n in enumerate(L.INPUT_NAMES)})
        discrete = _discrete_signals()
        self._sig = np.array([index[n] for n in signals], dtype=np.int64)
        self._flt = np.array([0 if n in discrete else 1 for n in signals], dtype=np.int64)
        self._z = np.zeros((len(signals), self.sos.shape[0], 2))
        self._st = np.zeros(1, dtype=np.int64)
        self._acc = np.zeros(1)
        self.metadata = _run_metadata(scenario, params, model, level)
        self.metadata.update(
            record_rate_hz=self.record_rate_hz,
            record_decimation=self.n_dec,
            anti_alias={
                "filter": "butterworth" if order else "none",
                "order": order,
                "cutoff_hz": 0.4 * self.record_rate_hz if order else None,
                "initial_state": "steady state at the first step's value",
            },
            chunk_steps=self.chunk_steps,
            complete=False,
        )
        self.steps_done = 0
        self._started = False

    @property
    def records(self) -> int:
        """Number of records the whole run gives: ceil(steps / n_dec)."""
        return -(-self.steps // self.n_dec)

    def __repr__(self) -> str:
        return (
            f"Stream({self.scenario.name!r}, level {self.model.level.name}, {self.scenario.duration_s:g} s, "
            f"{len(self.signals)} signals at {self.record_rate_hz:g} Hz, "
            f"{self.steps_done}/{self.steps} steps run)"
        )

    def __iter__(self) -> Iterator[Results]:
        from ironbird.core.drivers.stream import record_chunk
        from ironbird.results import Results

        if self._started:
            raise RuntimeError("a Stream runs once: call simulate_stream() again for another run")
        self._started = True
        m = self.model
        rate = float(m.step_rate_hz)
        dt = 1.0 / rate
        faults = [(L.INPUT_NAMES.index(name), value) for name, value in m.level.fault_inputs]
        stored0 = m.stored_energy()
        wall = 0.0
        out = np.empty((self.chunk_steps // self.n_dec, len(self.signals)))
        while self.steps_done < self.steps:
            k0 = self.steps_done
            n = min(self.chunk_steps, self.steps - k0)
            # the times of Scenario.times: k / rate (not k * dt, which rounds differently)
            inputs = self.scenario.inputs_at(np.arange(k0, k0 + n, dtype=np.float64) / rate)
            for col, value in faults:  # V15-V22: the level's fault, held on
                inputs[:, col] = value
            t0 = time.perf_counter()
            r = record_chunk(
                m.x, m.ks, inputs, m.coefficients, m.flags, m.y, self._sig, self._flt,
                self.sos, self._z, out, self.n_dec, self._st, self._acc,
            )  # fmt: skip
            wall += time.perf_counter() - t0
            self.steps_done = k0 + n
            self.metadata["wall_s"] = wall
            r0 = -(-k0 // self.n_dec)
            t = (np.arange(r0, r0 + r, dtype=np.float64) * self.n_dec) * dt
            yield Results(t, {s: out[:r, j].copy() for j, s in enumerate(self.signals)}, self.units)
        breakdown = m.energy_breakdown()
        stored1 = m.stored_energy()
        losses = sum(v for k, v in breakdown.items() if k not in ("e_dc", "e_load"))
        self.metadata.update(
            steps=self.steps,
            status_counts=m.status_counts(),
            energy_j={**breakdown, "stored_start": stored0, "stored_end": stored1},
            energy_balance_relative_error=energy_balance(
                breakdown["e_dc"], losses, stored0, stored1, breakdown["e_load"], float(self._acc[0])
            ),
            wall_s=wall,
            complete=True,
        )

    def collect(self) -> Results:
        """Run to the end and join the chunks into one Results (memory: the whole decimated
        record) with the complete metadata."""
        from ironbird.results import Results

        chunks = list(self)
        t = np.concatenate([c.time_s for c in chunks])
        sig = {s: np.concatenate([c[s] for c in chunks]) for s in self.signals}
        return Results(t, sig, self.units, self.metadata)


def simulate_stream(
    scenario: str | os.PathLike[str] | Scenario,
    params: ParameterSet | str | os.PathLike[str] | None = None,
    level: str = "full",
    overrides: Iterable[str] = (),
    *,
    record_rate_hz: float | None = None,
    signals: Iterable[str] | None = None,
    anti_alias_order: int = ANTI_ALIAS_ORDER,
    chunk_s: float = CHUNK_S,
) -> Stream:
    """A run of ``scenario`` on the real-time model in bounded memory: returns a :class:`Stream`
    to iterate (chunks of :class:`Results`) or to write with :func:`ironbird.io.write_stream`.

    ``record_rate_hz`` (None: the step rate) must divide the step rate; below it the continuous
    signals pass the campaigns' anti-alias filter (Butterworth of ``anti_alias_order``, cutoff
    0.4 x ``record_rate_hz``, started in steady state) before decimation.  ``signals`` (None: all,
    the names of :func:`simulate`'s Results) picks what is recorded.  At the full step rate with
    every signal the record equals :func:`simulate`'s, sample for sample."""
    from ironbird.params import load_params
    from ironbird.scenarios import Scenario, load_scenario

    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    if params is None or isinstance(params, (str, bytes)) or hasattr(params, "__fspath__"):
        params = load_params(params, overrides)
    elif overrides:
        params = params.with_overrides(list(overrides))
    if (
        isinstance(anti_alias_order, bool)
        or not isinstance(anti_alias_order, int)
        or not 0 <= anti_alias_order <= 8
    ):
        raise ValueError(f"anti_alias_order: {anti_alias_order!r}; allowed: integer 0..8")
    return Stream(scenario, params, level, check_signals(signals), record_rate_hz, anti_alias_order, chunk_s)
