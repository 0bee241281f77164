"""A text progress bar for campaigns (stderr): runs done / failed / planned, simulated seconds per
wall second, runs per second and the estimated time to go.

On a terminal the bar is redrawn in place (at most 10 times a second); otherwise (a log file, a
pipe) one line is written every ``interval_s`` seconds and at the end.
"""

from __future__ import annotations

import sys
import time


def format_duration(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):
        return "--:--"
    s = int(round(seconds))
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:d}:{s:02d}"


class Progress:
    """Progress of one campaign session.

    ``planned`` runs in all, of which ``done0``/``failed0`` were finished before this session;
    ``todo_sim_s`` simulated seconds are left to run.  :meth:`update` after every batch.
    """

    def __init__(
        self,
        name: str,
        planned: int,
        done0: int,
        failed0: int,
        todo_sim_s: float,
        stream=None,
        enabled: bool = True,
        interval_s: float = 5.0,
        width: int = 30,
    ):
        self.name, self.planned = name, planned
        self.done, self.failed = done0, failed0
        self.start_done = done0 + failed0
        self.todo_sim_s = todo_sim_s
        self.sim_s = 0.0
        self.stream = sys.stderr if stream is None else stream
        self.enabled = enabled
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.interval_s = 0.1 if self.tty else interval_s
        self.width = width
        self.t0 = time.perf_counter()
        self._last = -1e9
        self._drawn = False

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.t0

    def rate(self) -> float:
        """Simulated seconds per wall second of this session."""
        return self.sim_s / max(self.elapsed, 1e-9)

    def eta_s(self) -> float:
        if self.sim_s <= 0.0:
            return float("nan")
        return max(self.todo_sim_s - self.sim_s, 0.0) / self.rate()

    def line(self) -> str:
        finished = self.done + self.failed
        frac = finished / self.planned if self.planned else 1.0
        fill = int(round(frac * self.width))
        runs_now = finished - self.start_done
        runs_per_s = runs_now / max(self.elapsed, 1e-9)
        return (
            f"{self.name}: [{'#' * fill}{'.' * (self.width - fill)}] {finished}/{self.planned}"
            f" runs: {self.done} done, {self.failed} failed | {self.rate():.1f} sim-s/wall-s"
            f", {runs_per_s:.2f} runs/s | elapsed {format_duration(self.elapsed)}, "
            f"ETA {format_duration(self.eta_s()) if finished < self.planned else '0:00'}"
        )

    def update(
        self,
        done: int = 0,
        failed: int = 0,
        sim_s: float = 0.0,
        skipped_sim_s: float = 0.0,
        force: bool = False,
    ) -> None:
        """Count finished runs; ``skipped_sim_s``: simulated seconds that will not be run (failed
        runs), taken off the work left."""
        self.done += done
        self.failed += failed
        self.sim_s += sim_s
        self.todo_sim_s -= skipped_sim_s
        if not self.enabled:
            return
        now = time.perf_counter()
        if not force and now - self._last < self.interval_s:
            return
        self._last = now
        if self.tty:
            self.stream.write("\r" + self.line() + "\x1b[K")
        else:
            self.stream.write(self.line() + "\n")
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        """Draw the final state (and end the terminal line)."""
        if not self.enabled:
            return
        self.update(force=True)
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()
