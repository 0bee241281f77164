"""Peak memory of long ``ironbird simulate`` runs (a benchmark command, not a test).

    python benchmarks/long_run_memory.py [--duration 3600] [--record-rate 1000] [--full-rate-s 60]

Runs, each in its own process under ``/usr/bin/time -v`` (GNU time; ``apt-get install time``):

1. the long run: ``benchmarks/data/flight_1h.toml`` (``--duration`` seconds of it, default the
   whole hour) at the 12 kHz step rate, every signal recorded at ``--record-rate`` Hz through the
   anti-alias filter and streamed to Parquet (goal: peak RSS under 500 MB whatever the duration);
2. a ``--full-rate-s`` second run of the same scenario recorded at every step and streamed to
   Parquet (the case that needed ~13 MB per simulated second when the whole record was held).

For each: the peak resident set size ("Maximum resident set size"), the wall time, the file's size,
rows and row groups, and whether its metadata says the run completed.  Prints one JSON line.
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCENARIO = HERE / "data" / "flight_1h.toml"
TIME = "/usr/bin/time"


def _scenario(tmp: Path, duration_s: float) -> Path:
    text = SCENARIO.read_text()
    path = tmp / f"flight_{duration_s:g}s.toml"
    path.write_text(re.sub(r"(?m)^duration_s = .*$", f"duration_s = {duration_s!r}", text))
    return path


def measure(scenario: Path, out: Path, record_rate_hz: float | None) -> dict:
    import pyarrow.parquet as pq

    cmd = [sys.executable, "-m", "ironbird", "-q", "simulate", str(scenario), "--out", str(out), "--json"]
    if record_rate_hz:
        cmd += ["--record-rate", f"{record_rate_hz:g}"]
    proc = subprocess.run([TIME, "-v", *cmd], capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise SystemExit(f"failed ({proc.returncode}): {' '.join(cmd)}\n{proc.stderr[-3000:]}")
    rss_kb = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", proc.stderr).group(1))
    wall = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)", proc.stderr).group(1)
    parts = [float(p) for p in wall.split(":")]
    wall_s = sum(p * 60**i for i, p in enumerate(reversed(parts)))
    summary = json.loads(proc.stdout)
    f = pq.ParquetFile(out)
    md = json.loads(pq.read_schema(out).metadata[b"ironbird.metadata"])
    return {
        "command": " ".join(cmd[1:]),
        "simulated_s": summary["steps"] / 12000.0,
        "record_rate_hz": summary["record_rate_hz"],
        "peak_rss_mb": rss_kb / 1024.0,
        "wall_s": wall_s,
        "file_mb": out.stat().st_size / 2**20,
        "rows": f.metadata.num_rows,
        "columns": f.metadata.num_columns,
        "row_groups": f.num_row_groups,
        "complete": md["complete"],
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=3600.0, help="simulated seconds of the long run")
    ap.add_argument("--record-rate", type=float, default=1000.0, help="record rate of the long run [Hz]")
    ap.add_argument("--full-rate-s", type=float, default=60.0, help="simulated seconds of the full-rate run")
    args = ap.parse_args(argv)
    if not Path(TIME).exists():
        raise SystemExit(f"{TIME} not found: apt-get install time")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        long = measure(_scenario(tmp, args.duration), tmp / "long.parquet", args.record_rate)
        print(f"long run: {long}", file=sys.stderr)
        full = (
            measure(_scenario(tmp, args.full_rate_s), tmp / "full.parquet", None)
            if args.full_rate_s
            else None
        )
    print(json.dumps({"long_run": long, "full_rate_run": full, "goal_peak_rss_mb": 500}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
