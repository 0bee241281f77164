"""Does the operator console disturb the real-time loop?  TET per frame of the half wing with and
without the console and two browsers connected, interleaved in one run.

    python benchmarks/console_isolation.py [--seconds 60] [--block 10] [--no-realtime] [--json F]
    python benchmarks/console_isolation.py --frame-call 20000       # the loop's own cost, CPU time
    python benchmarks/console_isolation.py --instructions 2000      # the same, counted by callgrind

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


def frame_call(rig: str, n: int, slots=None) -> int:
    """The publisher's own cost back to back: N calls of ``RigRuntime.frame`` without the console
    (the plain compiled frame) and N with it (the publisher's frame: mailbox poll, seqlock words,
    the compiled frame with the copy), alternating in rounds of N/10 (the runtime's telemetry hook
    is taken off and put back between rounds), medians of each call's wall time and of its thread
    CPU time (``CLOCK_THREAD_CPUTIME_ID``: what the machine's load does not add)."""
    from ironbird.rt.rig import load_rig
    from ironbird.rt.telemetry import TelemetryPublisher

    rt = load_rig(rig).build()
    pub = TelemetryPublisher(rt, **({"slots": slots} if slots else {}))
    wrapped = pub.wrap(rt)
    pub.attach(type("NoRecords", (), {"record_k": None})(), 2_000_000, 1)
    hook = rt.telemetry
    wall = {"runtime": [], "publisher": []}
    cpu = {"runtime": [], "publisher": []}
    k = 0
    pc, tt = time.perf_counter_ns, time.thread_time_ns
    for _ in range(10):
        for name, f in (("runtime", rt.frame), ("publisher", wrapped.frame)):
            rt.telemetry = None if name == "runtime" else hook
            rt._args = None
            f(k * 0.002)  # the arguments are built again once
            k += 1
            for _ in range(max(1, n // 10)):
                c0 = tt()
                t0 = pc()
                f(k * 0.002)
                t1 = pc()
                c1 = tt()
                wall[name].append(t1 - t0)
                cpu[name].append(c1 - c0)
                k += 1
    rt.telemetry = hook
    pub.close()
    for what, d in (("wall", wall), ("thread CPU", cpu)):
        a, b = (float(np.median(d[c])) * 1e-3 for c in ("runtime", "publisher"))
        print(f"frame call, rig {rig}, ring {pub._slots} slots, {n} calls each, median {what}: "
              f"without the console {a:.2f} us, with the publisher {b:.2f} us "
              f"({b - a:+.2f} us, {(b / a - 1) * 100:+.1f} %)")  # fmt: skip
    return 0


INSTR_CHILD = r"""
import ctypes, json, sys
from ironbird.rt.rig import load_rig
from ironbird.rt.telemetry import TelemetryPublisher
rig, shim, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
slots = [int(a) for a in sys.argv[4:]]
lib = ctypes.CDLL(shim)
rt = load_rig(rig).build()
k = 0
def run(f, count):
    global k
    for _ in range(count):
        f(k * 0.002)
        k += 1
run(rt.frame, 50)
lib.ib_start(); run(rt.frame, n); lib.ib_stop(); lib.ib_dump()
no_rec = type("NoRecords", (), {"record_k": None})()
for s in slots:
    pub = TelemetryPublisher(rt, slots=s)
    w = pub.wrap(rt)
    pub.attach(no_rec, 2_000_000, 1)
    run(w.frame, 50)
    lib.ib_start(); run(w.frame, n); lib.ib_stop(); lib.ib_dump()
    pub.close()
print(json.dumps({"frames": k}))
"""


def instructions(rig: str, n: int, slots: list[int], ll: str, cpu: str) -> int:
    """Instructions and simulated cache misses per frame, without the console and with the
    publisher (for each ring size in ``slots``), counted by callgrind around N back-to-back frame
    calls each (``--cache-sim=yes``, last-level cache ``ll``): figures that do not depend on the
    machine's load.  The Python of the calls (the dispatch, the publisher's frame) is counted too;
    the compiled code is fixed by ``NUMBA_CPU_NAME`` (as ``benchmarks/step_instructions.py``)."""
    import re
    import tempfile
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    import step_instructions as SI

    import ironbird

    tree = Path(ironbird.__file__).resolve().parent.parent
    with tempfile.TemporaryDirectory() as tmp_s:
        tmp = Path(tmp_s)
        snap = tmp / "src"
        shutil.copytree(tree / "ironbird", snap / "ironbird", ignore=shutil.ignore_patterns("__pycache__"))
        cache = Path(tempfile.gettempdir()) / "ironbird-instr-cache" / SI._tree_digest(snap)
        env = SI._env(snap, cache, cpu)
        shim = SI._shim(tmp)
        child = [sys.executable, "-c", INSTR_CHILD, rig, str(shim)]
        print(f"warming the Numba cache ({cpu}) ...", file=sys.stderr, flush=True)
        subprocess.run(child + ["5", *map(str, slots)], env=env, check=True, capture_output=True)
        out = tmp / "cg.out"
        print(f"callgrind: {n} frames without the console, {n} with each of {slots} slots ...",
              file=sys.stderr, flush=True)  # fmt: skip
        r = subprocess.run(["valgrind", "--tool=callgrind", "--instr-atstart=no", "--cache-sim=yes",
                            f"--LL={ll}", f"--callgrind-out-file={out}", *child, str(n), *map(str, slots)],
                           env=env, capture_output=True, text=True)  # fmt: skip
        if r.returncode != 0:
            raise RuntimeError(r.stderr[-4000:])
        parts = sorted(tmp.glob("cg.out.*"), key=lambda f: int(f.suffix[1:]))[: 1 + len(slots)]
        rows = []
        for f in parts:
            text = f.read_text()
            events = re.search(r"^events:\s+(.+)$", text, re.M).group(1).split()
            totals = [int(v) for v in re.search(r"^totals:\s+(.+)$", text, re.M).group(1).split()]
            rows.append(dict(zip(events, totals)))
    names = ["without the console"] + [f"with the publisher, {s} slots" for s in slots]
    base = rows[0]
    print(f"callgrind, rig {rig}, {n} frames each, NUMBA_CPU_NAME={cpu}, LL {ll}: per frame")
    for name, row in zip(names, rows):
        per = {e: v / n for e, v in row.items()}
        extra = "" if row is base else f"  ({(row['Ir'] / base['Ir'] - 1) * 100:+.2f} % instructions)"
        print(f"  {name:34s}: instructions {per['Ir']:9.0f}, data writes {per.get('Dw', 0):7.0f}, "
              f"D1 write misses {per.get('D1mw', 0):6.1f}, LL write misses {per.get('DLmw', 0):6.1f}, "
              f"LL read misses {per.get('DLmr', 0):6.1f}{extra}")  # fmt: skip
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=60.0, help="seconds of frames per condition")
    ap.add_argument("--block", type=float, default=10.0, help="seconds per interleaved block")
    ap.add_argument("--rig", default="half_wing")
    ap.add_argument("--no-realtime", action="store_true", help="no SCHED_FIFO / pinning")
    ap.add_argument("--json", metavar="F", help="write the figures as JSON")
    ap.add_argument("--slots", type=int, default=None, help="ring slots (default: the publisher's, 256)")
    ap.add_argument(
        "--instructions",
        type=int,
        metavar="N",
        help="instead: count instructions and cache misses of N frame calls each under callgrind",
    )
    ap.add_argument(
        "--instr-slots", type=int, nargs="+", default=[256, 8192], help="ring sizes (--instructions)"
    )
    ap.add_argument("--ll", default="2097152,16,64", help="callgrind's last-level cache (size,assoc,line)")
    ap.add_argument("--cpu", default="haswell", help="NUMBA_CPU_NAME under callgrind")
    ap.add_argument(
        "--frame-call",
        type=int,
        metavar="N",
        help="instead: time N back-to-back frame calls with and without the publisher (median)",
    )
    args = ap.parse_args(argv)
    if args.instructions:
        return instructions(args.rig, args.instructions, args.instr_slots, args.ll, args.cpu)
    if args.frame_call:
        return frame_call(args.rig, args.frame_call, args.slots)

    from ironbird.console.launch import free_tcp_port, subprocess_env
    from ironbird.rt import frame as F
    from ironbird.rt.executive import Executive
    from ironbird.rt.rig import load_rig
    from ironbird.rt.telemetry import TelemetryPublisher

    rt = load_rig(args.rig).build()
    pub = TelemetryPublisher(rt, **({"slots": args.slots} if args.slots else {}))
    wrapped = pub.wrap(rt)
    hook = rt.telemetry  # the publisher's compiled frame: taken off the runtime for "without"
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
    cpu_ns = dict.fromkeys(conds, 0)
    with_lost = with_read = 0  # what the console lost / read while it ran (the "with" blocks)

    def console_counts():
        h = json.loads(urllib.request.urlopen(url + "api/state", timeout=30).read())["health"]
        return h.get("telemetry_lost", 0), h.get("frames_read", 0)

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
            rt.telemetry = None if cond == "without" else hook
            rt._args = None
            ex = Executive(stepped, realtime=not args.no_realtime)
            if cond != "without":
                grid = (ex.period_num, ex.period_den)
                ex.start_hook = lambda rep, grid=grid: pub.attach(rep, *grid)
            if cond == "with":
                lost0, read0 = console_counts()
            c0 = time.thread_time_ns()
            rep = ex.run(args.block)
            cpu_ns[cond] += time.thread_time_ns() - c0
            if cond == "with":
                lost1, read1 = console_counts()
                with_lost += lost1 - lost0
                with_read += read1 - read0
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
            "cpu_per_frame_us": cpu_ns[cond] * 1e-3 / max(frames[cond], 1),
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
        out[cond]["p50_change"] = b["p50"] / a["p50"] - 1.0
        out[cond]["cpu_change"] = out[cond]["cpu_per_frame_us"] / out["without"]["cpu_per_frame_us"] - 1.0
        out[cond]["p99_change"] = b["p99"] / a["p99"] - 1.0
        out[cond]["added_overruns"] = out[cond]["overruns"] - out["without"]["overruns"]
    out["console_frames_read_while_running"] = with_read
    out["console_frames_lost_while_running"] = with_lost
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
            f"p50 {t['p50']:.1f}  p99 {t['p99']:.1f}  max {t['max']:.1f}; overruns {out[cond]['overruns']}; "
            f"loop thread CPU per frame {out[cond]['cpu_per_frame_us']:.1f} us"
        )
    for cond in ("publisher", "with"):
        o = out[cond]
        print(
            f"  {cond} vs without: mean {o['mean_change'] * 100:+.1f} %, p50 {o['p50_change'] * 100:+.1f} %, "
            f"p99 {o['p99_change'] * 100:+.1f} %, CPU per frame {o['cpu_change'] * 100:+.1f} %, "
            f"overruns {o['added_overruns']:+d}"
        )
    print(f"  the console read {with_read} frames and lost {with_lost} while it ran (the 'with' blocks; "
          f"in all {out['console_frames_read']} read, {out['console_frames_lost']} lost: a stopped console "
          "falls a ring behind)")  # fmt: skip
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
