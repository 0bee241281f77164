"""Table 2 for a parameter set: each row from the parameters, the position-loop time constant
measured by simulating a small rod-position step (time to 63.2 % of the final value).

The command is sampled (FCC setpoint at 200 Hz, position loop at 500 Hz, speed loop at 1.5 kHz),
so the measured time constant depends on where, within the sampling periods, the step arrives:
stepped on a setpoint sample instant it shows the loop alone (the paper's figure, the base of the
Table 2 ratios); stepped anywhere else it also carries the wait for the next samples.  The report
gives both: the loop's own value and the mean and range over every phase of the common sampling
period (``phase_time_constants``).
"""

from __future__ import annotations

import math

import numpy as np

from ironbird.core import layout as L
from ironbird.params import table2_rows
from ironbird.sim.model import Model

STEP_M = 5e-4  # the paper's 0.5 mm position-loop test step
SETTLE_S = 0.4


def _step_time_constant(model: Model, offset: int, step_m: float) -> float:
    """63.2 % time [s] of a rod-position step applied ``offset`` steps after a setpoint sample
    instant, from rest (the crossing interpolated between steps)."""
    model.reset()
    n_pre = 600 + offset  # 50 ms at rest (a multiple of every loop period)
    n = n_pre + int(SETTLE_S * model.step_rate_hz)
    inputs = np.tile(model.u, (n, 1))
    inputs[n_pre:, L.IN_POSITION_CMD] = step_m
    x = model.run(inputs)[:, L.Y_XR]
    target = 0.632 * x[-1]
    k = int(np.argmax(x >= target))
    frac = (target - x[k - 1]) / (x[k] - x[k - 1])
    return (k - 1 + frac - n_pre) / model.step_rate_hz


def sampling_period_steps(model: Model) -> int:
    """Steps of the common period of the setpoint, position- and speed-loop sampling."""
    c = model.coefficients
    return math.lcm(*(int(c[i]) for i in (L.C_NSP, L.C_NPOS, L.C_NSPD)))


def position_time_constant(params, level: str = "full", step_m: float = STEP_M) -> float:
    """Equivalent first-order time constant [s] of the closed position loop alone: the step is
    applied on an FCC setpoint sample instant, so the setpoint sampling adds no delay."""
    return _step_time_constant(Model(params, level), 0, step_m)


def phase_time_constants(params, level: str = "full", step_m: float = STEP_M) -> np.ndarray:
    """The time constant [s] for a step at every phase of the common sampling period (one value
    per step of it, phase 0 first)."""
    model = Model(params, level)
    return np.array([_step_time_constant(model, k, step_m) for k in range(sampling_period_steps(model))])


def dynamics_report(params, level: str = "full") -> dict:
    """{"tau_position_s": the loop alone, "tau_position_phases_s": {"mean", "min", "max",
    "phases"} over the sampling phases, "rows": [16 Table 2 rows, ratios to the loop alone]} as
    printed by ``ironbird dynamics``."""
    taus = phase_time_constants(params, level)
    tau = float(taus[0])
    rows = table2_rows(params, tau)
    return {
        "tau_position_s": tau,
        "tau_position_phases_s": {
            "mean": float(np.mean(taus)),
            "min": float(np.min(taus)),
            "max": float(np.max(taus)),
            "phases": int(taus.size),
        },
        "rows": [
            {
                "effect": r["effect"],
                "seconds": float(r["seconds"]),
                "ratio": float(r["ratio"]),
                "paper_ratio": float(r["paper_ratio"]),
                "source": r["source"],
            }
            for r in rows
        ],
    }
