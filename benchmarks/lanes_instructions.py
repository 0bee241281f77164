"""Instructions per lane-step of one kernel under callgrind, for comparing two trees.

    PYTHONPATH=<tree>/src python benchmarks/lanes_instructions.py [lanes|single|lanes,single]

The method of ``ironbird bench-batch --callgrind`` (``ironbird.bench.batch.measure_instructions``)
for the kernels named only: a warm-up without valgrind fills the ``haswell`` Numba cache, then 64
full-level instances of flight_profile recorded for 0.05 s and 0.15 s under ``valgrind
--tool=callgrind --instr-atstart=no`` (only the recorded call instrumented); the JIT code's
instructions of the two runs, differenced, over the extra lane-steps.  Prints each count and one
JSON line {kernel: instructions per lane-step}.
"""

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from ironbird.bench.batch import _jit_instructions, workload

kinds = sys.argv[1].split(",") if len(sys.argv) > 1 else ["lanes"]
instances = 64
durations = (0.05, 0.15)
env = dict(os.environ, NUMBA_CPU_NAME="haswell", NUMBA_CPU_FEATURES="", NUMBA_NUM_THREADS="1")
code = "import sys, json; from ironbird.bench.batch import record_once, callgrind_toggle as t; "
res = {}
with tempfile.TemporaryDirectory() as tmp:
    for kind in kinds:
        subprocess.run([sys.executable, "-c", code + f"record_once({kind!r}, 2, 0.004)"], env=env, check=True)
        counts = []
        for d in durations:
            out = Path(tmp) / f"cg.{kind}.{d}"
            run = code + f"print(json.dumps(record_once({kind!r}, {instances}, {d}, t)))"
            cmd = ["valgrind", "--tool=callgrind", "--instr-atstart=no", f"--callgrind-out-file={out}"]
            subprocess.run([*cmd, sys.executable, "-c", run], env=env, check=True, capture_output=True)
            counts.append(_jit_instructions(out))
            print(kind, d, counts[-1], flush=True)
        ls = [workload(instances, d)["lane_steps"] for d in durations]
        res[kind] = (counts[1] - counts[0]) / (ls[1] - ls[0])
print(json.dumps(res))
