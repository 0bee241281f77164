"""The record filter of campaigns and long runs: the anti-alias low-pass and the decimation.

One design for both users (``sim.batch`` for campaign runs, ``sim.simulate.Stream`` for long
``simulate`` runs), run by the same kernel (``core.drivers.record.sos_filter``).  Every recorder
starts the filter in steady state at each signal's first step value
(``core.drivers.record.sos_steady``: ``scipy.signal.sosfilt_zi`` times that value), so a signal
that does not start at zero records no start-up transient; see :func:`steady_state`.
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


def steady_state(sos: np.ndarray, value: float) -> np.ndarray:
    """The (n_sec, 2) direct-form-II-transposed state of ``sos`` (rows b0, b1, b2, a1, a2) in
    steady state at a constant input ``value``: ``scipy.signal.sosfilt_zi`` scaled by ``value``,
    as ``core.drivers.record.sos_steady`` sets it in the recorders."""
    z = np.zeros((1, sos.shape[0], 2))
    from ironbird.core.drivers.record import sos_steady

    sos_steady(float(value), np.ascontiguousarray(sos, dtype=np.float64), z, 0)
    return z[0]
