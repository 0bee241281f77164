"""Does the operator console disturb the real-time loop?  TET per frame of the half wing with and
without the console and two browsers connected, interleaved in one run.

    python benchmarks/console_isolation.py [--seconds 60] [--block 10] [--no-realtime] [--json F]

The loop runs in this process on the real clock (SCHED_FIFO and pinned when permitted, as
``ironbird rt``), in blocks of ``--block`` seconds, alternating:

* **without**: the plain runtime; the console process and the browsers are stopped (SIGSTOP),
* **publisher**: the runtime wrapped by the telemetry publisher (ring + mailbox,
  ``rt.telemetry``), the console and the browsers still stopped: the loop's own cost,
* **with**: the publisher, the console process (``ironbird console --attach``) and two headless
  chromium pages showing the console running (SIGCONT),

until each condition has ``--seconds`` of frames.  Interleaving puts both conditions under the
same machine load (other jobs come and go).  Prints TET per frame (mean, p50, p99, max) and the
overruns of each condition, the relative change of the mean and the p99, and what the console
saw (frames read, lost).  Needs the console and selenium (``pip install -e '.[test]'``) and
Debian's chromium + chromium-driver.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import urllib.request

import numpy as np


def _browser(url):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    for a in (
        "--headless=new",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-dev-shm-usage",
        "--window-size=1400,1900",
    ):
        opts.add_argument(a)
    opts.binary_location = shutil.which("chromium")
    d = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=opts)
    d.get(url)
    return d


def _tree(pid):
    kids = {}
    for p in os.listdir("/proc"):
        if p.isdigit():
            try:
                with open(f"/proc/{p}/stat") as fh:
                    kids.setdefault(int(fh.read().rsplit(")", 1)[1].split()[1]), []).append(int(p))
            except (OSError, ValueError, IndexError):
                pass
    out, todo = [pid], [pid]
    while todo:
        for c in kids.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _signal_all(pids, sig):
    for p in pids:
        try:
            os.kill(p, sig)
        except ProcessLookupError:
            pass


def frame_call(rig: str, n: int) -> int:
    """The publisher's own cost back to back: N calls of ``RigRuntime.frame`` and of the
    publisher's frame, alternating in rounds of N/10, medians of each call."""
    from ironbird.rt.rig import load_rig
    from ironbird.rt.telemetry import TelemetryPublisher

    rt = load_rig(rig).build()
    pub = TelemetryPublisher(rt)
    wrapped = pub.wrap(rt)
    pub.attach(type("NoRecords", (), {"record_k": None})(), 2_000_000, 1)
    times = {"runtime": [], "publisher": []}
    k = 0
    for _ in range(10):
        for name, f in (("runtime", rt.frame), ("publisher", wrapped.frame)):
            for _ in range(max(1, n // 10)):
                t = time.perf_counter_ns()
                f(k * 0.002)
                times[name].append(time.perf_counter_ns() - t)
                k += 1
    pub.close()
    a, b = (float(np.median(times[c])) * 1e-3 for c in ("runtime", "publisher"))
    print(f"frame call, rig {rig}, {n} calls each, median: RigRuntime.frame {a:.1f} us, "
          f"with the publisher {b:.1f} us ({b - a:+.2f} us, {(b / a - 1) * 100:+.1f} %)")  # fmt: skip
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="seconds of frames per condition")
    ap.add_argument("--block", type=float, default=10.0, help="seconds per interleaved block")
    ap.add_argument("--rig", default="half_wing")
    ap.add_argument("--no-realtime", action="store_true", help="no SCHED_FIFO / pinning")
    ap.add_argument("--json", metavar="F", help="write the figures as JSON")
    ap.add_argument("--slots", type=int, default=None, help="ring slots (default: the publisher's, 8192)")
    ap.add_argument(
        "--frame-call",
        type=int,
        metavar="N",
        help="instead: time N back-to-back frame calls with and without the publisher (median)",
    )
    args = ap.parse_args(argv)
    if args.frame_call:
        return frame_call(args.rig, args.frame_call)

    from ironbird.console.launch import free_tcp_port, subprocess_env
    from ironbird.rt import frame as F
    from ironbird.rt.executive import Executive
    from ironbird.rt.rig import load_rig
    from ironbird.rt.telemetry import TelemetryPublisher

    rt = load_rig(args.rig).build()
    pub = TelemetryPublisher(rt, **({"slots": args.slots} if args.slots else {}))
    wrapped = pub.wrap(rt)
    port = free_tcp_port()
    url = f"http://127.0.0.1:{port}/"
    cmd = [sys.executable, "-m", "ironbird", "console", "--attach", pub.name, "--bind", f"127.0.0.1:{port}"]
    console = subprocess.Popen(cmd, env=subprocess_env(), stderr=subprocess.DEVNULL)
    for _ in range(600):
        try:
            urllib.request.urlopen(url + "api/meta", timeout=2)
            break
        except OSError:
            time.sleep(0.2)
    browsers = [_browser(url), _browser(url)]
    procs = [*_tree(console.pid)]
    for b in browsers:
        procs += _tree(b.service.process.pid)
    print(
        f"console {url} (pid {console.pid}), 2 browsers; {len(procs)} processes to stop/continue",
        file=sys.stderr,
    )

    conds = ("without", "publisher", "with")
    tet = {c: [] for c in conds}
    over = dict.fromkeys(conds, 0)
    frames = dict.fromkeys(conds, 0)
    sched = ""
    n_blocks = max(1, int(round(args.seconds / args.block)))
    try:
        for i in range(3 * n_blocks):
            cond = conds[i % 3]
            if cond == "with":
                _signal_all(procs, signal.SIGCONT)
                time.sleep(1.0)  # the pages reconnect / catch up before the block is timed
            else:
                _signal_all(procs, signal.SIGSTOP)
            stepped = rt if cond == "without" else wrapped
            ex = Executive(stepped, realtime=not args.no_realtime)
            if cond != "without":
                grid = (ex.period_num, ex.period_den)
                ex.start_hook = lambda rep, grid=grid: pub.attach(rep, *grid)
            rep = ex.run(args.block)
            _, rec = rep.records()
            tet[cond].append(rec[:, F.R_TET] * 1e-3)
            over[cond] += rep.overruns
            frames[cond] += rep.frames
            sched = rep.scheduler
            print(
                f"block {i + 1}/{3 * n_blocks} {cond:9s}: {rep.frames} frames, TET mean "
                f"{rec[:, F.R_TET].mean() * 1e-3:7.1f} us "
                f"p99 {np.percentile(rec[:, F.R_TET], 99) * 1e-3:7.1f} us, "
                f"overruns {rep.overruns}",
                file=sys.stderr,
                flush=True,
            )
        _signal_all(procs, signal.SIGCONT)
        time.sleep(1.0)
        seen = json.loads(urllib.request.urlopen(url + "api/state", timeout=10).read())["health"]
    finally:
        _signal_all(procs, signal.SIGCONT)
        for b in browsers:
            try:
                b.quit()
            except Exception:
                pass
        console.terminate()
        console.wait(timeout=30)
        pub.close()
    out = {"rig": args.rig, "scheduler": sched, "block_s": args.block, "seconds_per_condition": args.seconds}
    for cond in conds:
        v = np.concatenate(tet[cond])
        out[cond] = {
            "frames": frames[cond],
            "overruns": over[cond],
            "tet_frame_us": {
                "mean": float(v.mean()),
                "p50": float(np.percentile(v, 50)),
                "p99": float(np.percentile(v, 99)),
                "max": float(v.max()),
            },
        }
    a = out["without"]["tet_frame_us"]
    for cond in ("publisher", "with"):
        b = out[cond]["tet_frame_us"]
        out[cond]["mean_change"] = b["mean"] / a["mean"] - 1.0
        out[cond]["p99_change"] = b["p99"] / a["p99"] - 1.0
        out[cond]["added_overruns"] = out[cond]["overruns"] - out["without"]["overruns"]
    out["console_frames_read"] = seen.get("frames_read")
    out["console_frames_lost"] = seen.get("telemetry_lost")
    print(
        f"console isolation, rig {args.rig}, {sched}, {n_blocks} x {args.block:g} s per condition, "
        "interleaved"
    )
    for cond in conds:
        t = out[cond]["tet_frame_us"]
        print(
            f"  {cond:9s}: {out[cond]['frames']} frames, TET per frame us mean {t['mean']:.1f}  "
            f"p50 {t['p50']:.1f}  p99 {t['p99']:.1f}  max {t['max']:.1f}; overruns {out[cond]['overruns']}"
        )
    for cond in ("publisher", "with"):
        o = out[cond]
        print(
            f"  {cond} vs without: mean {o['mean_change'] * 100:+.1f} %, "
            f"p99 {o['p99_change'] * 100:+.1f} %, "
            f"overruns {o['added_overruns']:+d}"
        )
    print(f"  the console read {out['console_frames_read']} frames, lost {out['console_frames_lost']}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
