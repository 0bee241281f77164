"""Killing the browser and the console mid-run changes nothing in the real-time loop.

The loop runs on the virtual clock (its statistics are exact and repeatable); at frame 100 a
frame hook starts nothing, it only waits while a console process attached to the loop's ring
serves a headless chromium that shows the live tiles, then kills both with SIGKILL and lets the
loop go on.  The run's frame records (lateness, TET, idle, sleep of every frame), its counts and
every model state are then bit-for-bit those of the same run without any console."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from console_helpers import get_json as _get
from console_helpers import small_rig as _rig
from console_helpers import wait as _wait

from ironbird.console.launch import TOKEN_ENV, free_tcp_port, subprocess_env
from ironbird.rt import Executive
from ironbird.rt import frame as F
from ironbird.rt import telemetry as TM
from ironbird.rt.timebase import VirtualClock

pytestmark = pytest.mark.slow


def _descendants(pid: int) -> list[int]:
    kids: dict[int, list[int]] = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as fh:
                    ppid = int(fh.read().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            kids.setdefault(ppid, []).append(int(d))
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        for c in kids.get(p, []):
            out.append(c)
            todo.append(c)
    return out


def _run(pub=None, hook=None):
    rt = _rig().build()
    stepped = rt
    if pub is not None:
        pub = pub(rt)
        stepped = pub.wrap(rt)
    clock = VirtualClock(read_ns=1_000)
    holder = {}
    ex = Executive(
        stepped,
        realtime=False,
        clock=clock,
        frame_hook=hook,
        start_hook=None if pub is None else (lambda rep: pub.attach(rep, *holder["grid"])),
    )
    holder["grid"] = (ex.period_num, ex.period_den)
    return ex, rt, pub


def test_killing_the_browser_and_the_console_mid_run_leaves_the_loop_unchanged(browser_factory):
    port = free_tcp_port()
    state = {}
    env = subprocess_env()
    env.pop(TOKEN_ENV, None)

    def make_pub(rt):
        pub = TM.TelemetryPublisher(rt, slots=1024)  # every one of the 500 frames stays in the ring
        cmd = [
            sys.executable,
            "-m",
            "ironbird",
            "console",
            "--attach",
            pub.name,
            "--bind",
            f"127.0.0.1:{port}",
        ]
        state["console"] = subprocess.Popen(cmd, env=env, stderr=subprocess.DEVNULL)
        return pub

    def hook(k, rt):
        if k != 100:
            return
        url = f"http://127.0.0.1:{port}/"
        _wait(lambda: _get(url + "api/state")["tiles"].get("frame", -1) >= 99, timeout_s=120, what="console")
        d = browser_factory()
        d.get(url)
        _wait(
            lambda: d.find_element("css selector", "#tile-ema_0 [data-sig=x]").text not in ("", "\u2013"),
            what="live tiles in the browser",
        )
        state["shown"] = float(d.find_element("id", "frame").text)
        # kill -9 the browser (every process under its driver) and the console, mid-run
        drv = d.service.process.pid
        for pid in _descendants(drv) + [drv, state["console"].pid]:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        state["console"].wait(timeout=30)
        t_end = time.monotonic() + 30
        while any(os.path.exists(f"/proc/{p}") for p in [drv]) and time.monotonic() < t_end:
            time.sleep(0.1)
        state["killed_at"] = k

    ex, rt, pub = _run(make_pub, hook)
    try:
        seg = TM.Segment.attach(pub.name)
        rep = ex.run(1.0)
        assert state["killed_at"] == 100 and state["shown"] >= 0
        assert state["console"].returncode == -signal.SIGKILL
        ref_ex, ref_rt, _ = _run()
        ref = ref_ex.run(1.0)
        # the loop's statistics: identical, frame by frame
        assert rep.frames == ref.frames == rep.frames_total == 500
        assert rep.overruns == ref.overruns == 0 and rep.skipped == ref.skipped == 0
        k, rec = rep.records()
        k0, rec0 = ref.records()
        virtual = [F.R_LATE, F.R_TET, F.R_IDLE, F.R_SLEEP]  # R_WORK: the CPU's cycle counter
        assert np.array_equal(k, k0) and np.array_equal(rec[:, virtual], rec0[:, virtual])
        assert rep.tet_frame_us == ref.tet_frame_us and rep.lateness_us == ref.lateness_us
        # the models: bit for bit
        for name in ("X", "KS", "U", "Y"):
            assert np.array_equal(getattr(rt.batch, name), getattr(ref_rt.batch, name)), name
        assert np.array_equal(rt.servos.S, ref_rt.servos.S)
        # the ring's writer went on after its reader died: every frame published
        assert seg.header[TM.H_WRITTEN] == 500
        rows = TM.RingReader(seg).read()
        assert np.array_equal(rows[:, TM.F_SEQ], np.arange(500))
        seg.close()
    finally:
        if state.get("console") is not None and state["console"].poll() is None:
            state["console"].kill()
        pub.close()
