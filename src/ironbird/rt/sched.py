"""Real-time process settings: SCHED_FIFO, CPU affinity, locked memory, timer slack.

:class:`RealtimeSettings` is a context manager that requests each setting, records plainly what
was granted and what was refused (and why), and restores the previous state on exit.  Nothing is
fatal: without permission the executive still runs, on SCHED_OTHER, and says so.
"""

from __future__ import annotations

import ctypes
import os
from dataclasses import dataclass, field

from ironbird.rt.timebase import _libc, set_timer_slack_ns, timer_slack_ns

MCL_CURRENT = 1
MCL_FUTURE = 2


@dataclass
class RealtimeReport:
    requested: bool
    scheduler: str = "SCHED_OTHER"
    fifo: bool = False
    priority: int = 0
    affinity: list[int] | None = None
    memory_locked: bool = False
    timer_slack_ns: int | None = None
    notes: list[str] = field(default_factory=list)

    def summary(self) -> str:
        parts = [self.scheduler]
        parts.append(f"CPU {','.join(map(str, self.affinity))}" if self.affinity else "CPU unpinned")
        parts.append("memory locked (mlockall)" if self.memory_locked else "memory not locked")
        if self.timer_slack_ns is not None:
            parts.append(f"timer slack {self.timer_slack_ns} ns")
        return "; ".join(parts) + ("" if not self.notes else " [" + "; ".join(self.notes) + "]")

    def to_dict(self) -> dict:
        return {
            "requested": self.requested,
            "scheduler": self.scheduler,
            "fifo": self.fifo,
            "priority": self.priority,
            "affinity": self.affinity,
            "memory_locked": self.memory_locked,
            "timer_slack_ns": self.timer_slack_ns,
            "notes": list(self.notes),
        }


def _errtext(exc: BaseException) -> str:
    if isinstance(exc, OSError) and exc.errno is not None:
        return f"{os.strerror(exc.errno)} (errno {exc.errno})"
    return str(exc)


class RealtimeSettings:
    """``with RealtimeSettings(priority=50, cpu=None) as report:`` -- request, report, restore.

    enable    False: request nothing (report says so)
    priority  SCHED_FIFO priority 1..99
    cpu       CPU to pin to; None: the last CPU of the allowed set (CPU 0 usually takes more
              interrupts); -1: do not pin
    lock_memory  mlockall(MCL_CURRENT | MCL_FUTURE): no page faults in the loop
    """

    def __init__(
        self, enable: bool = True, priority: int = 50, cpu: int | None = None, lock_memory: bool = True
    ):
        self.enable = enable
        self.priority = int(priority)
        self.cpu = cpu
        self.lock_memory = lock_memory
        self.report = RealtimeReport(requested=enable)
        self._prev_sched = None
        self._prev_affinity = None
        self._prev_slack = None
        self._locked = False

    def __enter__(self) -> RealtimeReport:
        rep = self.report
        if not self.enable:
            rep.scheduler = "SCHED_OTHER (real-time settings not requested)"
            rep.timer_slack_ns = timer_slack_ns()
            return rep
        # timer slack: 1 ns, so that an absolute sleep is not coalesced (SCHED_OTHER default 50 us)
        self._prev_slack = timer_slack_ns()
        if set_timer_slack_ns(1):
            rep.timer_slack_ns = timer_slack_ns()
        else:
            rep.timer_slack_ns = self._prev_slack
            rep.notes.append("timer slack unchanged (prctl refused)")
        # affinity
        if self.cpu != -1 and hasattr(os, "sched_setaffinity"):
            try:
                allowed = sorted(os.sched_getaffinity(0))
                cpu = allowed[-1] if self.cpu is None else int(self.cpu)
                self._prev_affinity = set(allowed)
                os.sched_setaffinity(0, {cpu})
                rep.affinity = sorted(os.sched_getaffinity(0))
            except (OSError, ValueError) as exc:
                rep.notes.append(f"CPU affinity not set: {_errtext(exc)}")
                self._prev_affinity = None
        # scheduler
        if hasattr(os, "sched_setscheduler"):
            try:
                self._prev_sched = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(self.priority))
                rep.fifo = os.sched_getscheduler(0) == os.SCHED_FIFO
                rep.priority = os.sched_getparam(0).sched_priority
                rep.scheduler = f"SCHED_FIFO priority {rep.priority}"
            except OSError as exc:
                self._prev_sched = None
                rep.scheduler = f"SCHED_OTHER (SCHED_FIFO not permitted: {_errtext(exc)})"
        else:
            rep.scheduler = "SCHED_OTHER (no sched_setscheduler on this platform)"
        # memory
        if self.lock_memory:
            try:
                libc = _libc()
                if libc.mlockall(MCL_CURRENT | MCL_FUTURE) == 0:
                    self._locked = True
                    rep.memory_locked = True
                else:
                    rep.notes.append("mlockall refused: " + os.strerror(ctypes.get_errno()))
            except (OSError, AttributeError) as exc:
                rep.notes.append(f"mlockall unavailable: {exc}")
        return rep

    def __exit__(self, *exc) -> None:
        if self._locked:
            try:
                _libc().munlockall()
            except (OSError, AttributeError):
                pass
            self._locked = False
        if self._prev_sched is not None:
            try:
                policy, prio = self._prev_sched
                os.sched_setscheduler(0, policy, os.sched_param(prio))
            except OSError:
                pass
            self._prev_sched = None
        if self._prev_affinity is not None:
            try:
                os.sched_setaffinity(0, self._prev_affinity)
            except OSError:
                pass
            self._prev_affinity = None
        if self._prev_slack is not None:
            set_timer_slack_ns(self._prev_slack)
            self._prev_slack = None
