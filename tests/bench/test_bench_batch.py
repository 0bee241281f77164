"""bench-batch runs end to end on a tiny problem and reports consistent figures (no timing goal:
speed goals live in the command, not in tests)."""

import json

import pytest

from ironbird.bench.batch import format_report, measure
from ironbird.cli import main


@pytest.mark.slow
def test_measure_reports_each_variant_and_consistent_ratios():
    r = measure(instances=3, duration_s=0.02, repeats=1)
    s = r["sim_seconds_per_wall_second"]
    assert set(s) == {"single_1t", "batch_1t", f"batch_{r['threads']}t"}
    assert all(v > 0 for v in s.values())
    assert abs(r["per_core_gain_batch_over_single"] - s["batch_1t"] / s["single_1t"]) < 1e-12
    assert r["simulated_s_per_instance"] == 0.02
    assert "goal >= 4x" in format_report(r)


@pytest.mark.slow
def test_cli_json(capsys):
    assert main(["bench-batch", "--instances", "2", "--duration", "0.01", "--repeats", "1", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["instances"] == 2 and out["level"] == "full"
