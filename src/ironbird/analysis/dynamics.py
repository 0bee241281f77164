"""Table 2 for a parameter set: each row from the parameters, the position-loop time constant
measured by simulating a small rod-position step (time to 63.2 % of the final value)."""

from __future__ import annotations

import numpy as np

from ironbird.core import layout as L
from ironbird.sim.model import Model
from ironbird.params import table2_rows

STEP_M = 5e-4          # the paper's 0.5 mm position-loop test step
SETTLE_S = 0.4


def position_time_constant(params, level: str = "full", step_m: float = STEP_M) -> float:
    """Equivalent first-order time constant [s] of the closed position loop.

    The step is applied on an FCC setpoint sample instant, so the 200 Hz setpoint sampling adds no
    delay; the 63.2 % crossing is interpolated between steps.
    """
    model = Model(params, level)
    n_pre = 600                                   # 50 ms at rest, a multiple of every loop period
    n = n_pre + int(SETTLE_S * model.step_rate_hz)
    inputs = np.tile(model.u, (n, 1))
    inputs[n_pre:, L.IN_POSITION_CMD] = step_m
    x = model.run(inputs)[:, L.Y_XR]
    final = x[-1]
    target = 0.632 * final
    k = int(np.argmax(x >= target))
    frac = (target - x[k - 1]) / (x[k] - x[k - 1])
    return (k - 1 + frac - n_pre) / model.step_rate_hz


def dynamics_report(params, level: str = "full") -> dict:
    """{"tau_position_s": float, "rows": [16 Table 2 rows]} as printed by ``ironbird dynamics``."""
    tau = position_time_constant(params, level)
    rows = table2_rows(params, tau)
    return {"tau_position_s": tau, "rows": [
        {"effect": r["effect"], "seconds": float(r["seconds"]), "ratio": float(r["ratio"]),
         "paper_ratio": float(r["paper_ratio"]), "source": r["source"]} for r in rows]}
