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
    assert np.median(cyc) < 10_000  # a bracket, not a context switch


def test_calibration_within_5_percent_of_the_monotonic_clock():
    cal = calibrate(cached=False)
    assert cal.ok and cal.tick_hz > 1e6
    # each counter reading bracketed by two clock readings: the time between the counter readings
    # lies between the inner and the outer bracket, however long the process was preempted
    a0 = time.perf_counter_ns()
    c0 = cycles()
    a1 = time.perf_counter_ns()
    time.sleep(0.15)
    b0 = time.perf_counter_ns()
    c1 = cycles()
    b1 = time.perf_counter_ns()
    measured = (c1 - c0) * cal.ns_per_tick
    assert 0.95 * (b0 - a1) <= measured <= 1.05 * (b1 - a0)
