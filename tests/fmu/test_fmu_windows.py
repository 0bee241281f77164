"""The Windows x86-64 binaries of the FMU (``binaries/win64``, ``binaries/x86_64-windows``): the
kernel compiled for ``x86_64-pc-windows-gnu`` by llvmlite, linked by MinGW-w64 into a DLL that
imports only the Windows C runtime; run for real by a Windows host (fmi2_host.c / fmi3_host.c
built with MinGW-w64) under Wine, 10,000 doSteps equal to the Linux binary's up to the libm
difference (MinGW-w64's tanh, sincos, exp vs glibc's: bounded; docs/fmu.md), the FMI 2.0 and 3.0
DLLs bit for bit equal.

The tools are Debian's ``gcc-mingw-w64-x86-64`` and ``wine`` / ``wine64`` (.ci/run installs them).
Without them the tests skip with the reason, except in CI (``CI`` set), where they fail: there
they must run.  Wine's first start in a new prefix (wineboot) is slow: it happens once per
session (the ``wine`` fixture), and its duration is printed.
"""

import json
import os
import re
import shutil
import subprocess
import sys
import time
import zipfile

import numpy as np
import pytest

from ironbird.core import layout as L
from ironbird.errors import InputError
from ironbird.fmu import build

STEPS = 10000
H = 0.002


def _need(tools):
    missing = [what for what, ok in tools if not ok]
    if not missing:
        return
    msg = "the Windows FMU tests need " + " and ".join(missing)
    if os.environ.get("CI"):
        pytest.fail(msg + ": CI installs them in .ci/run, so there they must run")
    pytest.skip(msg)


def _has_wine():
    try:
        build.wine_command()
    except InputError:
        return False
    return shutil.which("wineserver") is not None


@pytest.fixture(scope="session")
def mingw():
    _need([("MinGW-w64 (apt-get install gcc-mingw-w64-x86-64)", build.has_mingw())])


@pytest.fixture(scope="session")
def wine(mingw, tmp_path_factory):
    """The environment of a Wine prefix made for this session (wineboot once, timed)."""
    _need([("Wine (apt-get install wine wine64)", _has_wine())])
    env = build.wine_env(tmp_path_factory.mktemp("wineprefix"))
    t0 = time.perf_counter()
    proc = subprocess.run(
        [*build.wine_command(), "wineboot", "--init"], env=env, capture_output=True, text=True, timeout=900
    )
    subprocess.run(["wineserver", "--wait"], env=env, timeout=900)
    seconds = time.perf_counter() - t0
    assert proc.returncode == 0, proc.stderr[-2000:]
    print(f"\nwineboot --init of a new prefix: {seconds:.1f} s", file=sys.stderr)
    yield env
    subprocess.run(["wineserver", "--kill"], env=env, timeout=60)


@pytest.fixture(scope="module")
def windows_fmus(mingw, export, tmp_path_factory):
    """{fmi version: (unzip directory, token/guid, FMU path)} of the full level with both binaries."""
    from fmpy import read_model_description

    root = tmp_path_factory.mktemp("win")
    out = {}
    for v in (2, 3):
        path = export("full", fmi=v, windows=True)
        with zipfile.ZipFile(path) as zf:
            zf.extractall(root / f"fmu{v}")
        out[v] = (root / f"fmu{v}", read_model_description(str(path)).guid, path)
    return out


def _lib(unzipdir, v, target):
    spec = build.TARGETS[target]
    return unzipdir / "binaries" / spec[v] / f"ironbird_ema{spec['suffix']}"


def _objdump_p(path):
    objdump = shutil.which("x86_64-w64-mingw32-objdump") or "objdump"
    return subprocess.run([objdump, "-p", str(path)], capture_output=True, text=True, check=True).stdout


@pytest.mark.parametrize("v", [2, 3])
def test_the_dll_imports_only_the_windows_c_runtime_and_exports_the_fmi_functions(windows_fmus, v):
    from fmpy import supported_platforms

    from ironbird.fmu import fmu_metadata

    unzipdir, _, path = windows_fmus[v]
    assert set(supported_platforms(str(path))) >= {"linux64", "win64"}
    dll = _lib(unzipdir, v, "windows")
    text = _objdump_p(dll)
    assert (
        "file format pei-x86-64"
        in subprocess.run(
            [shutil.which("x86_64-w64-mingw32-objdump") or "objdump", "-f", str(dll)],
            capture_output=True,
            text=True,
        ).stdout
    )
    imports = {d.lower() for d in re.findall(r"DLL Name: (\S+)", text)}
    assert imports == {"kernel32.dll", "msvcrt.dll"}
    assert fmu_metadata(path)["windows_imports"] == ["KERNEL32.dll", "msvcrt.dll"]
    # the export table: exactly the functions fmi{v}Functions.h declares
    table = text.split("[Ordinal/Name Pointer] Table", 1)[1].split("\n\n", 1)[0]
    exported = set(re.findall(r"\]\s+(\w+)", table))
    header = (build.fmi_headers(v) / f"fmi{v}Functions.h").read_text()
    declared = set(re.findall(rf"FMI{v}_Export\s+\w+TYPE\s+(fmi{v}\w+);", header))
    # FMI 2.0: a co-simulation-only FMU leaves out the model-exchange functions; FMI 3.0: all
    me_only = {
        "fmi2EnterEventMode",
        "fmi2NewDiscreteStates",
        "fmi2EnterContinuousTimeMode",
        "fmi2CompletedIntegratorStep",
        "fmi2SetTime",
        "fmi2SetContinuousStates",
        "fmi2GetDerivatives",
        "fmi2GetEventIndicators",
        "fmi2GetContinuousStates",
        "fmi2GetNominalsOfContinuousStates",
    }
    assert len(declared) > 40 and exported <= declared
    assert declared - exported == (me_only if v == 2 else set())
    meta = fmu_metadata(path)["native_windows"]
    assert meta["target_triple"] == "x86_64-pc-windows-gnu"
    assert not any(n.startswith(("NRT_", "Py", "numba_")) for n in meta["external_functions"])


def _reference_trace(level="full"):
    """The in-process model through the hosts' trace: the square-wave command, one 24-step
    frame per doStep, every output after every frame."""
    from ironbird.sim.model import Model

    m = Model(None, level)
    out = np.empty((STEPS, L.N_OUTPUTS))
    for k in range(STEPS):
        m.u[L.IN_POSITION_CMD] = 0.0005 if (k // 250) % 2 else -0.0005
        m.step_n(24)
        out[k] = m.y
    return out


@pytest.mark.slow
@pytest.mark.parametrize("v", [2, 3])
def test_a_windows_host_under_wine_runs_10000_dosteps_as_linux(windows_fmus, wine, tmp_path, v):
    unzipdir, token, _ = windows_fmus[v]
    exe = build.compile_host(tmp_path / f"fmi{v}_host.exe", v, "windows")
    host = build.compile_host(tmp_path / f"fmi{v}_host", v)
    res = unzipdir / "resources"
    where = str(res) if v == 3 else res.as_uri()
    wine_cmd = [*build.wine_command(), exe, _lib(unzipdir, v, "windows"), token, where, STEPS, H]
    linux_cmd = [host, _lib(unzipdir, v, "linux"), token, where, STEPS, H]

    def run(cmd, env=None):
        proc = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, env=env, timeout=600)
        assert proc.returncode == 0, proc.stderr[-3000:]
        return json.loads(proc.stdout.strip().splitlines()[-1])

    # two instances in one Windows process, interleaved, each independent
    t0 = time.perf_counter()
    check = run(wine_cmd, wine)
    print(
        f"\nfmi{v}_host.exe under Wine, 2 x 10,000 doSteps: {time.perf_counter() - t0:.2f} s", file=sys.stderr
    )
    assert check["a_repeat_identical"] is True
    assert check == run(linux_cmd)
    # every output after every one of 10,000 doSteps: the Linux .so equals the in-process model
    # bit for bit; the DLL runs the same machine code but MinGW-w64's libm (tanh of the inverter's
    # sign smoothing, sincos, exp), which differs from glibc's by an ulp now and then: bounded
    run([*wine_cmd, "trace", tmp_path / "win.bin"], wine)
    run([*linux_cmd, "trace", tmp_path / "linux.bin"])
    win = np.fromfile(tmp_path / "win.bin").reshape(-1, L.N_OUTPUTS)
    linux = np.fromfile(tmp_path / "linux.bin").reshape(-1, L.N_OUTPUTS)
    assert win.shape == (STEPS, L.N_OUTPUTS)
    assert linux.tobytes() == _reference_trace().tobytes()
    differ = win.view(np.uint64) != linux.view(np.uint64)
    peak = np.abs(linux).max(axis=0)
    worst = np.abs(win - linux).max(axis=0) / np.where(peak > 0, peak, 1.0)
    print(
        f"fmi{v}: {differ.sum()} of {differ.size} values differ from Linux, worst "
        f"{worst.max():.3g} of the peak ({L.OUTPUT_NAMES[int(np.argmax(worst))]})",
        file=sys.stderr,
    )
    assert worst.max() <= 1e-9, worst.max()
    for k in (L.Y_FMODE, L.Y_STATUS):
        assert np.array_equal(win[:, k], linux[:, k])
    np.save(tmp_path.parent / f"wine_trace_fmi{v}.npy", win)
    other = tmp_path.parent / f"wine_trace_fmi{5 - v}.npy"
    if other.exists():  # the FMI 2.0 and 3.0 DLLs of one model: equal bit for bit
        assert np.load(other).tobytes() == win.tobytes()
    assert np.ptp(win[:, L.Y_XR]) > 9e-4  # the rod followed the +-0.5 mm square wave


@pytest.mark.slow
def test_the_exact_kinematics_level_differs_only_by_the_libm_bound(mingw, wine, export, tmp_path):
    """Level ``reference`` (V1) computes the exact 3-bar lever arm with libm's sin and cos every
    step (every other level uses the polynomial, and the electrical angles use the kernel's own
    ``core/trig.py``): there the DLL's libm, MinGW-w64's x87 ``sincos`` (linked into the DLL from
    libmingwex, so the same on Windows and Wine), differs from glibc's by an ulp now and then.
    Measured before the inverter's tanh (which differs on every level from full on): the traces
    part from doStep 134 on, by at most 2.1e-12 of an output's peak (friction torque); the
    discrete outputs stay equal.  Bound: 1e-10."""
    from fmpy import read_model_description

    path = export("reference", fmi=2, windows=True)
    with zipfile.ZipFile(path) as zf:
        zf.extractall(tmp_path / "fmu")
    guid = read_model_description(str(path)).guid
    args = [guid, (tmp_path / "fmu/resources").as_uri(), STEPS, H, "trace"]
    exe = build.compile_host(tmp_path / "h.exe", 2, "windows")
    host = build.compile_host(tmp_path / "h", 2)
    for cmd, env, out in (
        ([*build.wine_command(), exe, _lib(tmp_path / "fmu", 2, "windows")], wine, "win.bin"),
        ([host, _lib(tmp_path / "fmu", 2, "linux")], None, "linux.bin"),
    ):
        proc = subprocess.run(
            [str(c) for c in [*cmd, *args, tmp_path / out]], env=env, capture_output=True, text=True
        )
        assert proc.returncode == 0, proc.stderr[-3000:]
    win, linux = (np.fromfile(tmp_path / n).reshape(-1, L.N_OUTPUTS) for n in ("win.bin", "linux.bin"))
    assert linux.tobytes() == _reference_trace("reference").tobytes()
    peak = np.abs(linux).max(axis=0)
    worst = (np.abs(win - linux).max(axis=0) / np.where(peak > 0, peak, 1.0)).max()
    assert worst <= 1e-10, worst
    for k in (L.Y_FMODE, L.Y_STATUS):
        assert np.array_equal(win[:, k], linux[:, k])
    # the libm path is real: the traces do differ in the last bits (if they stop differing, the
    # DLL's sin/cos became glibc's and the full-level test above covers this level too)
    assert worst > 0, "no libm difference left: fold this level into the bit-for-bit test"


def test_a_symbol_the_dll_needs_and_nobody_provides_fails_the_export_naming_it(mingw, monkeypatch, tmp_path):
    """A kernel object calling a function outside the C runtime (here Numba's allocator, as a
    kernel that allocates would): the Windows link fails with the symbol's name, no FMU."""
    import llvmlite.binding as llvm

    from ironbird.fmu import exporter

    ir = """
declare i8* @NRT_MemInfo_alloc_safe_aligned(i64, i32)
define i32 @ironbird_kernel_step_n(i8** %r, i8** %e, double* %x, i64* %ks, double* %u,
                                   double* %c, i64* %fl, double* %y, i64 %n) {
  %m = call i8* @NRT_MemInfo_alloc_safe_aligned(i64 %n, i32 32)
  ret i32 0
}
"""
    llvm.initialize_native_target()
    llvm.initialize_native_asmprinter()
    try:
        llvm.initialize_all_targets()
        llvm.initialize_all_asmprinters()
    except (RuntimeError, AttributeError):
        pass
    mod = llvm.parse_assembly(ir)
    triple = build.TARGETS["windows"]["triple"]
    mod.triple = triple
    obj = llvm.Target.from_triple(triple).create_target_machine().emit_object(mod)
    real = build.kernel_object

    def fake(cpu=build.DEFAULT_CPU, target="linux"):
        return (obj, {"target_triple": triple}) if target == "windows" else real(cpu, target)

    monkeypatch.setattr(build, "kernel_object", fake)
    out = tmp_path / "x.fmu"
    with pytest.raises(InputError, match=r"Windows DLL needs symbols .*NRT_MemInfo_alloc_safe_aligned"):
        exporter.export_fmu(None, "full", (), 0.002, out, fmi_version=3, windows=True)
    assert not out.exists()


def test_no_mingw_is_a_clear_error_when_the_windows_binary_is_required(monkeypatch, tmp_path):
    from ironbird.fmu import exporter

    monkeypatch.setenv("MINGW_CC", "/nonexistent/x86_64-w64-mingw32-gcc")
    with pytest.raises(InputError, match=r"MinGW-w64.*gcc-mingw-w64-x86-64"):
        exporter.export_fmu(None, "full", (), 0.002, tmp_path / "x.fmu", windows=True)
    assert not build.has_mingw()
    # the default (windows=None) then builds the Linux binary only
    path = exporter.export_fmu(None, "full", (), 0.002, tmp_path / "y.fmu", fmi_version=3)
    with zipfile.ZipFile(path) as zf:
        assert not [n for n in zf.namelist() if "windows" in n or n.endswith(".dll")]
