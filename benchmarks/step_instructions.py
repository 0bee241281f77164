"""Instructions per real-time step, counted by callgrind: a figure that does not depend on the load.

    python benchmarks/step_instructions.py [--level full] [--n 2000 20000] [--src DIR ...]

For each source tree (default: the ironbird this interpreter imports; ``--src DIR`` names the
``src/`` folder of another checkout, e.g. ``git archive BASE src | tar -x -C DIR``), copied to a
temporary folder first (later edits do not disturb the run), it runs the scalar
step (``core.drivers.run.run_silent``) on the flight_profile inputs at the model's step rate for
two run lengths N under ``valgrind --tool=callgrind --instr-atstart=no``.  Instrumentation is
switched on and off around the one compiled call by client requests (``CALLGRIND_START_`` /
``STOP_INSTRUMENTATION`` from ``<valgrind/callgrind.h>``, in a small C shim compiled here and
called through ctypes), so nothing else is counted and nothing waits on the clock: the count is the
same on a loaded machine.  The instructions per step are the difference of the two totals divided
by the difference of N (the shim's own calls and the call overhead cancel).

The machine code is fixed by ``NUMBA_CPU_NAME`` (default haswell, which Valgrind decodes) and a
Numba cache of its own (``--cache DIR``, default ``$TMPDIR/ironbird-instr-cache/<tree digest>``),
warmed by an uninstrumented run first, so that Valgrind never runs the compiler.  Needs valgrind and
a C compiler (``cc``).  Prints one JSON line per source tree, plus the ratio to the first tree.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

SHIM = r"""
#include <valgrind/callgrind.h>
void ib_start(void) { CALLGRIND_START_INSTRUMENTATION; }
void ib_stop(void) { CALLGRIND_STOP_INSTRUMENTATION; }
void ib_dump(void) { CALLGRIND_DUMP_STATS; }
"""

CHILD = r"""
import ctypes, json, sys
import numpy as np
level, shim, ns = sys.argv[1], sys.argv[2], [int(a) for a in sys.argv[3:]]
from ironbird.core import layout as L
from ironbird.core.drivers.run import run_silent
from ironbird.scenarios import load_scenario
from ironbird.sim.model import Model
m = Model(level=level)
rate = float(1.0 / m.coefficients[L.C_DT])
sc = load_scenario("flight_profile")
u = np.ascontiguousarray(sc.inputs_at(np.arange(max(ns) + 10) / rate))
run_silent(m.x, m.ks, u[:10], m.coefficients, m.flags, m.y)  # load from the cache (or compile)
lib = ctypes.CDLL(shim)
x0, ks0, sums = m.x.copy(), m.ks.copy(), []
for n in ns:  # each run from the same state over the first n steps: the runs differ by steps only
    m.x[:] = x0
    m.ks[:] = ks0
    body = np.ascontiguousarray(u[10 : 10 + n])
    lib.ib_start()
    run_silent(m.x, m.ks, body, m.coefficients, m.flags, m.y)
    lib.ib_stop()
    lib.ib_dump()
    sums.append(float(m.x.sum()))
print(json.dumps({"checksum": sums}))
"""


def _shim(tmp: Path) -> Path:
    c = tmp / "ib_callgrind.c"
    so = tmp / "ib_callgrind.so"
    c.write_text(SHIM)
    subprocess.run(["cc", "-O1", "-shared", "-fPIC", "-o", str(so), str(c)], check=True)
    return so


def _tree_digest(src: Path) -> str:
    h = hashlib.sha256()
    for p in sorted((src / "ironbird").rglob("*.py")):
        h.update(p.read_bytes())
    return h.hexdigest()[:16]


def _env(src: Path | None, cache: Path, cpu: str) -> dict:
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = str(src) + os.pathsep + env.get("PYTHONPATH", "")
    env["NUMBA_CACHE_DIR"] = str(cache)
    env["NUMBA_CPU_NAME"] = cpu
    env.pop("NUMBA_DISABLE_JIT", None)
    return env


def _total_ir(path: Path) -> int:
    """The ``totals:`` line of one callgrind dump: the events since the previous dump."""
    for line in path.read_text().splitlines():
        m = re.match(r"totals:\s+(\d+)", line)
        if m:
            return int(m.group(1))
    raise RuntimeError(f"{path}: no totals line in the callgrind output")


def measure(src: Path | None, level: str, ns: tuple[int, int], cpu: str, cache_root: Path, tmp: Path) -> dict:
    import ironbird

    tree = src if src is not None else Path(ironbird.__file__).resolve().parent.parent
    # a snapshot of the package, so that edits while Valgrind runs change neither the code
    # measured nor the Numba cache it loads (the cache is keyed by the sources' digest)
    snap = tmp / f"src-{_tree_digest(tree)}"
    if not snap.exists():
        shutil.copytree(tree / "ironbird", snap / "ironbird", ignore=shutil.ignore_patterns("__pycache__"))
    cache = cache_root / _tree_digest(snap)
    env = _env(snap, cache, cpu)
    shim = _shim(tmp)
    child = [sys.executable, "-c", CHILD]
    print(f"[{tree}] warming the Numba cache ({cpu}) ...", file=sys.stderr, flush=True)
    warm = subprocess.run(child + [level, str(shim), "10"], env=env, capture_output=True, text=True)
    if warm.returncode != 0:
        raise RuntimeError(warm.stderr)
    out = tmp / f"cg.{os.getpid()}.out"
    print(f"[{tree}] callgrind, {ns[0]} and {ns[1]} steps ...", file=sys.stderr, flush=True)
    r = subprocess.run(
        ["valgrind", "--tool=callgrind", "--instr-atstart=no", f"--callgrind-out-file={out}"]
        + child
        + [level, str(shim), str(ns[0]), str(ns[1])],
        env=env,
        capture_output=True,
        text=True,
    )
    if r.returncode != 0:
        raise RuntimeError(r.stderr[-4000:])
    # one dump per run (``CALLGRIND_DUMP_STATS``: out.1, out.2), then the empty one at exit
    parts = sorted(tmp.glob(out.name + ".*"), key=lambda f: int(f.suffix[1:]))
    if len(parts) < 2:
        raise RuntimeError(f"expected two callgrind dumps, found {[f.name for f in parts]}")
    totals = [_total_ir(f) for f in parts[:2]]
    checks = json.loads(r.stdout.strip().splitlines()[-1])["checksum"]
    for f in tmp.glob(out.name + "*"):
        f.unlink()
    per_step = (totals[1] - totals[0]) / (ns[1] - ns[0])
    return {
        "src": str(tree),
        "level": level,
        "cpu": cpu,
        "n": list(ns),
        "instructions": totals,
        "instructions_per_step": round(per_step, 1),
        "checksum": checks,
    }


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--level", default="full")
    ap.add_argument("--n", nargs=2, type=int, default=[2000, 20000], metavar=("N1", "N2"))
    ap.add_argument("--src", action="append", type=Path, help="src/ folder of a checkout (repeatable)")
    ap.add_argument("--cpu", default="haswell", help="NUMBA_CPU_NAME (default haswell)")
    ap.add_argument("--cache", type=Path, default=Path(tempfile.gettempdir()) / "ironbird-instr-cache")
    a = ap.parse_args(argv)
    if a.n[1] <= a.n[0]:
        ap.error("--n: N2 must exceed N1")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for src in a.src or [None]:
            rows.append(measure(src, a.level, (a.n[0], a.n[1]), a.cpu, a.cache, Path(tmp)))
            print(json.dumps(rows[-1]), flush=True)
    if len(rows) > 1:
        base = rows[0]["instructions_per_step"]
        print(json.dumps({"ratio_to_first": [round(r["instructions_per_step"] / base, 4) for r in rows]}))


if __name__ == "__main__":
    main()
