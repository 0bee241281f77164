"""Statistics of timing samples: a preallocated log-linear histogram (``core.drivers.timed.hist_*``) with
exact mean/min/max and quantiles within one bin (<= 1.6 % relative), and exact summaries of arrays.
"""

from __future__ import annotations

import math

import numpy as np

from ironbird.core.drivers import timed as T

QUANTILES = (("p50", 0.50), ("p99", 0.99), ("p99.9", 0.999))


class Histogram:
    """Samples in ns.  ``add`` is for setup and tests; the loop calls the compiled kernels on
    ``bins``/``acc`` (or rows of a stacked pair) directly."""

    def __init__(self, bins: np.ndarray | None = None, acc: np.ndarray | None = None):
        if bins is None:
            bins, acc = T.new_histogram()
        self.bins = bins
        self.acc = acc

    @classmethod
    def stacked(cls, n: int) -> tuple[np.ndarray, np.ndarray, list[Histogram]]:
        """n histograms as rows of one (n, bins) / (n, acc) pair (fewer kernel arguments)."""
        bins = np.zeros((n, T.N_HIST_BINS), dtype=np.int64)
        acc = np.zeros((n, T.N_ACC))
        acc[:, T.A_MAX] = -math.inf
        acc[:, T.A_MIN] = math.inf
        return bins, acc, [cls(bins[i], acc[i]) for i in range(n)]

    def reset(self) -> None:
        self.bins[:] = 0
        self.acc[:] = 0.0
        self.acc[T.A_MAX] = -math.inf
        self.acc[T.A_MIN] = math.inf

    def add(self, value_ns: float) -> None:
        T.hist_add(self.bins, self.acc, float(value_ns))

    def add_array(self, values_ns) -> None:
        T.hist_add_array(self.bins, self.acc, np.ascontiguousarray(values_ns, dtype=np.float64))

    @property
    def count(self) -> int:
        return int(self.acc[T.A_COUNT])

    @property
    def mean(self) -> float:
        n = self.acc[T.A_COUNT]
        return float(self.acc[T.A_SUM] / n) if n else math.nan

    @property
    def total(self) -> float:
        return float(self.acc[T.A_SUM])

    @property
    def max(self) -> float:
        return float(self.acc[T.A_MAX]) if self.count else math.nan

    @property
    def min(self) -> float:
        return float(self.acc[T.A_MIN]) if self.count else math.nan

    @property
    def std(self) -> float:
        n = self.acc[T.A_COUNT]
        if n < 2:
            return math.nan
        m = self.acc[T.A_SUM] / n
        return float(math.sqrt(max(self.acc[T.A_SUMSQ] / n - m * m, 0.0)))

    def quantile(self, q: float) -> float:
        return float(T.hist_quantile(self.bins, self.acc, float(q)))

    def summary(self, scale: float = 1e-3) -> dict:
        """mean, p50, p99, p99.9, max, min, std, count; values times ``scale`` (default ns -> us)."""
        out = {"mean": self.mean * scale}
        for name, q in QUANTILES:
            out[name] = self.quantile(q) * scale
        out.update(max=self.max * scale, min=self.min * scale, std=self.std * scale, count=self.count)
        return out


def summarize(values, scale: float = 1.0) -> dict:
    """Exact mean, p50, p99, p99.9, max, min, std of an array (times ``scale``)."""
    v = np.asarray(values, dtype=np.float64)
    if v.size == 0:
        nan = math.nan
        return {
            "mean": nan,
            "p50": nan,
            "p99": nan,
            "p99.9": nan,
            "max": nan,
            "min": nan,
            "std": nan,
            "count": 0,
        }
    p50, p99, p999 = np.percentile(v, [50.0, 99.0, 99.9])
    return {
        "mean": float(v.mean()) * scale,
        "p50": float(p50) * scale,
        "p99": float(p99) * scale,
        "p99.9": float(p999) * scale,
        "max": float(v.max()) * scale,
        "min": float(v.min()) * scale,
        "std": float(v.std()) * scale,
        "count": int(v.size),
    }
