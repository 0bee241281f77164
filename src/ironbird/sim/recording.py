"""The record filter of campaigns and long runs: the anti-alias low-pass and the decimation.

One design for both users (``sim.batch`` for campaign runs, ``sim.simulate.Stream`` for long
``simulate`` runs), run by the same kernel (``core.drivers.record.sos_filter``).
"""

from __future__ import annotations

import math

import numpy as np


def anti_alias_sos(order: int, record_rate_hz: float, step_rate_hz: float) -> np.ndarray:
    """Butterworth low-pass of ``order`` at 0.4 x record_rate_hz as (n_sec, 5) rows
    (b0, b1, b2, a1, a2) for ``core.drivers.record.sos_filter``; order 0 gives no section."""
    if order == 0:
        return np.zeros((0, 5))
    from scipy.signal import butter

    sos = butter(order, 0.4 * record_rate_hz, fs=step_rate_hz, output="sos")
    return np.ascontiguousarray(sos[:, [0, 1, 2, 4, 5]])


def decimation(record_rate_hz: float, step_rate_hz: float) -> int:
    """Steps per record; the record rate must divide the step rate."""
    n = step_rate_hz / record_rate_hz
    if not (math.isfinite(n) and n >= 1.0 and abs(n - round(n)) < 1e-9):
        raise ValueError(
            f"record_rate_hz: {record_rate_hz!r} Hz must divide the step rate "
            f"{step_rate_hz:g} Hz (allowed: {step_rate_hz:g}/k Hz, k = 1, 2, ...)"
        )
    return int(round(n))
