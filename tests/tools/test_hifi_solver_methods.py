"""tools/hifi_solver_methods.py, the measurement behind the method table of ironbird.hifi.solver."""

import importlib.util
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parents[2] / "tools" / "hifi_solver_methods.py"


def _tool():
    spec = importlib.util.spec_from_file_location("hifi_solver_methods", TOOL)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_persistent_radau_and_a_fresh_radau_per_period_agree():
    out = _tool().compare_methods("speed_loop", duration_s=0.003, methods=("zoh-Radau", "Radau"))
    a, b = out["zoh-Radau"], out["Radau"]
    assert a["final_rotor_speed_rad_s"] != 0.0
    assert a["final_rotor_speed_rad_s"] == pytest.approx(b["final_rotor_speed_rad_s"], abs=1e-4)
    assert a["final_rod_position_m"] == pytest.approx(b["final_rod_position_m"], abs=1e-9)
    assert a["solver_steps"] > 0 and b["solver_steps"] > 0 and a["ms_per_period"] > 0
