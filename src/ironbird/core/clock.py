"""The CPU cycle counter inside compiled code.

``read_cycles()`` is a Numba intrinsic that emits ``llvm.readcyclecounter`` (``rdtsc`` on x86-64,
``cntvct_el0``/``pmccntr`` on AArch64 where the kernel allows it), so a compiled loop can time
each step for a few nanoseconds without leaving compiled code.  The counter is in *counter ticks*:
on x86 with an invariant TSC (``constant_tsc``/``nonstop_tsc`` in /proc/cpuinfo) they tick at a
fixed rate whatever the core clock does; ``ironbird.rt.timebase.calibrate`` converts them to
seconds against the monotonic clock.  ``rdtsc`` is not serialising: a reading can move by a few
instructions around the code it brackets, which is well below the ~100 ns of one step.

Where LLVM has no cycle counter for the target, ``llvm.readcyclecounter`` returns 0: callers
check :func:`counter_works` and fall back to the wall clock.

The llvmlite IR module is reached through ``numba.core.cgutils`` (which re-exports it) because
core/ may import only numpy, numba and math.
"""

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from ironbird.core.jit import kernel

_ir = cgutils.ir


@intrinsic
def read_cycles(typingctx):
    """Current value of the CPU cycle counter (int64 ticks); compiled code only."""
    sig = types.int64()

    def codegen(context, builder, signature, args):
        fnty = _ir.FunctionType(_ir.IntType(64), [])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.readcyclecounter")
        return builder.call(fn, [])

    return sig, codegen


@kernel
def cycles():
    """The cycle counter, callable from Python (plus the ~100 ns of a compiled-function call)."""
    return read_cycles()


@kernel
def empty_timed_loop(cyc):
    """The timed loop of ``core.drivers.timed`` with nothing inside: cyc[k] = cost of the bracketing
    itself (the bias each per-step TET reading carries)."""
    for k in range(cyc.shape[0]):
        t0 = read_cycles()
        t1 = read_cycles()
        cyc[k] = t1 - t0


def counter_works() -> bool:
    """True when the counter advances (LLVM returns 0 on targets without one)."""
    a = cycles()
    b = cycles()
    return b > a > 0
