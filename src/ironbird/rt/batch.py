"""Python side of batched stepping: stacked arrays of many models and of simplified servos.

``ModelBatch.from_models(models)`` copies the arrays of each :class:`ironbird.sim.model.Model` into
rows of 2-D arrays (``X, KS, U, C, FL, Y``) that ``core.drivers.batch`` steps in one compiled call;
row a then evolves exactly as ``models[a].step_n`` would (bit for bit).  ``ServoBank`` does the
same for the simplified servos of ``core.physics.servo``.
"""

from __future__ import annotations

import numpy as np

from ironbird.core import layout as L
from ironbird.core.drivers import batch as K
from ironbird.core.physics import servo as SV


class ModelBatch:
    """Rows of stacked model arrays; ``names[a]`` labels row a."""

    def __init__(self, X, KS, U, C, FL, Y, names, levels):
        self.X, self.KS, self.U, self.C, self.FL, self.Y = X, KS, U, C, FL, Y
        self.names = list(names)
        self.levels = list(levels)

    @classmethod
    def from_models(cls, models, names=None) -> ModelBatch:
        n = len(models)

        def stack(attr, dtype, width):
            a = np.zeros((n, width), dtype=dtype)
            for i, m in enumerate(models):
                a[i] = getattr(m, attr)
            return a

        return cls(
            stack("x", np.float64, L.N_STATES),
            stack("ks", np.int64, L.N_KSTATES),
            stack("u", np.float64, L.N_INPUTS),
            stack("coefficients", np.float64, L.N_COEFFS),
            stack("flags", np.int64, L.N_FLAGS),
            stack("y", np.float64, L.N_OUTPUTS),
            names if names is not None else [f"model_{i}" for i in range(n)],
            [m.level.name for m in models],
        )

    @classmethod
    def replicate(cls, model, n: int, prefix: str = "model") -> ModelBatch:
        """n identical copies of one model (capacity measurements)."""

        def tile(a):
            return np.ascontiguousarray(np.tile(a, (n, 1)))

        return cls(
            tile(model.x),
            tile(model.ks),
            tile(model.u),
            tile(model.coefficients),
            tile(model.flags),
            tile(model.y),
            [f"{prefix}_{i}" for i in range(n)],
            [model.level.name] * n,
        )

    def __len__(self) -> int:
        return self.X.shape[0]

    def step_n(self, n: int) -> None:
        K.batch_step_n(self.X, self.KS, self.U, self.C, self.FL, self.Y, int(n))

    def index(self, name: str) -> int:
        return self.names.index(name)

    def status_totals(self) -> dict[str, int]:
        """Event counters summed over the batch (steps, rejected inputs, saturations, ...)."""
        return {
            n: int(self.KS[:, i].sum())
            for i, n in enumerate(L.KSTATE_NAMES)
            if n != "prbs" and not n.endswith("_countdown")
        }


class ServoBank:
    """Rows of simplified servos (``core.physics.servo``)."""

    def __init__(self, params_rows, initial_positions, names):
        n = len(names)
        self.names = list(names)
        self.P = np.zeros((n, SV.N_SV_PARAMS))
        self.S = np.zeros((n, SV.N_SV_STATES))
        self.KS = np.zeros((n, SV.N_SV_KSTATES), dtype=np.int64)
        self.U = np.zeros((n, SV.N_SV_INPUTS))
        self.Y = np.zeros((n, SV.N_SV_OUTPUTS))
        for i, (row, x0) in enumerate(zip(params_rows, initial_positions)):
            self.P[i] = row
            self.S[i, SV.SV_POS] = x0
            self.S[i, SV.SV_CMD] = x0
            self.U[i, SV.SU_CMD] = x0
            self.Y[i, SV.SY_POS] = x0

    def __len__(self) -> int:
        return self.S.shape[0]

    def step_n(self, n: int) -> None:
        SV.servo_batch_step_n(self.S, self.KS, self.P, self.U, self.Y, int(n))

    def status_totals(self) -> dict[str, int]:
        return {n: int(self.KS[:, i].sum()) for i, n in enumerate(SV.SERVO_KSTATE_NAMES)}


def servo_params_row(
    order: int,
    bandwidth_hz: float,
    damping_ratio: float,
    rate_limit: float,
    stroke_min: float,
    stroke_max: float,
    efficiency: float,
    idle_power_w: float,
    dt: float,
    load_max: float,
) -> np.ndarray:
    """The ``core.physics.servo`` parameter row of one servo."""
    p = np.zeros(SV.N_SV_PARAMS)
    p[SV.SP_ORDER] = float(order)
    p[SV.SP_WN] = 2.0 * np.pi * bandwidth_hz
    p[SV.SP_ZETA] = damping_ratio
    p[SV.SP_RATE] = rate_limit
    p[SV.SP_MIN] = stroke_min
    p[SV.SP_MAX] = stroke_max
    p[SV.SP_ETA] = efficiency
    p[SV.SP_IDLE] = idle_power_w
    p[SV.SP_DT] = dt
    p[SV.SP_LOAD_MAX] = load_max
    return p
