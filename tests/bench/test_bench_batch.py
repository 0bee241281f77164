"""bench-batch runs end to end on a tiny problem and reports consistent figures (no timing goal:
speed goals live in the command, not in tests)."""

import json

import pytest

from ironbird.bench.batch import cpu_info, format_report, jit_instructions, measure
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


ANNOTATE = """\
--------------------------------------------------------------------------------
Ir                   file:function
--------------------------------------------------------------------------------
60,446,258 (55.18%)  ???:0x00000000235ac340 [???]
33,990,528 (31.03%)  ???:0x00000000235aa000 [???]
 6,451,200 ( 5.89%)  ???:0x00000000235b07b0 [???]
 1,304,323 ( 1.19%)  /tmp/Python-3.11.7/Objects/longobject.c:PyLong_FromLong [/lib/libpython3.11.so.1.0]
"""


def test_jit_instructions_sums_the_code_without_a_file():
    # the three JIT functions, not the interpreter's line
    assert jit_instructions(ANNOTATE) == 60_446_258 + 33_990_528 + 6_451_200
    with pytest.raises(RuntimeError, match="no JIT code"):
        jit_instructions(ANNOTATE.replace("???", "x.c"), "cg.out")


def test_cpu_info_names_the_target_and_its_vector_width():
    import os

    import llvmlite.binding as llvm
    from numba.core.registry import cpu_target

    info = cpu_info()
    assert info["llvm_cpu"] and info["cpu_model"]
    assert info["vector_bits"] in (128, 256, 512) and info["float64_per_vector"] == info["vector_bits"] // 64
    llvm.initialize_native_target()
    if llvm.get_host_cpu_features().get("avx512f") and os.environ.get("NUMBA_CPU_FEATURES") is None:
        # core.jit drops LLVM's Intel tuning prefer-256-bit: the lane loops use the full width
        assert "-prefer-256-bit" in cpu_target.target_context.codegen()._tm_features.split(",")
        assert info["vector_bits"] == 512
