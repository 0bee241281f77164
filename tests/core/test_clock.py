"""The cycle counter inside compiled code and its calibration against the monotonic clock."""

import time

import numpy as np

from ironbird.core.clock import counter_works, cycles, empty_timed_loop
from ironbird.rt.timebase import calibrate


def test_counter_advances():
    assert counter_works()
    t0 = cycles()
    t1 = cycles()
    assert t1 >= t0 > 0


def test_empty_timed_loop_records_every_slot():
    cyc = np.full(1000, -1, dtype=np.int64)
    empty_timed_loop(cyc)
    assert np.all(cyc >= 0)
    assert np.median(cyc) < 10_000          # a bracket, not a context switch


def test_calibration_within_5_percent_of_the_monotonic_clock():
    cal = calibrate(cached=False)
    assert cal.ok and cal.tick_hz > 1e6
    ns0 = time.perf_counter_ns()
    c0 = cycles()
    time.sleep(0.15)
    c1 = cycles()
    ns1 = time.perf_counter_ns()
    measured = (c1 - c0) * cal.ns_per_tick
    assert abs(measured / (ns1 - ns0) - 1.0) < 0.05
