"""The one compilation policy of every kernel: nopython, cached, numpy error model.

``error_model="numpy"`` makes float division by zero return inf/nan instead of raising
ZeroDivisionError, so that no compiled step contains an exception path (the step itself never
divides by a value that can be zero; this removes the check and the branch).
"""

from numba import njit

kernel = njit(cache=True, error_model="numpy")

# Large scalar helpers whose callers must vectorise across lanes (``core.soa``): inlined at Numba IR
# level, so LLVM sees the loop body whole instead of a call it cannot vectorise.
inline_kernel = njit(cache=True, error_model="numpy", inline="always")
