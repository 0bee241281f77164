"""``simulate``: a whole scenario on the real-time model, inside compiled code, -> ``Results``."""

from __future__ import annotations

import os
import time
from collections.abc import Iterable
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
    fit = lever_arm_fit(params)
    signals = {name: out[:, i] for i, name in enumerate(L.OUTPUT_NAMES)}
    units = dict(zip(L.OUTPUT_NAMES, L.OUTPUT_UNITS))
    for i, (name, unit) in enumerate(zip(L.INPUT_NAMES, L.INPUT_UNITS)):
        signals["input_" + name] = inputs[:, i]
        units["input_" + name] = unit
    metadata = {
        "scenario": scenario.to_dict(),
        "scenario_name": scenario.name,
        "key_signals": list(scenario.key_signals),
        "level": model.level.name,
        "version": model.level.version,
        "states": len(model.level.states),
        "state_names": list(model.level.states),
        "step_rate_hz": model.step_rate_hz,
        "steps": n,
        "parameters": params.to_nested(),
        "parameter_source": str(params.source),
        "parameter_overrides": list(params.overrides),
        "status_counts": model.status_counts(),
        "energy_j": {**breakdown, "stored_start": stored0, "stored_end": stored1},
        "energy_balance_relative_error": balance,
        "wall_s": wall,
        "lever_arm_fit": {
            "max_relative_error": fit.max_relative_error,
            "rms_error_m": fit.rms_error_m,
            "ratio": fit.lever_arm_ratio,
        },
        "ironbird_version": __version__,
    }
    return Results(np.arange(n) * dt, signals, units, metadata)
