"""The one compilation policy of the package: every compiled function is decorated here.

Decorators (each keeps the flags its kernels had before they were gathered here, so the machine
code, and every result, is unchanged):

* ``kernel``               nopython, cached, numpy error model: float division by zero returns
                           inf/nan instead of raising ZeroDivisionError, so no compiled step
                           contains an exception path (the step never divides by a value that can
                           be zero; this removes the check and the branch).
* ``inline_kernel``        the same, inlined at Numba IR level into its callers: large scalar
                           helpers whose callers vectorise across lanes (``core.soa``), so LLVM
                           sees the loop body whole instead of a call it cannot vectorise.
* ``parallel_kernel``      the same, with ``prange`` loops run across Numba threads.
* ``python_error_kernel``  nopython, cached, Python error model (a division by zero raises): the
                           high-fidelity reference model (``hifi``), offline only, where a
                           division by zero is a defect to surface, not a value to carry on with.
                           Everything that runs in the real-time loop (core, rt, link) uses
                           ``kernel``: no exception path.
* ``native_entry(sig)``    compiled at once for ``sig``, without the on-disk cache and without the
                           CPython and cfunc wrappers: the native entry of ``core.drivers.export``.

Every decorated function is registered in ``KERNELS`` (``"module.qualname"`` -> dispatcher;
under ``NUMBA_DISABLE_JIT`` nothing is compiled and the plain Python function is returned).

Cache binding.  Numba validates a cached function only against the modification stamp of the
file that defines it, yet a kernel embeds the code of every kernel it calls or inlines: after an
edit of ``core/physics/eacu.py`` a cached ``core/drivers/run.py`` step or ``hifi/controller.py``
sample would keep running the old controller.  So at decoration time the cache stamp of every
cached kernel is extended with :func:`sources_digest` of its defining file: a digest of every
``ironbird/core/**.py`` and, for a kernel outside ``core``, of every source of its own subpackage
(``ironbird/hifi/**.py``, ``ironbird/link/**.py``, ...).  Any change there invalidates those
cache entries; the next call compiles and caches them again.  Only Numba's in-memory cache
objects are touched, never a file.  A compiled function may therefore call or read (as a frozen
global) only ``core`` and its own subpackage (``tests/core/test_jit.py`` checks it).

LLVM options (:data:`LLVM_OPTIONS`, set once at import, before anything is compiled).  The lane
kernel (``core.soa``) reads a block array and a coefficient array in one loop over the lanes; LLVM
vectorises such a loop behind one run-time overlap check of the two arrays, but only when it can
merge the bounds of every access into one group per array.  Its default budget for that merge
(``-memory-check-merge-threshold``, 100 comparisons) is smaller than a phase of the step, whose
loops then stay scalar.  Raising it changes only which loops vectorise, never a value (no fast-math,
no reassociation: every result is bit for bit the same).  On an AVX-512 machine whose LLVM
tuning prefers 256-bit vectors (Intel Skylake-X and later: ``prefer-256-bit``), the loops use
the full 512-bit width (``-prefer-256-bit`` added to the target features) unless
``NUMBA_CPU_FEATURES`` is set.

This module imports only numba, llvmlite (numba's LLVM binding) and the standard library, so that
``core`` can use it.
"""

import hashlib
from pathlib import Path

import llvmlite.binding as llvm
import numba
from numba import njit, prange  # noqa: F401  (prange: the loop of parallel_kernel functions)
from numba.core.dispatcher import Dispatcher

CORE = Path(__file__).resolve().parent
PACKAGE = CORE.parent

#: every compiled function of the package: ``"module.qualname"`` -> Numba dispatcher
KERNELS: dict[str, Dispatcher] = {}

_TREE_DIGESTS: dict[Path, str] = {}

#: LLVM command-line options of every compile (see the module docstring)
LLVM_OPTIONS = ("-memory-check-merge-threshold=4096",)
for _opt in LLVM_OPTIONS:
    llvm.set_option("ironbird", _opt)


def _full_vector_width() -> None:
    """Let LLVM use 512-bit vectors where the CPU has AVX-512 but its tuning prefers 256 bits."""
    if numba.config.CPU_FEATURES is not None:  # NUMBA_CPU_FEATURES: the user's choice
        return
    llvm.initialize_native_target()
    features = llvm.get_host_cpu_features()
    if features.get("avx512f"):
        features["prefer-256-bit"] = False
        numba.config.CPU_FEATURES = features.flatten()


_full_vector_width()


def tree_digest(root: Path) -> str:
    """sha256 of the names (relative to ``root``'s parent) and contents of every ``*.py`` file
    under the folder ``root``, or of the file ``root`` itself."""
    h = hashlib.sha256()
    for p in [root] if root.is_file() else sorted(root.rglob("*.py")):
        h.update(p.relative_to(root.parent).as_posix().encode() + b"\0")
        h.update(p.read_bytes() + b"\0")
    return h.hexdigest()


def source_scope(path) -> tuple[Path, ...]:
    """The sources a kernel defined in the file ``path`` may compile in: ``ironbird/core``, and
    for a file elsewhere in the package its top-level subpackage folder (or the file itself when
    it is a top-level module, or outside the package)."""
    path = Path(path).resolve()
    try:
        parts = path.relative_to(PACKAGE).parts
    except ValueError:
        return (CORE, path)
    if parts[0] == CORE.name:
        return (CORE,)
    return (CORE, PACKAGE / parts[0] if len(parts) > 1 else path)


def sources_digest(path) -> str:
    """Digest of every source in :func:`source_scope` of ``path`` (read once per process)."""
    h = hashlib.sha256()
    for root in source_scope(path):
        if root not in _TREE_DIGESTS:
            _TREE_DIGESTS[root] = tree_digest(root)
        h.update(_TREE_DIGESTS[root].encode())
    return h.hexdigest()


def _bind_cache(disp: Dispatcher, name: str) -> None:
    """Extend the cache stamp of ``disp`` with the digest of the sources it may compile in."""
    cache_file = getattr(getattr(disp, "_cache", None), "_cache_file", None)
    if not hasattr(cache_file, "_source_stamp"):
        raise RuntimeError(
            f"cannot bind the Numba cache of {name} to its sources: the internals "
            f"of Numba {numba.__version__} differ from those of 0.60/0.61"
        )
    stamp = cache_file._source_stamp
    cache_file._source_stamp = (stamp, "ironbird-sources", sources_digest(disp.py_func.__code__.co_filename))


def _policy(*args, **flags):
    """A decorator compiling with ``njit(*args, **flags)``, registering the dispatcher and, when
    cached, binding its cache to its sources."""

    def decorate(fn):
        name = f"{fn.__module__}.{fn.__qualname__}"
        disp = njit(*args, **flags)(fn)
        if not isinstance(disp, Dispatcher):  # NUMBA_DISABLE_JIT: the Python function
            return disp
        if flags.get("cache"):
            _bind_cache(disp, name)
        KERNELS[name] = disp
        return disp

    return decorate


kernel = _policy(cache=True, error_model="numpy")
inline_kernel = _policy(cache=True, error_model="numpy", inline="always")
parallel_kernel = _policy(cache=True, error_model="numpy", parallel=True)
python_error_kernel = _policy(cache=True)


def native_entry(signature):
    """Decorator: compile at once for ``signature``, uncached (a cached library cannot show its
    LLVM IR), numpy error model, without the CPython and cfunc wrappers, so the LLVM module holds
    only native code with Numba's native calling convention (``core.drivers.export``)."""
    return _policy(signature, no_cpython_wrapper=True, no_cfunc_wrapper=True, error_model="numpy")
