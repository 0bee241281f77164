"""The measurement behind the method table of ``ironbird.hifi.solver``: wall time per current-loop
period, final rotor speed and rod position of each integration method of ``simulate_hifi``.

    python tools/hifi_solver_methods.py [SCENARIO] [DURATION_S]     # JSON on stdout

Defaults: ``speed_loop`` for 0.05 s with the reference parameters; the methods are the adopted
persistent Radau (``zoh-Radau``) and a fresh ``solve_ivp`` per period with Radau, BDF and LSODA.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from ironbird.hifi import simulate_hifi

METHODS = ("zoh-Radau", "Radau", "BDF", "LSODA")


def compare_methods(
    scenario: str = "speed_loop", duration_s: float = 0.05, params=None, methods=METHODS
) -> dict:
    """{method: wall_s, ms_per_period, final rotor speed [rad/s] and rod position [m], solver
    steps} of ``simulate_hifi(scenario, params, method=..., duration_s=...)`` per method."""
    out = {}
    for m in methods:
        t0 = time.perf_counter()
        res = simulate_hifi(scenario, params, method=m, duration_s=duration_s)
        wall = time.perf_counter() - t0
        out[m] = {
            "wall_s": wall,
            "ms_per_period": wall / len(res) * 1e3,
            "final_rotor_speed_rad_s": float(res["rotor_speed_rad_s"][-1]),
            "final_rod_position_m": float(res["rod_position_m"][-1]),
            "solver_steps": int(np.sum(res["solver_steps"])),
        }
    return out


if __name__ == "__main__":
    args = sys.argv[1:]
    scenario = args[0] if args else "speed_loop"
    duration = float(args[1]) if len(args) > 1 else 0.05
    print(json.dumps(compare_methods(scenario, duration), indent=1))
