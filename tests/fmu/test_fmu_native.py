"""The FMU's shared library from C: a host compiled here with the system compiler dlopens it,
runs 10,000 doSteps on two instances and exits cleanly; once under valgrind (memcheck)."""

import json
import re
import shutil
import subprocess
import zipfile

import pytest

from ironbird.fmu import build


@pytest.fixture(scope="module")
def native(export, tmp_path_factory):
    """(host executable, .so path, guid, resource URI) of the full-level FMU."""
    from fmpy import read_model_description

    path = export("full")
    root = tmp_path_factory.mktemp("native")
    with zipfile.ZipFile(path) as zf:
        zf.extractall(root / "fmu")
    host = build.compile_host(root / "fmi2_host")
    guid = read_model_description(str(path)).guid
    return host, root / "fmu/binaries/linux64/ironbird_ema.so", guid, (root / "fmu/resources").as_uri()


def _run(cmd, timeout=120):
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=timeout)


def test_c_host_runs_10000_steps_on_two_independent_instances(native):
    host, so, guid, uri = native
    proc = _run([host, so, guid, uri, 10000, 0.002])
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["a_repeat_identical"] is True
    assert abs(out["a_rod_position_m"] - 0.0015) < 2e-5  # A: 1 mm, then 1.5 mm
    assert abs(out["b_rod_position_m"] + 0.002) < 2e-5  # B: -2 mm step


def test_the_library_exports_only_fmi_functions_and_resolves_everything(native):
    _, so, _, _ = native
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("no nm")
    defined = _run([nm, "-D", "--defined-only", so]).stdout.split()
    exported = {s for s in defined if s.startswith(("fmi2", "ironbird", "NRT", "Py", "numba"))}
    assert exported and all(s.startswith("fmi2") for s in exported)
    undefined = {
        re.sub(r"@.*", "", s)
        for s in _run([nm, "-D", "--undefined-only", so]).stdout.split()
        if s not in ("U", "w")
    }
    assert undefined <= build.ALLOWED_EXTERNALS | {
        "calloc",
        "free",
        "snprintf",
        "strcmp",
        "strncpy",
        "llround",
        "__cxa_finalize",
        "_ITM_deregisterTMCloneTable",
        "_ITM_registerTMCloneTable",
        "__gmon_start__",
    }


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind not installed")
@pytest.mark.slow
def test_valgrind_memcheck_finds_no_error_and_do_step_allocates_nothing(native):
    host, so, guid, uri = native
    heap = []
    for steps in (10, 10000):
        # one model step per doStep keeps memcheck fast: 3 x 10,000 doSteps through the kernel
        proc = _run(
            [
                "valgrind",
                "--tool=memcheck",
                "--error-exitcode=1",
                "--leak-check=full",
                "--errors-for-leak-kinds=definite,indirect",
                host,
                so,
                guid,
                uri,
                steps,
                1.0 / 12000.0,
            ],
            timeout=300,
        )
        assert proc.returncode == 0, proc.stderr[-3000:]
        assert "ERROR SUMMARY: 0 errors" in proc.stderr
        heap.append(re.search(r"total heap usage: (.*)", proc.stderr).group(1))
        assert json.loads(proc.stdout)["a_repeat_identical"] is True
    # the same allocations for 10 and 10,000 doSteps: none per step
    assert heap[0] == heap[1], heap
