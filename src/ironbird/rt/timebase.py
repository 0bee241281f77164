"""Time base of the executive: the monotonic clock, absolute-time sleep, cycle-counter calibration.

* ``now_ns()``: ``clock_gettime(CLOCK_MONOTONIC)`` in ns (the clock the deadlines live on).
* :class:`AbsoluteSleeper`: ``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, t)`` through ctypes
  (Python 3.11's ``time`` module has no ``clock_nanosleep``); an absolute sleep cannot drift,
  whatever happens between computing the deadline and sleeping.  Where libc has no
  ``clock_nanosleep`` it falls back to a relative ``time.sleep`` and says so (``method``).
* Clocks: the executive and the link read time only through a clock object with ``now()``
  (monotonic ns), ``sleep_until(t_ns)`` (absolute) and ``wall_ns()`` (CLOCK_REALTIME ns, the
  link's time stamps).  :class:`MonotonicClock` is the real one; :class:`VirtualClock` is driven
  by its user (tests): time moves only when it is slept to or advanced, so whatever counts frames,
  overruns or timeouts is deterministic and independent of the machine's load.
* :func:`calibrate`: ticks of the CPU cycle counter (``core.clock``) per second, measured against
  ``time.perf_counter_ns`` over a few short intervals (median).
"""

from __future__ import annotations

import ctypes
import ctypes.util
import errno
import functools
import os
import statistics
import time
from dataclasses import dataclass

CLOCK_MONOTONIC = time.CLOCK_MONOTONIC
TIMER_ABSTIME = 1
_gettime = time.clock_gettime_ns


def now_ns() -> int:
    """CLOCK_MONOTONIC in ns."""
    return _gettime(CLOCK_MONOTONIC)


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


@functools.lru_cache(maxsize=1)
def _libc():
    name = ctypes.util.find_library("c") or "libc.so.6"
    return ctypes.CDLL(name, use_errno=True)


class AbsoluteSleeper:
    """Sleep until an absolute CLOCK_MONOTONIC time (ns); preallocated, no allocation per call."""

    def __init__(self):
        self._ts = _Timespec()
        self._ref = ctypes.byref(self._ts)
        try:
            fn = _libc().clock_nanosleep
            fn.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.POINTER(_Timespec), ctypes.c_void_p]
            fn.restype = ctypes.c_int
            self._fn = fn
            self.method = "clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME) via ctypes"
        except (OSError, AttributeError):
            self._fn = None
            self.method = "time.sleep (relative; libc clock_nanosleep unavailable)"

    def sleep_until(self, t_ns: int) -> None:
        fn = self._fn
        if fn is None:
            d = t_ns - _gettime(CLOCK_MONOTONIC)
            if d > 0:
                time.sleep(d * 1e-9)
            return
        ts = self._ts
        ts.tv_sec = t_ns // 1_000_000_000
        ts.tv_nsec = t_ns % 1_000_000_000
        while fn(CLOCK_MONOTONIC, TIMER_ABSTIME, self._ref, None) == errno.EINTR:
            pass


class MonotonicClock:
    """The real clock: CLOCK_MONOTONIC, absolute sleeps (:class:`AbsoluteSleeper`), CLOCK_REALTIME."""

    virtual = False

    def __init__(self):
        self._sleeper = AbsoluteSleeper()
        self.method = self._sleeper.method
        self.sleep_until = self._sleeper.sleep_until

    @staticmethod
    def now() -> int:
        return _gettime(CLOCK_MONOTONIC)

    @staticmethod
    def wall_ns() -> int:
        return time.time_ns()


class VirtualClock:
    """Virtual time in ns, moved only by its user: ``sleep_until(t)`` jumps to ``t`` (never back),
    ``advance(dt)`` adds ``dt`` (e.g. a frame hook that "takes" 5 ms), and every ``now()`` costs
    ``read_ns`` (so a loop that spins on the clock ends, after a computable number of reads).
    ``wall_ns()`` is ``epoch_ns + now()``."""

    virtual = True
    method = "virtual clock"

    def __init__(
        self,
        start_ns: int = 1_000_000_000,
        read_ns: int = 1_000,
        epoch_ns: int = 1_700_000_000 * 1_000_000_000,
    ):
        self.t = int(start_ns)
        self.read_ns = int(read_ns)
        self.epoch_ns = int(epoch_ns)
        self.reads = 0
        self.sleeps = 0

    def now(self) -> int:
        self.t += self.read_ns
        self.reads += 1
        return self.t

    def sleep_until(self, t_ns: int) -> None:
        self.sleeps += 1
        if t_ns > self.t:
            self.t = int(t_ns)

    def advance(self, dt_ns: int) -> None:
        self.t += int(dt_ns)

    def wall_ns(self) -> int:
        return self.epoch_ns + self.t


def system_clock() -> MonotonicClock:
    """The clock an executive or link server uses when none is given."""
    return MonotonicClock()


@dataclass(frozen=True)
class Calibration:
    """Cycle-counter rate: ``ns_per_tick`` (NaN when the counter does not work)."""

    ns_per_tick: float
    tick_hz: float
    spread: float  # (max - min) / median of the individual measurements
    samples: int

    @property
    def ok(self) -> bool:
        return self.ns_per_tick == self.ns_per_tick and self.ns_per_tick > 0


_CACHED: Calibration | None = None


def calibrate(interval_s: float = 0.02, repeats: int = 3, cached: bool = True) -> Calibration:
    """Ticks per second of the cycle counter against ``time.perf_counter_ns``.

    Each measurement brackets a sleep of ``interval_s`` with (perf, ticks, perf) readings on both
    sides and uses the midpoints, so the call overhead cancels; the median of ``repeats`` is used.
    """
    global _CACHED
    if cached and _CACHED is not None:
        return _CACHED
    from ironbird.core.clock import counter_works, cycles

    if not counter_works():
        cal = Calibration(float("nan"), float("nan"), float("nan"), 0)
        _CACHED = cal
        return cal
    pc = time.perf_counter_ns
    rates = []
    for _ in range(repeats):
        a0 = pc()
        c0 = cycles()
        a1 = pc()
        time.sleep(interval_s)
        b0 = pc()
        c1 = cycles()
        b1 = pc()
        dt_ns = 0.5 * (b0 + b1) - 0.5 * (a0 + a1)
        rates.append(dt_ns / (c1 - c0))
    med = statistics.median(rates)
    cal = Calibration(med, 1e9 / med, (max(rates) - min(rates)) / med, len(rates))
    if cached:
        _CACHED = cal
    return cal


def timer_slack_ns() -> int | None:
    """The thread's timer slack (PR_GET_TIMERSLACK), None where prctl is unavailable."""
    try:
        return int(_libc().prctl(30, 0, 0, 0, 0))
    except (OSError, AttributeError):
        return None


def set_timer_slack_ns(ns: int) -> bool:
    """PR_SET_TIMERSLACK for this thread (1 ns: wake-ups are not coalesced)."""
    try:
        return _libc().prctl(29, ctypes.c_ulong(max(1, int(ns))), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    import platform

    return platform.processor() or platform.machine() or os.uname().machine


def probe_interruptions(duration_s: float = 0.5, threshold_us: float = 20.0) -> dict:
    """Spin on the monotonic clock for ``duration_s`` and record every gap longer than
    ``threshold_us`` between consecutive readings: the time the process lost the CPU (interrupts,
    other tasks, a hypervisor descheduling the vCPU).  A platform property no executive can beat."""
    import numpy as np

    clock = time.clock_gettime_ns
    mono = CLOCK_MONOTONIC
    thr = int(threshold_us * 1000)
    gaps = np.zeros(1 << 16, dtype=np.int64)
    n = 0
    prev = clock(mono)
    end = prev + int(duration_s * 1e9)
    while prev < end:
        now = clock(mono)
        if now - prev > thr and n < gaps.shape[0]:
            gaps[n] = now - prev
            n += 1
        prev = now
    g = gaps[:n]
    return {
        "duration_s": duration_s,
        "threshold_us": threshold_us,
        "gaps": int(n),
        "lost_share": float(g.sum()) / (duration_s * 1e9),
        "max_gap_us": float(g.max()) * 1e-3 if n else 0.0,
        "p99_gap_us": float(np.percentile(g, 99)) * 1e-3 if n else 0.0,
    }
