"""The real-time executive: frame grid, overrun detection and policies, accounting, bad input.

Every run here is on a :class:`VirtualClock` (time moves only when the loop sleeps, when it reads
the clock -- 1 us per reading -- or when a frame hook advances it), so every count, every
lateness and every overrun is exact and independent of the machine's load.  One short run on the
real clock checks only what no load can change (accounting; never before the release)."""

import io
import math

import numpy as np
import pytest

from ironbird.core import layout as L
from ironbird.errors import InputError
from ironbird.rt import Executive, OverrunPolicy, parse_rig
from ironbird.rt import frame as F
from ironbird.rt.timebase import VirtualClock

PERIOD_NS = 2_000_000
READ_NS = 1_000  # the virtual clock's cost of one reading


def _rig(n_act=3, servos=0):
    doc = {
        "rig": {"name": f"test{n_act}"},
        "actuator": [
            {"name": f"ema_{i}", "level": lvl, "rod_position_m": 0.001 * i}
            for i, lvl in zip(range(n_act), ["full", "lean", "reference", "V9"] * 3)
        ],
        "servo": [{"name": f"servo_{j}"} for j in range(servos)],
    }
    return parse_rig(doc, "<test>")


@pytest.fixture(scope="module")
def runtime3():
    return _rig(3, servos=2).build()


def _virtual(rt, **kw):
    clock = VirtualClock(read_ns=READ_NS)
    return Executive(rt, realtime=False, clock=clock, **kw), clock


def _slow_hook(clock, frame_index, work_ns):
    """Frame ``frame_index`` takes ``work_ns`` of (virtual) time."""

    def hook(k, rt):
        if k == frame_index:
            clock.advance(work_ns)

    return hook


def test_three_actuators_run_one_second_with_every_frame_accounted(runtime3):
    rt = runtime3
    steps0 = rt.batch.KS[:, L.K_STEP].copy()
    ex, _clock = _virtual(rt)
    rep = ex.run(1.0)
    assert rep.frames_total == 500
    assert rep.frames == 500 and rep.skipped == rep.not_run == rep.overruns == 0
    # every executed frame advanced every EMA and servo by 24 steps
    assert np.all(rt.batch.KS[:, L.K_STEP] - steps0 == 24 * 500)
    assert rep.tet_step_us["count"] == 3 * 24 * 500
    k, rec = rep.records()
    assert np.array_equal(k, np.arange(500))
    # the absolute sleep ends 200 us (spin_us) before each release, the spin reaches it exactly:
    # no frame starts before or after its release, the grid does not drift
    assert np.all(rec[:, F.R_LATE] == 0.0)
    assert np.all(rec[:, F.R_SLEEP] == READ_NS)  # one reading after each sleep
    assert np.all(rec[:, F.R_TET] == READ_NS)  # the frame's work takes no virtual time
    assert np.all(rec[:, F.R_IDLE] == PERIOD_NS - READ_NS)
    # the last frame is released 998 ms after t0 and ends one reading later
    assert rep.elapsed_s == pytest.approx(0.998 + READ_NS * 1e-9, abs=1e-12)
    assert rep.cpu_utilisation == pytest.approx(500 * READ_NS / (rep.elapsed_s * 1e9))
    assert rep.scheduler.startswith("SCHED_OTHER") and rep.sleep_method == "virtual clock"
    assert rep.max_lateness_us == pytest.approx(rep.lateness_us["max"])


def test_injected_slow_frame_is_an_overrun_and_skip_keeps_the_grid(runtime3):
    ex, clock = _virtual(runtime3)
    ex.frame_hook = _slow_hook(clock, 20, 5_000_000)
    rep = ex.run(0.2)
    # frame 20 ends 40 ms + 5 ms + one reading after t0: 3.001 ms after its deadline (42 ms)
    assert rep.overruns == 1 and rep.max_overrun_us == pytest.approx(3001.0)
    k, rec = rep.records()
    i = int(np.nonzero(k == 20)[0][0])
    assert rec[i, F.R_TET] == 5_000_000 + READ_NS and rec[i, F.R_IDLE] == 0.0
    # skip: the next frame executed is the first grid point at or after 45.001 ms: frame 23
    assert k[i + 1] == math.ceil((20 * PERIOD_NS + rec[i, F.R_TET]) / PERIOD_NS) == 23
    assert rep.skipped == 2 and rep.frames == 98 and rep.not_run == 0
    assert rec[i + 1, F.R_LATE] == 0.0  # back on the grid at once
    assert set(k) == set(range(100)) - {21, 22}


def test_overrun_boundary_is_exact(runtime3):
    # a frame whose work ends exactly at its deadline is not an overrun; one ns later it is
    ex, clock = _virtual(runtime3)
    ex.frame_hook = _slow_hook(clock, 5, PERIOD_NS - READ_NS)
    rep = ex.run(0.04)
    assert rep.overruns == 0 and rep.skipped == 0 and rep.frames == 20
    ex, clock = _virtual(runtime3)
    ex.frame_hook = _slow_hook(clock, 5, PERIOD_NS - READ_NS + 1)
    rep = ex.run(0.04)
    assert rep.overruns == 1 and rep.max_overrun_us == pytest.approx(1e-3)
    assert rep.skipped == 1 and rep.frames == 19  # frame 6 dropped, frame 7 on time
    assert 6 not in rep.records()[0]


def test_catchup_runs_the_missed_frames(runtime3):
    ex, clock = _virtual(runtime3, policy=OverrunPolicy("catchup"))
    ex.frame_hook = _slow_hook(clock, 20, 5_000_000)
    rep = ex.run(0.2)
    assert rep.skipped == 0 and rep.frames == rep.frames_total == 100
    k, rec = rep.records()
    assert np.array_equal(k, np.arange(100))
    # frame 20 ends at 45.001 ms; 21 (deadline 44 ms) runs at once and overruns too; 22 (deadline
    # 46 ms) ends at 45.005 ms, in time; 23 is released on the grid again
    assert rep.overruns == 2
    assert rec[21, F.R_LATE] == 3_000_000 + 2 * READ_NS
    assert rec[22, F.R_LATE] == 1_000_000 + 4 * READ_NS
    assert rec[23, F.R_LATE] == 0.0
    assert rep.max_overrun_us == pytest.approx(3001.0)


def test_stop_after_n_overruns(runtime3):
    ex, clock = _virtual(runtime3, policy=OverrunPolicy("skip", stop_after=1))
    ex.frame_hook = _slow_hook(clock, 10, 5_000_000)
    rep = ex.run(0.2)
    assert rep.overruns == 1 and rep.stop_reason and "overrun" in rep.stop_reason
    assert rep.frames == 11 and rep.skipped == 0 and rep.not_run == 89


def test_bad_inputs_never_stop_the_loop(runtime3):
    rt = runtime3
    before = rt.input_counts()

    def poison(k, r):
        if k % 10 == 5:
            r.batch.U[0, L.INPUT_NAMES.index("hinge_moment_nm")] = math.nan
            r.batch.U[1, L.INPUT_NAMES.index("mode")] = 7.0
            r.servos.U[0, 0] = math.inf

    rt.drive = False  # inputs stay as the hook leaves them
    try:
        ex, _ = _virtual(rt, frame_hook=poison)
        rep = ex.run(0.1)
    finally:
        rt.drive = True
    assert rep.frames == rep.frames_total == 50 and rep.overruns == 0
    after = rep.input_counts
    assert after["nonfinite_inputs"] > before["nonfinite_inputs"]
    assert after["clamped_inputs"] > before["clamped_inputs"]
    assert np.all(np.isfinite(rt.batch.X[:, : L.S_U0]))


def test_step_pacing_runs_one_model_on_its_step_grid():
    rt = _rig(1).build()
    ex, _clock = _virtual(rt, pacing="step")
    rep = ex.run(0.05)
    assert rep.steps_per_frame == 1 and rep.frames_total == 600
    assert rep.frames == 600 and rep.skipped == rep.overruns == 0
    assert rt.batch.KS[0, L.K_STEP] == 600
    assert rep.period_s == pytest.approx(1 / 12000)
    # releases t0 + floor(k * 1e9 / 12000) ns: the fractional period does not drift
    assert np.all(rep.records()[1][:, F.R_LATE] == 0.0)
    assert rep.elapsed_s * 1e9 == pytest.approx(599 * 1e9 / 12000 + READ_NS, abs=1.0)


def test_step_pacing_refuses_a_multi_actuator_rig(runtime3):
    with pytest.raises(InputError, match="step pacing runs one model"):
        Executive(runtime3, pacing="step")


@pytest.mark.parametrize("bad", [{"mode": "later"}, {"stop_after": 0}, {"stop_after": 1.5}])
def test_policy_errors(bad):
    with pytest.raises(InputError):
        OverrunPolicy(**bad)


def test_duration_and_pacing_errors(runtime3):
    with pytest.raises(InputError, match="pacing"):
        Executive(runtime3, pacing="frames")
    with pytest.raises(InputError, match="positive"):
        Executive(runtime3, realtime=False).run(-1.0)


def test_status_line_is_written(runtime3):
    buf = io.StringIO()
    ex, _ = _virtual(runtime3, status=buf, status_interval_s=0.02)
    ex.run(0.1)
    text = buf.getvalue()
    # one line per 10 executed frames (20 ms), not a tty: one line each
    assert text.count("[rt test3]") == 5 and text.count("\n") == 5
    assert "overruns 0" in text and "TET step" in text


@pytest.mark.realtime
def test_real_clock_run_accounts_for_every_frame(runtime3):
    # on the real clock only what no load can change: every frame is executed or skipped, none
    # starts before its release, and the run cannot be shorter than its grid.  How late and how
    # long it may be is a benchmark goal (``ironbird bench``: real-time executive check).
    rep = Executive(runtime3, realtime=False).run(0.2)
    assert rep.frames + rep.skipped == rep.frames_total == 100 and rep.not_run == 0
    k, rec = rep.records()
    assert len(k) == rep.frames and np.all(np.diff(k) >= 1)
    assert np.all(rec[:, F.R_LATE] >= 0) and rep.elapsed_s >= 0.198
    assert "TIMER_ABSTIME" in rep.sleep_method or "time.sleep" in rep.sleep_method


def test_realtime_check_goals_on_virtual_time():
    # the bench's wall-clock goals (``ironbird bench``), evaluated here on virtual time: met
    from ironbird.rt.executive import realtime_check

    goals = realtime_check(0.2, slack_s=0.5, realtime=False, clock=VirtualClock(read_ns=READ_NS))
    assert [g["met"] for g in goals] == [True, True]
    assert goals[0]["value"] == pytest.approx(0.198 + READ_NS * 1e-9, abs=1e-12)
    assert goals[1]["value"] == 0
    late = realtime_check(0.2, slack_s=1e-9, realtime=False, clock=VirtualClock(read_ns=READ_NS))
    assert [g["met"] for g in late] == [False, True]  # one clock read past the last release
