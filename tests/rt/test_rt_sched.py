"""Real-time settings are requested, reported plainly and restored."""

import os

import pytest

from ironbird.rt.sched import RealtimeSettings
from ironbird.rt.timebase import AbsoluteSleeper, now_ns


@pytest.mark.slow
def test_settings_report_and_restore():
    before = (os.sched_getscheduler(0), sorted(os.sched_getaffinity(0)))
    with RealtimeSettings(priority=10, lock_memory=True) as rep:
        if rep.fifo:
            assert os.sched_getscheduler(0) == os.SCHED_FIFO
            assert rep.scheduler == "SCHED_FIFO priority 10"
        else:
            assert "not permitted" in rep.scheduler or "no sched_setscheduler" in rep.scheduler
        if rep.affinity:
            assert len(rep.affinity) == 1
        assert rep.summary()
    assert (os.sched_getscheduler(0), sorted(os.sched_getaffinity(0))) == before


def test_disabled_settings_say_so():
    with RealtimeSettings(enable=False) as rep:
        assert "not requested" in rep.scheduler and not rep.fifo and rep.affinity is None


@pytest.mark.realtime
def test_absolute_sleep_does_not_wake_early():
    # the real clock: a sleep may end late on a loaded machine, never early
    s = AbsoluteSleeper()
    assert "TIMER_ABSTIME" in s.method or "time.sleep" in s.method
    for _ in range(5):
        target = now_ns() + 1_000_000
        s.sleep_until(target)
        assert now_ns() >= target
    s.sleep_until(now_ns() - 1000)  # a past deadline returns at once
