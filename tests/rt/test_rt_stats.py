"""Statistics kernels on synthetic TET data."""

import math

import numpy as np
import pytest

from ironbird.core.drivers import timed as T
from ironbird.rt.stats import Histogram, summarize


@pytest.fixture(scope="module")
def data():
    rng = np.random.default_rng(7)
    # a bimodal step-TET-like sample (ns) with a long tail, like Figure 17
    a = rng.normal(150.0, 8.0, 60000)
    b = rng.normal(80.0, 4.0, 30000)
    tail = rng.lognormal(math.log(2000.0), 1.0, 500)
    return np.concatenate([a, b, tail])


def test_mean_min_max_count_are_exact(data):
    h = Histogram()
    h.add_array(data)
    assert h.count == data.size
    assert h.mean == pytest.approx(data.mean(), rel=1e-12)
    assert h.max == data.max() and h.min == data.min()
    assert h.std == pytest.approx(data.std(), rel=1e-6)


@pytest.mark.parametrize("q", [0.01, 0.25, 0.5, 0.9, 0.99, 0.999])
def test_quantiles_within_one_bin(data, q):
    h = Histogram()
    h.add_array(data)
    exact = float(np.quantile(data, q))
    assert h.quantile(q) == pytest.approx(exact, rel=0.016, abs=1.0)


def test_summary_keys_and_scaling(data):
    h = Histogram()
    for v in data[:1000]:
        h.add(v)
    s = h.summary(1e-3)
    assert set(s) >= {"mean", "p50", "p99", "p99.9", "max", "min", "count"}
    assert s["max"] == pytest.approx(data[:1000].max() * 1e-3)
    e = summarize(data[:1000], 1e-3)
    assert e["mean"] == pytest.approx(s["mean"]) and e["p99"] == pytest.approx(s["p99"], rel=0.02)


def test_bins_contain_their_values():
    rng = np.random.default_rng(1)
    for v in np.concatenate([rng.uniform(0, 300, 2000), rng.lognormal(8, 3, 2000)]):
        i = T.hist_index(v)
        lo, w = T.hist_bin_edges(i)
        if i < T.N_HIST_BINS - 1:
            assert lo <= v < lo + w * (1 + 1e-12)
            assert w <= max(1.0, v / 64.0)


def test_negative_nan_and_empty():
    h = Histogram()
    assert math.isnan(h.mean) and math.isnan(h.quantile(0.5)) and h.count == 0
    h.add(-5.0)
    h.add(float("nan"))
    assert h.count == 1 and h.bins[0] == 1


def test_stacked_rows_are_independent():
    bins, acc, hs = Histogram.stacked(3)
    hs[1].add(100.0)
    assert hs[0].count == 0 and hs[1].count == 1 and hs[2].count == 0
    T.hist_add(bins[2], acc[2], 7.0)
    assert hs[2].max == 7.0
    cyc = np.array([[10, 20], [30, 40]], dtype=np.int64)
    T.hist_add_cycles(bins[0], acc[0], cyc, 2, 2, 0.5)
    assert hs[0].count == 4 and hs[0].mean == pytest.approx(12.5)
