"""The link's wire formats, side by side: codec cost and datagram sizes, then (``--demo S``) the
half-wing demo on loopback in each format (round trip, frame loss, TET).

    python benchmarks/link_formats.py [--reps 2000] [--demo 20] [--vectorize 1]

Codec: the half wing's ICD (308 outputs encoded by the server into a datagram of ``vectorize``
samples, 184 inputs decoded), ``formats.Codec`` as the server and the peer use it, best and
median of ``--reps`` calls (wall clock, µs).  Demo: ``ironbird demo --format F --duration S
--no-report --json`` for each format in turn (never two at once: each server runs on the real
clock).  One JSON line per format.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

import numpy as np

from ironbird.link import formats as FM
from ironbird.link.icd import LinkSettings, generate_icd
from ironbird.rt.rig import load_rig


def codec_cost(fmt: str, reps: int, vectorize: int = 1) -> dict:
    icd = generate_icd(load_rig("half_wing"), link=LinkSettings(format=fmt, vectorize=vectorize))
    rng = np.random.default_rng(0)
    out_vals = rng.normal(0, 100, len(icd.outputs))
    for s in icd.outputs:
        if s.type == "integer":
            out_vals[s.index] = float(rng.integers(0, 2**16))
    tx = FM.Codec(fmt, icd.output_types, vectorize)
    in_vals = rng.normal(0, 1e-3, len(icd.inputs))
    for s in icd.inputs:
        if s.type == "integer":
            in_vals[s.index] = 1.0
    dgram_in = FM.Codec(fmt, icd.input_types).encode_bytes([(7, 1_700_000_000, 5, in_vals)])
    rx = FM.Codec(fmt, icd.input_types)
    enc, dec = [], []
    d = None
    for k in range(reps):
        t0 = time.perf_counter_ns()
        np.copyto(tx.row(), out_vals)
        d = tx.queue(k, 1_700_000_000, 5)
        t1 = time.perf_counter_ns()
        r = rx.decode(dgram_in)
        t2 = time.perf_counter_ns()
        assert r == (0, 1)
        if d is not None:  # the calls that encode a datagram (every ``vectorize``-th)
            enc.append((t1 - t0) * 1e-3)
        dec.append((t2 - t1) * 1e-3)
    return {
        "format": fmt,
        "vectorize": vectorize,
        "output_datagram_bytes": len(d) if d is not None else None,
        "input_datagram_bytes": len(dgram_in),
        "encode_datagram_us": {"min": min(enc), "median": statistics.median(enc)},
        "decode_184_us": {"min": min(dec), "median": statistics.median(dec)},
    }


def demo(fmt: str, seconds: float, vectorize: int) -> dict:
    cmd = [
        sys.executable,
        "-m",
        "ironbird",
        "demo",
        "--format",
        fmt,
        "--vectorize",
        str(vectorize),
        "--duration",
        str(seconds),
        "--no-report",
        "--json",
        "--quiet",
    ]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=600 + 3 * seconds)
    if p.returncode != 0:
        raise RuntimeError(p.stderr)
    return json.loads(p.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--reps", type=int, default=2000)
    ap.add_argument("--demo", type=float, default=0.0, metavar="S", help="also fly the demo, S s per format")
    ap.add_argument("--vectorize", type=int, default=1)
    args = ap.parse_args()
    for fmt in FM.FORMATS:
        row = codec_cost(fmt, args.reps, args.vectorize)
        if args.demo > 0:
            print(f"[link_formats] {fmt}: demo {args.demo:g} s ...", file=sys.stderr, flush=True)
            row["demo"] = demo(fmt, args.demo, args.vectorize)
        print(json.dumps(row), flush=True)


if __name__ == "__main__":
    main()
