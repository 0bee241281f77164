"""Fingerprints of every fidelity level x every built-in scenario (the refactoring guard).

``python tests/golden.py --write`` records them in ``tests/data/golden.json``; the test
``tests/test_golden.py`` recomputes them.  A fingerprint is the sha256 of the float64 bytes of
every output column plus, per column, the sum and the sum of squares (full precision): the hash
must match bit for bit where the environment key (CPU architecture, NumPy, Numba, llvmlite, libm)
is the one recorded; elsewhere (another libm or compiler) the sums must agree to 1e-9.
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys
from pathlib import Path

import numpy as np

GOLDEN = Path(__file__).parent / "data" / "golden.json"
SCENARIOS = (
    "current_loop",
    "speed_loop",
    "position_loop",
    "full_stroke",
    "flight_profile",
    "tet_sequence",
    "loaded_chirp",
)


def environment_key() -> str:
    import llvmlite
    import numba

    return "|".join(
        (platform.machine(), platform.libc_ver()[1], np.__version__, numba.__version__, llvmlite.__version__)
    )


def fingerprint(level: str, scenario: str) -> dict:
    from ironbird import simulate
    from ironbird.scenarios import load_scenario

    res = simulate(load_scenario(scenario), level=level)
    h = hashlib.sha256()
    sums = {}
    for name in res.names:
        col = np.ascontiguousarray(res[name], dtype=np.float64)
        h.update(name.encode())
        h.update(col.tobytes())
        finite = np.where(np.isfinite(col), col, 0.0)
        sums[name] = [float(np.sum(finite)), float(np.sum(finite * finite))]
    return {"sha256": h.hexdigest(), "sums": sums}


def levels() -> list[str]:
    from ironbird.sim.levels import LEVELS

    return list(LEVELS)


def compute() -> dict:
    out = {}
    for lv in levels():
        for sc in SCENARIOS:
            out[f"{lv}/{sc}"] = fingerprint(lv, sc)
            print(f"{lv}/{sc}", out[f"{lv}/{sc}"]["sha256"][:16], file=sys.stderr)
    return out


if __name__ == "__main__":
    if "--write" in sys.argv:
        GOLDEN.write_text(
            json.dumps({"environment": environment_key(), "runs": compute()}, indent=0, sort_keys=True)
        )
