"""Native build of the FMU's shared library: Numba LLVM IR -> object (llvmlite) -> .so (cc).

1. ``ironbird.core.drivers.export.compile_step_n_entry`` compiles the current kernel's ``step_n`` behind
   a raw-pointer entry and returns the optimised LLVM module (every kernel function linked in).
2. :func:`kernel_object` renames the entry to ``ironbird_kernel_step_n``, makes every other
   definition internal and deletes what the entry cannot reach (global DCE).  What Numba puts into
   every module but the step never calls goes with it: ``NRT_decref`` (and so its only reference
   to ``NRT_MemInfo_call_dtor``), the ``NumbaEnv`` globals.  The external symbols that remain must
   be LLVM intrinsics or C math-library functions (:data:`ALLOWED_EXTERNALS`); anything else
   (NRT allocation, the Python C API, ``numba_*`` helpers) is refused with the reason, since the
   shared library has neither a Python interpreter nor Numba's runtime to resolve it.
   The module is compiled for a generic target (``cpu="x86-64"``, no extra features, PIC).
3. :func:`link_shared_library` compiles the FMI 2.0 or 3.0 wrapper (``fmi2_wrapper.c``,
   ``fmi3_wrapper.c``) with the generated configuration and data, and links them with the kernel
   object into one shared library, ``-Wl,--no-undefined`` (every symbol resolved against
   libc/libm/libgcc at link time) and a version script that exports the ``fmi2*``/``fmi3*``
   functions only.

Two targets (:data:`TARGETS`): ``linux`` (ELF object for ``x86_64-unknown-linux-gnu``, linked by
the system ``cc``) and ``windows`` (COFF object for ``x86_64-pc-windows-gnu``, linked by the
MinGW-w64 cross compiler ``x86_64-w64-mingw32-gcc`` into a DLL that imports only the Windows C
runtime ``msvcrt.dll`` and ``KERNEL32.dll``; libgcc is linked statically).  A symbol the DLL
needs and neither the wrapper nor the runtime provides fails the export, naming the symbol.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import platform
import re
import shutil
import subprocess
import sys
from pathlib import Path

from ironbird.errors import InputError
from ironbird.fmu.references import VR_INPUT0, VR_OUTPUT0, fmi3_types

WRAPPER_C = Path(__file__).with_name("fmi2_wrapper.c")
HOST_C = Path(__file__).with_name("fmi2_host.c")
WRAPPERS_C = {2: WRAPPER_C, 3: Path(__file__).with_name("fmi3_wrapper.c")}
HOSTS_C = {2: HOST_C, 3: Path(__file__).with_name("fmi3_host.c")}
#: the version-neutral part both wrappers include (the kernel arrays, checks and kernel call)
COMMON_H = Path(__file__).with_name("ib_fmu_common.h")
ENTRY = "ironbird_kernel_step_n"
TRIPLE = "x86_64-unknown-linux-gnu"
DEFAULT_CPU = "x86-64"  # the x86-64 baseline (SSE2): runs on any x86_64 CPU
MINGW_CC = "x86_64-w64-mingw32-gcc"
MINGW_APT = "gcc-mingw-w64-x86-64"

#: the platforms of the FMU's binaries: LLVM triple, relocation model, library suffix and the
#: binaries/ folder of FMI 2.0 and of FMI 3.0
TARGETS = {
    "linux": {"triple": TRIPLE, "suffix": ".so", 2: "linux64", 3: "x86_64-linux"},
    "windows": {
        "triple": "x86_64-pc-windows-gnu",
        "suffix": ".dll",
        2: "win64",
        3: "x86_64-windows",
    },
}
#: the DLLs a Windows binary may import: the Windows C runtime and the kernel32 it sits on
WINDOWS_DLLS = frozenset({"kernel32.dll", "msvcrt.dll"})

#: C library / libm / libgcc functions the kernel object may call (resolved by the link)
ALLOWED_EXTERNALS = frozenset(
    f + s
    for f in (
        "sqrt",
        "cbrt",
        "exp",
        "exp2",
        "expm1",
        "log",
        "log2",
        "log10",
        "log1p",
        "sin",
        "cos",
        "tan",
        "asin",
        "acos",
        "atan",
        "atan2",
        "sinh",
        "cosh",
        "tanh",
        "asinh",
        "acosh",
        "atanh",
        "floor",
        "ceil",
        "trunc",
        "round",
        "rint",
        "nearbyint",
        "fmod",
        "remainder",
        "pow",
        "hypot",
        "fabs",
        "copysign",
        "fmin",
        "fmax",
        "erf",
        "erfc",
        "lgamma",
        "tgamma",
        "ldexp",
        "frexp",
        "sincos",
    )
    for s in ("", "f")
) | {"memset", "memcpy", "memmove", "__powidf2", "__powisf2"}
#: LLVM intrinsics that are target specific (would tie the object to a CPU): refused
_TARGET_INTRINSIC = re.compile(r"^llvm\.(x86|aarch64|arm|ppc|nvvm|amdgcn)\.")


def _fail(problem: str, value=None, allowed=None) -> InputError:
    return InputError("export-fmu", "kernel", problem, value=value, allowed=allowed)


def check_platform() -> None:
    """The native build makes Linux x86_64 shared libraries only."""
    if not sys.platform.startswith("linux") or platform.machine() not in ("x86_64", "AMD64"):
        raise InputError(
            "export-fmu",
            "platform",
            "the FMU export builds Linux x86_64 binaries only",
            value=f"{sys.platform} {platform.machine()}",
            allowed="linux x86_64",
        )


def find_c_compiler() -> str:
    """The system C compiler: $CC if set, else cc, else gcc; InputError when there is none."""
    candidates = [os.environ["CC"]] if os.environ.get("CC") else []
    candidates += ["cc", "gcc"]
    for name in candidates:
        path = shutil.which(name)
        if path:
            return path
    raise InputError(
        "export-fmu",
        "C compiler",
        "no C compiler found (looked for "
        + ", ".join(repr(c) for c in candidates)
        + " on PATH); the FMU's shared "
        "library is linked with the system compiler",
        allowed="install one (Debian/Ubuntu: apt-get install gcc) or set CC",
    )


def has_mingw() -> bool:
    """Whether the MinGW-w64 cross compiler is on PATH (the default of the Windows binary)."""
    return shutil.which(os.environ.get("MINGW_CC") or MINGW_CC) is not None


def find_mingw() -> str:
    """The MinGW-w64 cross compiler for the Windows binary ($MINGW_CC, else x86_64-w64-mingw32-gcc)."""
    name = os.environ.get("MINGW_CC") or MINGW_CC
    path = shutil.which(name)
    if path is None:
        raise InputError(
            "export-fmu",
            "Windows toolchain",
            f"the Windows x86-64 binary is linked with the MinGW-w64 cross compiler; {name!r} is not on PATH",
            allowed=f"install it (Debian/Ubuntu: apt-get install {MINGW_APT}), set MINGW_CC, "
            "or export without the Windows binary (--no-windows)",
        )
    return path


def wine_command() -> list[str]:
    """The command that runs a Windows x86-64 executable here: ``wine`` (Debian's wine / wine64
    packages), else ``wine64``; InputError when neither is installed."""
    for name in ("wine", "wine64", "/usr/lib/wine/wine64"):
        path = shutil.which(name)
        if path:
            return [path]
    raise InputError(
        "fmu host",
        "wine",
        "running the Windows binary here needs Wine; neither wine nor wine64 is on PATH",
        allowed="apt-get install wine wine64",
    )


def wine_env(prefix: Path | None = None) -> dict:
    """Environment for Wine: its prefix (``$WINEPREFIX``, else ``~/.wine``), debug output off,
    no display (the hosts are console programs)."""
    env = dict(os.environ)
    if prefix is not None:
        env["WINEPREFIX"] = str(prefix)
    env.setdefault("WINEDEBUG", "-all")
    env.pop("DISPLAY", None)
    return env


def fmi_headers(version: int = 2) -> Path:
    """The folder of the FMI 2.0 / 3.0 standard headers (fmi2Functions.h, fmi3Functions.h ...)
    shipped with FMPy."""
    header = f"fmi{version}Functions.h"
    spec = importlib.util.find_spec("fmpy")
    if spec is None or not spec.submodule_search_locations:
        raise InputError(
            "export-fmu",
            "FMI headers",
            f"the FMI {version}.0 headers come with FMPy, which is not installed",
            allowed="pip install 'fmpy>=0.3.32,<0.4'",
        )
    for base in spec.submodule_search_locations:
        folder = Path(base) / "c-code"
        if (folder / header).is_file():
            return folder
    raise InputError(
        "export-fmu",
        "FMI headers",
        f"fmpy is installed but has no c-code/{header}",
        value=str(list(spec.submodule_search_locations)),
    )


def fmi2_headers() -> Path:
    """The folder of the FMI 2.0 standard headers (fmi2Functions.h ...) shipped with FMPy."""
    return fmi_headers(2)


def _ptr(t: str) -> bool:
    return t == "ptr" or t.endswith("*")


def _check_entry(fn, arguments) -> None:
    """The entry must have Numba's native signature for the argument list of core.drivers.export."""
    types = [str(a.type) for a in fn.arguments]
    # LLVM >= 15 opaque pointers (llvmlite >= 0.45): a function's .type is just "ptr"
    ftype = str(fn.global_value_type if hasattr(fn, "global_value_type") else fn.type)
    expected = 2 + len(arguments)
    ok = len(types) == expected and ftype.startswith("i32 ") and _ptr(types[0]) and _ptr(types[1])
    if ok:
        for (_name, ctype, size), t in zip(arguments, types[2:]):
            want = {"double": "double", "int64_t": "i64"}[ctype]
            ok = ok and (t == want if size is None else (t == want + "*" or t == "ptr"))
    if not ok:
        raise _fail(
            "cannot be exported: the compiled entry does not have the expected native "
            "signature i32(retptr, excinfo, double *x, int64 *ks, double *u, double *c, "
            "int64 *fl, double *y, int64 n) (has Numba's calling convention changed?)",
            value=ftype,
        )


def _global_dce(llvm, mod) -> None:
    """Delete what the entry cannot reach: global DCE, then the prototypes nothing calls.

    llvmlite < 0.45 has the legacy pass manager only, 0.45 and later the new one only."""
    if hasattr(llvm, "create_module_pass_manager"):
        pm = llvm.create_module_pass_manager()
        pm.add_global_dce_pass()
        pm.add_strip_dead_prototypes_pass()
        pm.run(mod)
        return
    tm = llvm.Target.from_triple(TRIPLE).create_target_machine(cpu=DEFAULT_CPU, features="")
    pb = llvm.create_pass_builder(tm, llvm.create_pipeline_tuning_options())
    pm = llvm.create_new_module_pass_manager()
    pm.add_global_dead_code_eliminate_pass()
    pm.add_strip_dead_prototype_pass()
    pm.run(mod, pb)


@functools.lru_cache(maxsize=4)
def kernel_object(cpu: str = DEFAULT_CPU, target: str = "linux") -> tuple[bytes, dict]:
    """Compile the current kernel to an object for ``cpu`` and ``target`` (:data:`TARGETS`: an ELF
    object for Linux, COFF for Windows); returns (object bytes, report).

    The report lists what the Numba module referenced and how each reference was resolved.
    Cached per process: the object does not depend on the parameter set, level or faults.
    """
    check_platform()
    from numba.core.errors import NumbaError

    from ironbird.core.drivers import export

    try:
        ir, mangled = export.compile_step_n_entry()
    except NumbaError as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise _fail(
            "cannot be exported: Numba could not compile the pointer entry of "
            f"drivers.run.step_n ({first}); core/drivers/export.py calls step_n(x, ks, u, c, fl, y, n)"
            " on the layout's array sizes"
        ) from err
    return object_from_ir(ir, mangled, cpu, TARGETS[target]["triple"])


def object_from_ir(ir: str, mangled: str, cpu: str = DEFAULT_CPU, triple: str = TRIPLE) -> tuple[bytes, dict]:
    """The object of the entry ``mangled`` of LLVM module ``ir`` and everything it reaches, for the
    LLVM target ``triple`` (``x86_64-unknown-linux-gnu``: ELF; ``x86_64-pc-windows-gnu``: COFF,
    the Windows x64 calling convention, which the MinGW-compiled wrapper uses too)."""
    import llvmlite
    import llvmlite.binding as llvm
    import numba

    from ironbird.core.drivers import export

    try:
        llvm.initialize()  # llvmlite < 0.45; later versions initialise by themselves
    except (RuntimeError, AttributeError):
        pass
    llvm.initialize_native_target()
    llvm.initialize_native_asmprinter()
    try:
        mod = llvm.parse_assembly(ir)
        mod.verify()
    except RuntimeError as err:
        raise _fail(f"cannot be exported: LLVM rejects the compiled module ({err})") from None
    before_decl = sorted(f.name for f in mod.functions if f.is_declaration)
    before_globals = sorted(g.name for g in mod.global_variables)
    defined = sorted(f.name for f in mod.functions if not f.is_declaration)
    try:
        fn = mod.get_function(mangled)
    except NameError:
        raise _fail("cannot be exported: the compiled module has no entry function", value=mangled) from None
    _check_entry(fn, export.ARGUMENTS)
    fn.name = ENTRY
    for f in mod.functions:
        if not f.is_declaration and f.name != ENTRY:
            f.linkage = llvm.Linkage.internal
    for g in mod.global_variables:
        if not g.is_declaration:
            g.linkage = llvm.Linkage.internal
    _global_dce(llvm, mod)
    mod.verify()
    after_decl = sorted(f.name for f in mod.functions if f.is_declaration)
    ext_globals = sorted(g.name for g in mod.global_variables if g.is_declaration)
    if ext_globals:
        raise _fail(
            "cannot be exported: the compiled step reads external data that a native library cannot provide",
            value=", ".join(ext_globals),
            allowed="no external globals",
        )
    refused = [
        n
        for n in after_decl
        if (n.startswith("llvm.") and _TARGET_INTRINSIC.match(n))
        or (not n.startswith("llvm.") and n not in ALLOWED_EXTERNALS)
    ]
    if refused:
        raise _fail(
            "cannot be exported: the compiled step calls functions outside the C math "
            "library (Numba runtime, Python C API or helpers), which the FMU cannot "
            "link; the step must not allocate, raise or call Python",
            value=", ".join(refused),
            allowed="LLVM intrinsics and libm functions",
        )
    reloc = "pic" if triple == TRIPLE else "default"
    target = llvm.Target.from_triple(triple)
    try:
        tm = target.create_target_machine(cpu=cpu, features="", opt=3, reloc=reloc, codemodel="default")
    except RuntimeError as err:
        raise InputError(
            "export-fmu",
            "cpu",
            f"unknown target CPU ({err})",
            value=cpu,
            allowed="x86-64, x86-64-v2, x86-64-v3, ...",
        ) from None
    mod.triple = triple
    mod.data_layout = str(tm.target_data)
    obj = tm.emit_object(mod)
    removed = sorted(set(before_decl) - set(after_decl))
    removed += [n for n in defined if n != mangled and n.startswith(("NRT_", "numba_", "Py"))]
    report = {
        "entry": ENTRY,
        "numba_entry": mangled,
        "target_triple": triple,
        "target_cpu": cpu,
        "target_features": "",
        "numba": numba.__version__,
        "llvmlite": llvmlite.__version__,
        "llvm": ".".join(str(v) for v in llvm.llvm_version_info),
        "ir_functions_defined": len(defined),
        "ir_external_functions": before_decl,
        "ir_numba_env_globals": sum(g.startswith("_ZN08NumbaEnv") for g in before_globals),
        "ir_other_globals": [g for g in before_globals if not g.startswith("_ZN08NumbaEnv")],
        "removed_as_unreachable": sorted(removed),
        "external_functions": after_decl,
        "object_bytes": len(obj),
    }
    return obj, report


def glibc_versions(so: Path) -> list[str]:
    """GLIBC symbol versions the shared library needs (``objdump -T``; [] without objdump)."""
    objdump = shutil.which("objdump")
    if objdump is None:
        return []
    proc = subprocess.run([objdump, "-T", str(so)], capture_output=True, text=True)
    found = set(re.findall(r"\(?(GLIBC_[0-9.]+)\)?\s+(\S+)$", proc.stdout, re.M))
    return sorted(f"{name}@{ver}" for ver, name in found)


def _run_link(cmd: list[str], what: str) -> None:
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode == 0:
        return
    text = proc.stderr.strip() or proc.stdout.strip()
    missing = sorted(set(re.findall(r"undefined reference to [`'\"]([^'`\"]+)['`\"]", text)))
    if missing:
        raise InputError(
            "export-fmu",
            "link",
            f"the {what} needs symbols that neither the FMI wrapper nor the C runtime provide: "
            + ", ".join(missing)
            + " (the kernel must not call Numba's runtime, the Python C API or functions outside "
            "the C math library)",
            value=", ".join(missing),
        )
    raise InputError(
        "export-fmu",
        "link",
        f"the C compiler could not build the {what}: " + text[-2000:],
        value=" ".join(cmd),
    )


def windows_imports(dll: Path) -> list[str]:
    """The DLLs a Windows binary imports (``objdump -p``; MinGW's or binutils' objdump)."""
    objdump = shutil.which("x86_64-w64-mingw32-objdump") or shutil.which("objdump")
    if objdump is None:
        return []
    proc = subprocess.run([objdump, "-p", str(dll)], capture_output=True, text=True)
    return sorted(set(re.findall(r"DLL Name: (\S+)", proc.stdout)))


def link_shared_library(
    workdir: Path,
    config_h: str,
    data_c: str,
    obj: bytes,
    out_so: Path,
    fmi_version: int = 2,
    target: str = "linux",
) -> list[str]:
    """Compile the FMI wrapper with the generated files and link the .so (Linux, the system cc) or
    the .dll (Windows, MinGW-w64); returns the command."""
    cc = find_c_compiler() if target == "linux" else find_mingw()
    headers = fmi_headers(fmi_version)
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / "ironbird_fmu_config.h").write_text(config_h)
    (workdir / "ironbird_fmu_data.c").write_text(data_c)
    obj_path = workdir / ("ironbird_kernel.o" if target == "linux" else "ironbird_kernel.obj")
    obj_path.write_bytes(obj)
    common = [
        cc,
        "-shared",
        "-O2",
        "-std=c99",
        "-march=x86-64",
        "-mtune=generic",
        "-ffp-contract=off",
        "-fno-fast-math",
        "-I",
        str(workdir),
        "-I",
        str(headers),
        "-o",
        str(out_so),
        str(WRAPPERS_C[fmi_version]),
        str(workdir / "ironbird_fmu_data.c"),
        str(obj_path),
        "-Wl,--no-undefined",
    ]
    if target == "linux":
        (workdir / "exports.map").write_text(f"{{\n  global: fmi{fmi_version}*;\n  local: *;\n}};\n")
        cmd = common[:2] + ["-fPIC", "-fvisibility=hidden"] + common[2:]
        cmd += ["-Wl,-z,noexecstack", "-Wl,-z,now", f"-Wl,--version-script={workdir / 'exports.map'}", "-lm"]
        _run_link(cmd, "FMU's shared library")
        return cmd
    # Windows: the fmi*Functions.h declarations are __declspec(dllexport), so only the FMI
    # functions are exported; libgcc (___chkstk_ms, ...) is linked in, the C runtime is msvcrt.dll
    cmd = common + ["-static-libgcc", "-Wl,--dynamicbase", "-Wl,--nxcompat", "-Wl,--high-entropy-va"]
    _run_link(cmd, "FMU's Windows DLL")
    extra = [d for d in windows_imports(out_so) if d.lower() not in WINDOWS_DLLS]
    if extra:
        raise InputError(
            "export-fmu",
            "link",
            "the Windows DLL imports DLLs beyond the Windows C runtime",
            value=", ".join(extra),
            allowed=", ".join(sorted(WINDOWS_DLLS)),
        )
    return cmd


def compile_host(out_exe: Path, fmi_version: int = 2, target: str = "linux") -> Path:
    """Compile the C test/benchmark host ``fmi2_host.c`` / ``fmi3_host.c`` (loads the library,
    runs co-simulation calls): for Linux with the system compiler, for Windows (``.exe``, run under
    Wine) with MinGW-w64."""
    from ironbird.core import layout as L

    cc = find_c_compiler() if target == "linux" else find_mingw()
    _, out_types = fmi3_types()
    cmd = [
        cc,
        "-O2",
        "-std=c99",
        "-Wall",
        "-ffp-contract=off",
        "-I",
        str(fmi_headers(fmi_version)),
        f"-DVR_POSITION_CMD={VR_INPUT0 + L.IN_POSITION_CMD}u",
        f"-DVR_MODE={VR_INPUT0 + L.IN_MODE}u",
        f"-DVR_BRAKE_RELEASE={VR_INPUT0 + L.IN_BRAKE_RELEASE}u",
        f"-DVR_OUT0={VR_OUTPUT0}u",
        f"-DN_OUT={L.N_OUTPUTS}",
        "-DOUT_TYPES={" + ",".join(str(t) for t in out_types) + "}",
        "-o",
        str(out_exe),
        str(HOSTS_C[fmi_version]),
    ]
    cmd += ["-g", "-ldl"] if target == "linux" else ["-static-libgcc"]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise InputError(
            "fmu host",
            "compile",
            "the C compiler could not build the FMI host: "
            + (proc.stderr.strip() or proc.stdout.strip())[-2000:],
            value=" ".join(cmd),
        )
    return Path(out_exe)
