"""The real-time executive: runs a rig synchronised to wall-clock time.

Time grid
    Frame k is *released* at ``R_k = t0 + floor(k * period)`` (integer ns from the frame index,
    never accumulated: the loop cannot drift off its grid) and must finish its work before its
    *deadline* ``D_k = R_(k+1)``.

Pacing
    ``frame`` (default): every frame (2 ms, 500 Hz exchange) each model advances
    ``steps_per_frame`` (24) steps inside one compiled call.  ``step``: every 83.3 us step is its
    own frame (one model only).  Between frames the loop sleeps with an *absolute* deadline
    (``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)``) until ``spin_us`` before the release,
    then spins on the clock for the rest -- the sleep absorbs the long wait, the short spin absorbs
    the wake-up latency of the sleep.  It never spins the whole wait.

Measurement (per frame, into a ring buffer and histograms preallocated before the loop)
    lateness   wake-up time minus release (how late the work started)
    TET frame  end of the frame's work minus wake-up (includes the Python call of the frame)
    idle       time from the end of the work to the deadline (0 for an overrun)
    work       cycle-counter ticks of the compiled EMA stepping, in ns
    sleep      how far the absolute sleep overshot its target (the OS wake-up latency)
    and per step: the TET of every step of every EMA, read with the CPU cycle counter inside
    compiled code (``core.drivers.timed``).

Overruns
    An overrun is a frame whose work ended after its deadline.  Policy (:class:`OverrunPolicy`):
    ``skip`` (default) drops the frames whose release already passed and resumes at the next
    grid point after the late frame (the frames dropped are counted as *skipped*); ``catchup``
    runs the missed frames back to back, each with its own (past) release, until the loop is
    back on the grid.  ``stop_after=N`` ends the run after N overruns (default: never, count).
    Overruns, skipped frames and the maximum lateness are always reported; every frame of the
    grid is either executed, skipped or (after a stop) not run.

Clock
    The loop reads time only through its clock (``now()``, ``sleep_until()``): by default the
    real one (:class:`~ironbird.rt.timebase.MonotonicClock`); a
    :class:`~ironbird.rt.timebase.VirtualClock` makes a run deterministic (tests: a frame hook
    "takes" 5 ms by advancing the clock, whatever the machine's load).

Bad input never stops the loop: the compiled steps hold non-finite inputs and clamp
out-of-range ones, and count them (``input_counts`` in the report).
"""

from __future__ import annotations

import gc
import math
from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from ironbird.core.drivers import timed as T
from ironbird.errors import InputError
from ironbird.rt import frame as F
from ironbird.rt.sched import RealtimeSettings
from ironbird.rt.stats import Histogram
from ironbird.rt.timebase import system_clock

PACINGS = ("frame", "step")
POLICIES = ("skip", "catchup")
DEFAULT_SPIN_US = {"frame": 200.0, "step": 50.0}
RECORD_CAP = 1 << 19


@dataclass(frozen=True)
class OverrunPolicy:
    """mode: "skip" (resynchronise to the grid) or "catchup"; stop_after: None = never stop."""

    mode: str = "skip"
    stop_after: int | None = None

    def __post_init__(self):
        if self.mode not in POLICIES:
            from ironbird.errors import close_match

            raise InputError(
                "overrun policy",
                "mode",
                "unknown overrun policy",
                value=self.mode,
                allowed=", ".join(POLICIES),
                suggestion=close_match(self.mode, POLICIES),
            )
        if self.stop_after is not None and (
            isinstance(self.stop_after, bool)
            or int(self.stop_after) != self.stop_after
            or self.stop_after < 1
        ):
            raise InputError(
                "overrun policy", "stop_after", "must be a positive integer or None", value=self.stop_after
            )


@dataclass
class RunReport:
    rig: str
    pacing: str
    period_s: float
    steps_per_frame: int
    n_actuators: int
    n_servos: int
    policy: str
    frames_total: int
    frames: int = 0
    overruns: int = 0
    skipped: int = 0
    not_run: int = 0
    stop_reason: str | None = None
    elapsed_s: float = 0.0
    cpu_utilisation: float = 0.0
    tet_step_us: dict = field(default_factory=dict)
    tet_frame_us: dict = field(default_factory=dict)
    lateness_us: dict = field(default_factory=dict)
    idle_us: dict = field(default_factory=dict)
    work_us: dict = field(default_factory=dict)
    sleep_overshoot_us: dict = field(default_factory=dict)
    max_lateness_us: float = 0.0
    max_overrun_us: float = 0.0
    scheduler: str = ""
    realtime: dict = field(default_factory=dict)
    sleep_method: str = ""
    spin_us: float = 0.0
    tick_hz: float = float("nan")
    input_counts: dict = field(default_factory=dict)
    health_counts: dict = field(default_factory=dict)
    dc_network: dict = field(default_factory=dict)  # RigRuntime.network_summary() (rigs with one)
    kernel: str = ""
    t0_ns: int = 0
    first_frame_end_ns: int | None = None
    record_k: np.ndarray | None = field(default=None, repr=False)  # frame index per slot
    record: np.ndarray | None = field(default=None, repr=False)  # (slots, N_REC) ns

    # the frame records in execution order (oldest first), when the ring did not wrap
    def records(self) -> tuple[np.ndarray, np.ndarray]:
        n = min(self.frames, self.record_k.shape[0])
        if self.frames <= self.record_k.shape[0]:
            return self.record_k[:n].copy(), self.record[:n].copy()
        start = self.frames % self.record_k.shape[0]
        order = np.r_[start : self.record_k.shape[0], 0:start]
        return self.record_k[order], self.record[order]

    def to_json_dict(self) -> dict:
        def four(d):
            return {k: d.get(k, math.nan) for k in ("mean", "p50", "p99", "p99.9", "max")}

        return {
            "frames": self.frames,
            "overruns": self.overruns,
            "skipped": self.skipped,
            "tet_step_us": four(self.tet_step_us),
            "tet_frame_us": four(self.tet_frame_us),
            "lateness_us": four(self.lateness_us),
            "cpu_utilisation": self.cpu_utilisation,
            "scheduler": self.scheduler,
            "rig": self.rig,
            "pacing": self.pacing,
            "policy": self.policy,
            "frame_period_us": self.period_s * 1e6,
            "steps_per_frame": self.steps_per_frame,
            "actuators": self.n_actuators,
            "servos": self.n_servos,
            "frames_total": self.frames_total,
            "not_run": self.not_run,
            "stop_reason": self.stop_reason,
            "elapsed_s": self.elapsed_s,
            "max_lateness_us": self.max_lateness_us,
            "max_overrun_us": self.max_overrun_us,
            "idle_us": four(self.idle_us),
            "work_us": four(self.work_us),
            "sleep_overshoot_us": four(self.sleep_overshoot_us),
            "sleep_method": self.sleep_method,
            "spin_us": self.spin_us,
            "cycle_counter_hz": self.tick_hz,
            "realtime": self.realtime,
            "input_counts": self.input_counts,
            "health_counts": self.health_counts,
            "kernel": self.kernel,
            "dc_network": self.dc_network,
        }

    def format(self) -> str:
        def row(label, d):
            return (
                f"  {label:22s} mean {d['mean']:9.3f}  p50 {d['p50']:9.3f}  p99 {d['p99']:9.3f}"
                f"  p99.9 {d['p99.9']:9.3f}  max {d['max']:9.3f}"
            )

        lines = [
            f"rig {self.rig}: {self.n_actuators} EMA{'' if self.n_actuators == 1 else 's'} + "
            f"{self.n_servos} servo{'' if self.n_servos == 1 else 's'}, {self.pacing} "
            f"pacing, period {self.period_s * 1e6:.3f} us, {self.steps_per_frame} step(s) per frame, "
            f"policy {self.policy}",
            f"  frames {self.frames} of {self.frames_total} executed, overruns {self.overruns}, "
            f"skipped {self.skipped}, not run {self.not_run}"
            + (f" ({self.stop_reason})" if self.stop_reason else ""),
            f"  elapsed {self.elapsed_s:.3f} s, CPU utilisation {self.cpu_utilisation * 100:.2f} %, "
            f"max lateness {self.max_lateness_us:.1f} us, max overrun {self.max_overrun_us:.1f} us",
            "  timing [us]:",
            row("TET per step (EMA)", self.tet_step_us),
            row("TET per frame", self.tet_frame_us),
            row("compiled work per frame", self.work_us),
            row("wake-up lateness", self.lateness_us),
            row("idle per frame", self.idle_us),
            row("sleep overshoot", self.sleep_overshoot_us),
            f"  scheduler: {self.realtime.get('summary', self.scheduler)}",
            f"  sleep: {self.sleep_method}, spin {self.spin_us:g} us before each release; "
            f"cycle counter {self.tick_hz / 1e9:.4f} GHz",
            f"  inputs rejected: {self.input_counts}",
            f"  model events: {self.health_counts}",
        ]
        if self.kernel:
            lines.insert(1, f"  kernel: {self.kernel}")
        d = self.dc_network
        if d:
            lines.append(
                f"  DC network: bus {d['min_bus_voltage_v']:.2f} .. {d['max_bus_voltage_v']:.2f} V, "
                f"peak source {d['peak_source_power_w'] / 1e3:.2f} kW, peak regenerated "
                f"{d['peak_regenerated_power_w'] / 1e3:.2f} kW, chopper {d['chopper_energy_j']:.1f} J "
                f"(peak {d['peak_chopper_power_w'] / 1e3:.2f} kW), source {d['source_energy_j']:.1f} J, "
                f"feeders {d['feeder_loss_j']:.2f} J, {d['source_limited_steps']} steps current-limited"
            )
        return "\n".join(lines)


class Executive:
    """Runs a :class:`~ironbird.rt.runtime.RigRuntime` in real time.

    pacing       "frame" or "step"
    policy       :class:`OverrunPolicy`
    realtime     request SCHED_FIFO / affinity / mlockall (reported either way)
    spin_us      spin this long before each release after the absolute sleep
    status       a text stream for the live status line (~2 Hz), or None
    frame_hook   ``hook(k, runtime)`` called inside frame k's work (tests, fault injection)
    start_hook   ``hook(report)`` called once the frame grid is fixed (``report.t0_ns``), before
                 the first frame (an I/O layer that stamps its frames on the same grid)
    clock        ``now()`` / ``sleep_until(t_ns)`` in ns (default: ``timebase.system_clock()``,
                 CLOCK_MONOTONIC with absolute sleeps; tests pass a ``VirtualClock``)
    """

    def __init__(
        self,
        runtime,
        pacing: str = "frame",
        policy: OverrunPolicy | None = None,
        realtime: bool = True,
        priority: int = 50,
        cpu: int | None = None,
        lock_memory: bool = True,
        spin_us: float | None = None,
        status=None,
        status_interval_s: float = 0.5,
        frame_hook=None,
        start_hook=None,
        record_cap: int = RECORD_CAP,
        clock=None,
    ):
        if pacing not in PACINGS:
            from ironbird.errors import close_match

            raise InputError(
                "--pacing",
                "pacing",
                "unknown pacing",
                value=pacing,
                allowed=", ".join(PACINGS),
                suggestion=close_match(pacing, PACINGS),
            )
        if pacing == "step" and (runtime.n_actuators != 1 or runtime.n_servos != 0):
            raise InputError(
                "--pacing",
                "step",
                f"step pacing runs one model; rig {runtime.name!r} has "
                f"{runtime.n_actuators} EMA(s) and {runtime.n_servos} servo(s)",
                allowed="a rig with exactly one [[actuator]] and no [[servo]], e.g. --rig single",
            )
        self.runtime = runtime
        self.pacing = pacing
        self.policy = policy or OverrunPolicy()
        self.realtime = realtime
        self.priority = priority
        self.cpu = cpu
        self.lock_memory = lock_memory
        self.spin_us = DEFAULT_SPIN_US[pacing] if spin_us is None else float(spin_us)
        if not (self.spin_us >= 0.0 and math.isfinite(self.spin_us)):
            raise InputError("--spin-us", "spin_us", "must be a finite number >= 0", value=spin_us, unit="us")
        self.status = status
        try:
            self._status_tty = bool(status is not None and status.isatty())
        except (AttributeError, ValueError):
            self._status_tty = False
        self.status_interval_s = status_interval_s
        self.frame_hook = frame_hook
        self.start_hook = start_hook
        self.record_cap = int(record_cap)
        self.clock = system_clock() if clock is None else clock
        if pacing == "frame":
            self.steps = runtime.steps_per_frame
        else:
            self.steps = 1
        # frame period in ns as an exact fraction num/den
        period = Fraction(10**9) * self.steps / Fraction(runtime.step_rate_hz).limit_denominator(10**6)
        self.period_num = period.numerator
        self.period_den = period.denominator
        self.period_s = float(period) * 1e-9

    # -----------------------------------------------------------------------------------------------
    def run(self, duration_s: float) -> RunReport:
        if not (isinstance(duration_s, (int, float)) and math.isfinite(duration_s) and duration_s > 0):
            raise InputError(
                "--duration", "duration", "must be a positive number of seconds", value=duration_s, unit="s"
            )
        n_total = max(1, int(round(duration_s / self.period_s)))
        rt = self.runtime
        slots = max(1, min(n_total, self.record_cap))
        rec_k = np.full(slots, -1, dtype=np.int64)
        rec = np.zeros((slots, F.N_REC))
        H, A, hists = Histogram.stacked(F.N_REC)
        rep = RunReport(
            rig=rt.name,
            pacing=self.pacing,
            period_s=self.period_s,
            steps_per_frame=self.steps,
            n_actuators=rt.n_actuators,
            n_servos=rt.n_servos,
            policy=self.policy.mode,
            frames_total=n_total,
            sleep_method=getattr(self.clock, "method", type(self.clock).__name__),
            spin_us=self.spin_us,
            tick_hz=rt.calibration.tick_hz,
            record_k=rec_k,
            record=rec,
        )
        # warm the compiled paths (and the caches) outside the timed loop, without touching the
        # models: a zero-row call of the frame kernel and a record into a scratch ring
        self._warm(H, A)
        rt.step_hist.reset()
        settings = RealtimeSettings(self.realtime, self.priority, self.cpu, self.lock_memory)
        gc_was = gc.isenabled()
        with settings as rtrep:
            rep.scheduler = rtrep.scheduler
            rep.realtime = {**rtrep.to_dict(), "summary": rtrep.summary()}
            gc.collect()
            gc.disable()
            try:
                self._loop(rep, n_total, rec_k, rec, H, A)
            finally:
                if gc_was:
                    gc.enable()
        # statistics (allocation is fine from here on)
        step = rt.step_hist.summary(1e-3)
        rep.tet_step_us = step
        rep.lateness_us = hists[F.R_LATE].summary(1e-3)
        rep.tet_frame_us = hists[F.R_TET].summary(1e-3)
        rep.idle_us = hists[F.R_IDLE].summary(1e-3)
        rep.work_us = hists[F.R_WORK].summary(1e-3)
        rep.sleep_overshoot_us = hists[F.R_SLEEP].summary(1e-3)
        rep.max_lateness_us = rep.lateness_us["max"] if rep.frames else 0.0
        busy = hists[F.R_TET].total
        rep.cpu_utilisation = busy / max(rep.elapsed_s * 1e9, 1.0)
        rep.input_counts = rt.input_counts()
        rep.health_counts = rt.health_counts()
        rep.kernel = getattr(rt, "kernel", "")
        rep.dc_network = rt.network_summary() if hasattr(rt, "network_summary") else {}
        return rep

    def _warm(self, H, A) -> None:
        self.runtime.warm()
        k0 = np.zeros(1, dtype=np.int64)
        r0 = np.zeros((1, F.N_REC))
        h0, a0, _ = Histogram.stacked(F.N_REC)
        F.record_frame(k0, r0, 0, 0, 0.0, 0.0, 0.0, 0.0, -1.0, h0, a0)

    def _status_line(self, rep, now, t0, A) -> None:
        rt = self.runtime
        sa = rt.step_hist.acc
        tet_step = sa[T.A_SUM] / sa[T.A_COUNT] * 1e-3 if sa[T.A_COUNT] else math.nan
        n = A[F.R_TET, T.A_COUNT]
        tet_frame = A[F.R_TET, T.A_SUM] / n * 1e-3 if n else math.nan
        el = (now - t0) * 1e-9
        cpu = A[F.R_TET, T.A_SUM] / max(now - t0, 1) * 100.0
        late = A[F.R_LATE, T.A_MAX] * 1e-3 if n else 0.0
        tty = self._status_tty
        self.status.write(
            ("\r" if tty else "") + f"[rt {rt.name}] {el:7.2f}/{rep.frames_total * self.period_s:.2f} s  "
            f"TET step {tet_step:6.3f} us  frame {tet_frame:8.2f} us  CPU {cpu:5.2f} %  "
            f"late max {late:8.1f} us  overruns {rep.overruns}  skipped {rep.skipped} "
            + ("" if tty else "\n")
        )
        self.status.flush()

    def _loop(self, rep, n_total, rec_k, rec, H, A) -> None:
        rt = self.runtime
        clock = self.clock.now
        sleep_until = self.clock.sleep_until
        frame = rt.frame
        record = F.record_frame
        hook = self.frame_hook
        num, den = self.period_num, self.period_den
        margin = int(self.spin_us * 1000.0)
        steps = self.steps
        dt_frame = self.period_s
        ns_tick = rt.ns_per_tick
        skip = self.policy.mode == "skip"
        stop_after = self.policy.stop_after
        status = self.status
        status_every = max(1, int(round(self.status_interval_s / self.period_s)))
        next_status = status_every
        k = 0
        executed = 0
        overruns = 0
        skipped = 0
        max_over = 0
        end = 0
        t0 = clock() + 2 * (num // den) + 1_000_000  # start 1 ms + 2 periods from now
        rep.t0_ns = t0
        if self.start_hook is not None:
            self.start_hook(rep)
        try:
            while k < n_total:
                release = t0 + (k * num) // den
                now = clock()
                slept = -1.0
                if now < release:
                    target = release - margin
                    if target > now:
                        sleep_until(target)
                        now = clock()
                        slept = float(now - target)
                    while now < release:
                        now = clock()
                wake = now
                if hook is not None:
                    hook(k, rt)
                ticks = frame(k * dt_frame, steps)
                end = clock()
                deadline = t0 + ((k + 1) * num) // den
                over = end - deadline
                record(
                    rec_k,
                    rec,
                    executed,
                    k,
                    float(wake - release),
                    float(end - wake),
                    float(-over if over < 0 else 0),
                    ticks * ns_tick,
                    slept,
                    H,
                    A,
                )
                if executed == 0:
                    rep.first_frame_end_ns = end
                executed += 1
                k += 1
                if over > 0:
                    overruns += 1
                    if over > max_over:
                        max_over = over
                    if stop_after is not None and overruns >= stop_after:
                        rep.stop_reason = f"stopped after {overruns} overrun(s) (policy)"
                        break
                    if skip:
                        # resume at the first grid point at or after the end of the late frame
                        j = -((-(end - t0) * den) // num)
                        if j > n_total:
                            j = n_total
                        if j > k:
                            skipped += j - k
                            k = j
                if status is not None and executed >= next_status:
                    next_status += status_every
                    rep.frames, rep.overruns, rep.skipped = executed, overruns, skipped
                    self._status_line(rep, end, t0, A)
        except KeyboardInterrupt:
            rep.stop_reason = "interrupted"
        rep.frames = executed
        rep.overruns = overruns
        rep.skipped = skipped
        rep.not_run = n_total - executed - skipped
        rep.max_overrun_us = max_over * 1e-3
        rep.elapsed_s = max(end - t0, 0) * 1e-9
        if status is not None and self._status_tty:
            self._status_line(rep, end if end else clock(), t0, A)
            status.write("\n")
            status.flush()


def run_rig(rig="half_wing", duration_s: float = 10.0, pacing: str = "frame", **kw) -> RunReport:
    """Load (name, path or Rig), build and run a rig; keyword arguments go to :class:`Executive`."""
    from ironbird.rt.rig import Rig, load_rig

    if not isinstance(rig, Rig):
        if rig is None:
            rig = "single" if pacing == "step" else "half_wing"
        rig = load_rig(rig)
    return Executive(rig.build(), pacing=pacing, **kw).run(duration_s)


def realtime_check(
    duration_s: float = 1.0, slack_s: float = 0.5, realtime: bool = True, clock=None
) -> list[dict]:
    """Wall-clock goals of the executive on the real clock (``ironbird bench``; the tests run on
    a virtual clock and cannot assert them): a rig of 3 EMAs (full, lean, reference) and 2 servos
    runs ``duration_s`` and ends within ``slack_s`` of its last release, with every frame of the
    grid executed (no overrun, nothing skipped)."""
    from ironbird.rt.rig import parse_rig

    doc = {
        "rig": {"name": "check3"},
        "actuator": [
            {"name": f"ema_{i}", "level": lvl, "rod_position_m": 0.001 * i}
            for i, lvl in enumerate(["full", "lean", "reference"])
        ],
        "servo": [{"name": f"servo_{j}"} for j in range(2)],
    }
    rep = Executive(parse_rig(doc, "<realtime check>").build(), realtime=realtime, clock=clock).run(
        duration_s
    )
    last_release = (rep.frames_total - 1) * rep.period_s
    return [
        {
            "goal": f"executive: {duration_s:g} s of 3 EMAs + 2 servos on the real clock ends within "
            f"{slack_s:g} s of its last release [s]",
            "value": rep.elapsed_s,
            "met": last_release <= rep.elapsed_s < last_release + slack_s,
        },
        {
            "goal": "executive: every frame of that run executed on time (overruns + skipped)",
            "value": rep.overruns + rep.skipped,
            "met": rep.overruns == 0 and rep.frames == rep.frames_total,
        },
    ]
