"""The compiled step has no allocation, no Python object, no exception path (checked in its LLVM IR)."""

import re

import pytest
from numba import njit

from ironbird.core import step as kernel
from ironbird.sim.model import Model

FORBIDDEN = ("NRT_", "Py", "numba_", ".const.picklebuf")


def _native_functions(ir):
    for body in re.split(r"\n(?=define )", ir):
        if not body.startswith("define"):
            continue
        name = re.match(r'define[^@]*@"?([^"(]+)', body).group(1)
        # the cpython/cfunc wrappers box and unbox arguments for calls from Python; NRT_decref
        # is a runtime helper emitted into every module
        if name.startswith(("_ZN7cpython", "cfunc.", "NRT_")):
            continue
        yield name, body


@pytest.mark.slow
def test_step_native_code_has_no_allocation_python_or_raise():
    m = Model(level="V22")  # every feature and every fault switched on
    fresh = njit(error_model="numpy")(kernel.step.py_func)  # uncached copy: its IR is inspectable
    fresh(m.x, m.ks, m.u, m.coefficients, m.flags, m.y)
    ir = next(iter(fresh.inspect_llvm().values()))
    functions = list(_native_functions(ir))
    assert any("4step4step" in name for name, _ in functions)
    for name, body in functions:
        for token in FORBIDDEN:
            assert token not in body, (name, token)
        # Numba's native functions return a status: anything but 0 would be a raised exception
        assert set(re.findall(r"ret i32 (-?\d+)", body)) <= {"0"}, name


def _violations(fn, *args):
    fn(*args)
    ir = next(iter(fn.inspect_llvm().values()))
    return [(n, t) for n, b in _native_functions(ir) for t in FORBIDDEN if t in b]


def test_the_ir_check_catches_an_exception_path_and_an_allocation():
    import numpy as np

    def divide(a):  # Python error model: ZeroDivisionError path
        return a[0] / a[1]

    def allocate(a):
        return np.zeros(3)[0] + a[0]

    arg = np.array([1.0, 2.0])
    assert _violations(njit(divide), arg)
    assert _violations(njit(allocate), arg)
    assert not _violations(njit(error_model="numpy")(divide), arg)
