"""The FMU benchmark runs (tiny sizes) and its C host and in-process runs end in the same state."""

import shutil

import pytest


@pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None, reason="no cc")
@pytest.mark.slow
def test_fmu_bench_reports_every_figure():
    from ironbird.fmu.bench import format_report, run_fmu_bench

    rep = run_fmu_bench("V9", frames=60, repeats=1)
    for key in ("c_host", "fmpy_frame", "fmpy_do_step", "in_process_step_n", "in_process_kernel"):
        assert rep[key]["mean_ns"] > 0 and rep[key]["min_ns"] <= rep[key]["mean_ns"]
    assert rep["same_final_rod_position"] is True
    assert "C host" in format_report(rep)
