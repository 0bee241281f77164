"""A C-callable entry of the compiled step, for native export (``ironbird.fmu``).

``compile_step_n_entry()`` compiles, with Numba, a thin wrapper that views six raw pointers as the
kernel's flat arrays (``numba.carray``, no copy, no allocation) and calls ``drivers.run.step_n`` -- the
current kernel, whatever it is: nothing of the kernel is copied here.  The wrapper is compiled
without the CPython and cfunc wrappers (``no_cpython_wrapper``/``no_cfunc_wrapper``), so its LLVM
module holds only the native code: the entry keeps Numba's native calling convention

    int32 entry(void **retptr, void **excinfo, double *x, int64 *ks, double *u, double *c,
                int64 *fl, double *y, int64 n)

whose int32 is a status (``STATUS_OK``: returned normally; anything else: an exception was raised,
which the kernel never does).  A ``numba.cfunc`` would give a plain C signature instead, but its
wrapper reports exceptions through the Python C API (``numba_gil_ensure``, ``PyErr_*``...), which a
native library cannot link; the status return keeps the error path in C.

Array sizes are fixed by ``layout`` at compile time.  The wrapper is compiled without the on-disk
cache (a cached library cannot show its LLVM IR); the kernel functions it calls come from their
own cache.
"""

from numba import carray, types
from numba.core import callconv

from ironbird.core import layout as L
from ironbird.core.drivers import run as K
from ironbird.core.jit import native_entry

#: argument order of the entry after (retptr, excinfo), and the element type behind each pointer
ARGUMENTS = (
    ("x", "double", L.N_STATES),
    ("ks", "int64_t", L.N_KSTATES),
    ("u", "double", L.N_INPUTS),
    ("c", "double", L.N_COEFFS),
    ("fl", "int64_t", L.N_FLAGS),
    ("y", "double", L.N_OUTPUTS),
    ("n", "int64_t", None),
)

#: return codes of Numba's native calling convention that mean "returned normally"
#: (a function returning None reports RETCODE_NONE)
STATUS_OK = (int(callconv.RETCODE_OK.constant), int(callconv.RETCODE_NONE.constant))

_F64P = types.CPointer(types.float64)
_I64P = types.CPointer(types.int64)
SIGNATURE = types.void(_F64P, _I64P, _F64P, _F64P, _I64P, _F64P, types.int64)

_NS, _NK, _NI, _NC, _NF, _NO = (L.N_STATES, L.N_KSTATES, L.N_INPUTS, L.N_COEFFS, L.N_FLAGS, L.N_OUTPUTS)


def _step_n_pointers(xp, kp, up, cp, fp, yp, n):
    """step_n on arrays given as raw pointers: n steps with the inputs u held."""
    K.step_n(
        carray(xp, (_NS,)),
        carray(kp, (_NK,)),
        carray(up, (_NI,)),
        carray(cp, (_NC,)),
        carray(fp, (_NF,)),
        carray(yp, (_NO,)),
        n,
    )


def compile_step_n_entry():
    """Compile the pointer entry of ``step_n``; returns ``(llvm_ir, entry_symbol)``.

    ``llvm_ir`` is the whole optimised LLVM module of the entry with every kernel function it
    calls linked in; ``entry_symbol`` the name of the entry in it.
    """
    disp = native_entry(SIGNATURE)(_step_n_pointers)
    sig = disp.signatures[0]
    cres = disp.overloads[sig]
    return cres.library.get_llvm_str(), cres.fndesc.mangled_name
