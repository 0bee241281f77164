"""``ironbird bench`` measures what it says (structure and consistency, never speed)."""

import json
import math

import pytest

from ironbird.bench import step as bench
from ironbird.params import load_params
from ironbird.rt.timebase import calibrate
from ironbird.scenarios import load_scenario
from ironbird.sim.levels import LEVELS


@pytest.fixture(scope="module")
def rep():
    return bench.run_bench(
        levels=["reference", "full"], runs=2, capacity_check=False, subprocesses=False, realtime=False
    )


@pytest.mark.slow
def test_levels_and_paper_values(rep):
    assert [r["level"] for r in rep["levels"]] == ["reference", "full"]
    for r in rep["levels"]:
        assert r["steps"] == 2 * rep["steps_per_run"] == 72000
        assert 0 < r["tet_p50_us"] <= r["tet_p99_us"] <= r["tet_p999_us"] <= r["tet_max_us"]
        assert r["tet_mean_uninterrupted_us"] <= r["tet_mean_us"] + 1e-12
        assert r["tet_net_mean_us"] < r["tet_mean_uninterrupted_us"]
        assert r["cycles_per_step"] > 0 and r["states"] == len(LEVELS[r["level"]].states)
        assert r["paper_tet_us"] == bench.PAPER_TET_US[r["version"]]
    assert rep["counter_overhead_ns"] > 0


def test_paper_table_covers_every_level():
    for lev in LEVELS.values():
        assert lev.version in bench.PAPER_TET_US


@pytest.mark.slow
def test_ablations_are_measured_and_consistent(rep):
    names = [a["name"] for a in rep["ablations"]]
    assert names == ["lever_arm_exact_vs_poly", "friction_masked_vs_nested_if", "integration_rk4_vs_euler"]
    for a in rep["ablations"]:
        assert a["baseline_us"] > 0 and a["variant_us"] > 0 and a["scope"]
    fr = rep["ablations"][1]
    assert fr["results_identical"] and fr["trace_reproduces_step"]
    assert sum(fr["mode_share"].values()) == pytest.approx(1.0)


@pytest.mark.slow
def test_json_is_clean_and_plot_is_written(rep, tmp_path):
    d = bench.to_json(rep)
    text = json.dumps(d, allow_nan=False)
    assert "_sample_us" not in text
    assert {"levels", "interpreted_ratio", "capacity_actuators_per_core", "ablations"} <= set(d)
    path = bench.plot_bench(rep, str(tmp_path / "fig16.png"))
    assert (tmp_path / "fig16.png").stat().st_size > 10_000 and path.endswith(".png")
    assert "reference" in bench.format_bench(rep)


@pytest.mark.slow
def test_capacity_search_reports_its_criterion():
    cal = calibrate()
    cap = bench.capacity(load_params(), load_scenario("tet_sequence"), cal, frames=20)
    assert cap["actuators_per_core"] >= 1
    best = [h for h in cap["history"] if h["actuators"] == cap["actuators_per_core"]]
    assert best and best[0]["frame_work_median_us"] <= cap["budget_us"] == pytest.approx(1000.0)
    over = [h["actuators"] for h in cap["history"] if h["frame_work_median_us"] > cap["budget_us"]]
    assert all(n > cap["actuators_per_core"] for n in over)  # the largest N within budget
    assert cap["per_actuator_step_us"] > 0


@pytest.mark.slow
def test_interpreted_run_is_really_interpreted():
    r = bench.interpreted_vs_compiled(load_params(), load_scenario("tet_sequence"), steps=48, repeats=1)
    assert r["jit_disabled"] and r["ratio"] > 1.0 and math.isfinite(r["interpreted_ns_per_step"])


def _goal_input(tet_us, capacity, ratio, warm_s):
    # the all-steps mean (9 us) is far over the TET goal: only the uninterrupted mean may count
    return {
        "levels": [
            {
                "level": "full",
                "tet_mean_us": 9.0,
                "tet_mean_uninterrupted_us": tet_us,
                "tet_net_mean_us": tet_us - 0.01,
            }
        ],
        "capacity_actuators_per_core": capacity,
        "interpreted_ratio": ratio,
        "startup": {"warm_start_to_first_frame_s": warm_s},
    }


def test_goal_evaluation_thresholds_are_inclusive_and_exact():
    G = bench.GOALS
    at = bench.evaluate_goals(
        _goal_input(
            G["full_tet_mean_us"], G["capacity_actuators_per_core"], G["interpreted_ratio"], G["warm_start_s"]
        )
    )
    assert [g["met"] for g in at] == [True, True, True, True]  # met at each threshold
    assert [g["value"] for g in at] == [0.15, 200, 300.0, 3.0]
    assert at[0]["mean_all_steps"] == 9.0 and at[0]["net_of_counter"] == pytest.approx(0.14)
    beyond = bench.evaluate_goals(_goal_input(0.15 * (1 + 1e-9), 199, 299.99, 3.0 + 1e-9))
    assert [g["met"] for g in beyond] == [False, False, False, False]
    mixed = bench.evaluate_goals(_goal_input(0.1, 250, 100.0, 2.0))
    assert [g["met"] for g in mixed] == [True, True, False, True]


def test_goals_only_for_what_was_measured_and_realtime_goals_appended():
    assert (
        bench.evaluate_goals(
            {"levels": [{"level": "V2"}], "capacity_actuators_per_core": None, "interpreted_ratio": None}
        )
        == []
    )
    rt = [{"goal": "executive: x", "value": 1.0, "met": False}]
    goals = bench.evaluate_goals({"levels": [], "realtime_goals": rt})
    assert goals == rt
