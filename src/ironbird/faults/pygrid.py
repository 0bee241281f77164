"""Scalar arithmetic on many values at once: a fault map's scalar formulas evaluated on a whole
grid in a few NumPy passes, bit for bit what the point-by-point evaluation gives.

The map generators (``tts_map.solve_phase_a``) are written for scalars: Python ``float`` /
``complex`` and NumPy's ``float64`` / ``complex128`` scalars (the grid coordinates come from
``np.linspace``).  Evaluating them point by point costs ~20 ms per EMTTS map, once per run in a
campaign that disperses a parameter the map reads.  Passing NumPy arrays would change the
results in the last bits.  The two scalar kinds round differently: CPython's complex quotient
(``_Py_c_quot``, Smith's method) divides by the scaled denominator, NumPy's scalar quotient
multiplies by its reciprocal; and which one a formula uses depends on its operands' types
(``1j * x`` with ``x`` a ``float64`` is a Python complex, ``x * 1j`` a ``complex128``).
:class:`Real` and :class:`Complex` hold float64 arrays, remember the scalar kind they stand for
and apply that kind's rules, operation by operation, as separate (correctly rounded, never fused)
NumPy operations, so a formula evaluated on them gives exactly the array of its scalar results
(``tests/faults/test_fault_maps.py`` checks the EMTTS map bit for bit).

Supported: ``+ - * /`` between them and Python / NumPy scalars, unary ``-``, ``abs``, a real
``** int``, ``.real`` / ``.imag``.  A case the array form does not reproduce (a zero divisor, a
non-finite value, an unsupported operation) raises :class:`Unsupported`; the caller then
evaluates point by point.
"""

from __future__ import annotations

import sys

import numpy as np

# Python >= 3.14 computes mixed real-complex operations without promoting the real operand
# (C99 Annex G); the array form is exact only for the promoting rules
_PROMOTES = sys.version_info < (3, 14)


class Unsupported(TypeError):
    """The array form cannot reproduce the scalar evaluation here (evaluate point by point)."""


def _kind(o):
    """(is_complex, is_numpy, re, im) of an operand, or None for an unknown type."""
    if isinstance(o, Complex):
        return True, o.numpy, o.re, o.im
    if isinstance(o, Real):
        return False, o.numpy, o.v, None
    if isinstance(o, np.complexfloating):
        return True, True, np.float64(o.real), np.float64(o.imag)
    if isinstance(o, np.floating):
        return False, True, np.float64(o), None
    if isinstance(o, complex):
        return True, False, np.float64(o.real), np.float64(o.imag)
    if isinstance(o, (bool, int, float)):
        return False, False, np.float64(o), None
    return None


def _check_finite(*arrays) -> None:
    for a in arrays:
        if not np.all(np.isfinite(a)):
            raise Unsupported("non-finite value")


def _binary(a, b, op: str):
    """``a op b`` with the result kind and rounding of the scalar evaluation."""
    ka, kb = _kind(a), _kind(b)
    if ka is None or kb is None:
        return NotImplemented
    ca, na, ar, ai = ka
    cb, nb, br, bi = kb
    if not (ca or cb):
        numpy = na or nb
        if op == "/":
            if np.any(br == 0.0):
                raise Unsupported("division by zero")
            return Real(ar / br, numpy)
        return Real({"+": np.add, "-": np.subtract, "*": np.multiply}[op](ar, br), numpy)
    if not _PROMOTES:
        raise Unsupported("mixed real-complex rules of Python >= 3.14")
    # NumPy's rules when either is a complex128, or the left a float64 (its operator runs first
    # and handles a Python complex); CPython's otherwise (complex's operator takes float64)
    numpy = (ca and na) or (cb and nb) or (na and not ca)
    zero = np.zeros(1)[0]
    ai = zero if ai is None else ai  # a real operand is promoted to complex(x, 0.0)
    bi = zero if bi is None else bi
    if op == "+":
        return Complex(ar + br, ai + bi, numpy)
    if op == "-":
        return Complex(ar - br, ai - bi, numpy)
    if op == "*":  # _Py_c_prod and NumPy's multiply alike
        return Complex(ar * br - ai * bi, ar * bi + ai * br, numpy)
    abr, abi = np.abs(br), np.abs(bi)
    _check_finite(br, bi)
    if np.any((abr == 0.0) & (abi == 0.0)):
        raise Unsupported("complex division by zero")
    by_re = abr >= abi
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if numpy:  # NumPy: times the reciprocal of the scaled denominator
            rat = np.where(by_re, bi / br, br / bi)
            scl = 1.0 / np.where(by_re, br + bi * rat, bi + br * rat)
            re = np.where(by_re, (ar + ai * rat) * scl, (ar * rat + ai) * scl)
            im = np.where(by_re, (ai - ar * rat) * scl, (ai * rat - ar) * scl)
        else:  # CPython's _Py_c_quot: divided by the scaled denominator
            rat = np.where(by_re, bi / br, br / bi)
            den = np.where(by_re, br + bi * rat, br * rat + bi)
            re = np.where(by_re, (ar + ai * rat) / den, (ar * rat + ai) / den)
            im = np.where(by_re, (ai - ar * rat) / den, (ai * rat - ar) / den)
    return Complex(re, im, numpy)


class _Ops:
    __array_ufunc__ = None  # ndarray op value: defer to the reflected operators below

    def __add__(self, o):
        return _binary(self, o, "+")

    def __radd__(self, o):
        return _binary(o, self, "+")

    def __sub__(self, o):
        return _binary(self, o, "-")

    def __rsub__(self, o):
        return _binary(o, self, "-")

    def __mul__(self, o):
        return _binary(self, o, "*")

    def __rmul__(self, o):
        return _binary(o, self, "*")

    def __truediv__(self, o):
        return _binary(self, o, "/")

    def __rtruediv__(self, o):
        return _binary(o, self, "/")


class Real(_Ops):
    """Real values (``numpy``: standing for float64 scalars, else Python floats)."""

    def __init__(self, v, numpy: bool = True):
        self.v = np.asarray(v, dtype=np.float64)
        self.numpy = bool(numpy)

    def __neg__(self):
        return Real(-self.v, self.numpy)

    def __abs__(self):
        return Real(np.abs(self.v), self.numpy)

    def __pow__(self, n):
        if not isinstance(n, int) or isinstance(n, bool):
            raise Unsupported("Real ** n: n must be an int")
        # float ** int and float64 ** int are both the C library's pow(), which need not equal
        # x * x in the last bit: called per value
        _check_finite(self.v)
        flat = [x ** float(n) for x in self.v.ravel().tolist()]
        return Real(np.array(flat, dtype=np.float64).reshape(self.v.shape), self.numpy)

    @property
    def real(self):
        return self


class Complex(_Ops):
    """Complex values as two float64 arrays (``numpy``: standing for complex128 scalars, else
    Python complex)."""

    def __init__(self, re, im, numpy: bool = True):
        self.re, self.im = np.broadcast_arrays(np.asarray(re, np.float64), np.asarray(im, np.float64))
        self.numpy = bool(numpy)

    def __neg__(self):
        return Complex(-self.re, -self.im, self.numpy)

    def __abs__(self):  # _Py_c_abs and NumPy's npy_cabs: hypot() for finite values
        _check_finite(self.re, self.im)
        return Real(np.hypot(self.re, self.im), self.numpy)

    def __pow__(self, n):
        raise Unsupported("Complex ** n")

    @property
    def real(self):
        return Real(self.re, self.numpy)

    @property
    def imag(self):
        return Real(self.im, self.numpy)


def values(x, shape) -> np.ndarray:
    """The float64 array (of ``shape``) of a real result."""
    if isinstance(x, Real):
        return np.broadcast_to(x.v, shape)
    if isinstance(x, (bool, int, float, np.floating)):
        return np.full(shape, float(x))
    raise Unsupported(f"not a real value: {type(x).__name__}")


__all__ = ["Complex", "Real", "Unsupported", "values"]
