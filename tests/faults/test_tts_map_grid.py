"""The EMTTS map on the whole grid at once (faults.pygrid) is bit for bit the point-by-point
evaluation of the same scalar formulas, for the reference set and for dispersed parameters."""

import math
import random

import numpy as np
import pytest

from ironbird.faults import pygrid as G
from ironbird.faults.tts_map import build_tts_map, build_tts_map_pointwise, tts_map_for
from ironbird.params import load_params

PS = load_params()


def _args(ps):
    return (
        ps["motor.resistance_ohm"],
        0.5 * (ps["motor.d_inductance_h"] + ps["motor.q_inductance_h"]),
        ps["faults.tts_short_resistance_ohm"],
        ps["faults.tts_max_fraction"],
        1.25 * ps["motor.pole_pairs"] * ps["motor.max_speed_rad_s"],
    )


def _bits(a):
    return np.ascontiguousarray(a).view(np.int64)


def test_grid_map_is_the_pointwise_map_bit_for_bit():
    base = _args(PS)
    rng = random.Random(19)
    cases = [base] + [
        (
            base[0] * rng.uniform(0.5, 2.0),
            base[1] * rng.uniform(0.5, 2.0),
            base[2] * 10 ** rng.uniform(-3, 3),
            rng.uniform(0.01, 0.5),
            base[4] * rng.uniform(0.1, 3.0),
        )
        for _ in range(24)
    ]
    for c in cases:
        grid, point = build_tts_map(*c), build_tts_map_pointwise(*c)
        assert grid.shape == point.shape == (16, 32, 8)
        np.testing.assert_array_equal(_bits(grid), _bits(point), err_msg=f"arguments {c}")
    table, w_max, we_max = tts_map_for(PS)
    np.testing.assert_array_equal(_bits(table), _bits(build_tts_map_pointwise(*_args(PS))))
    assert (w_max, we_max) == (base[3], base[4])


def test_each_scalar_kind_keeps_its_own_rounding():
    # CPython's complex quotient divides, NumPy's scalar quotient multiplies by the reciprocal:
    # the arrays reproduce each, and the kind follows the operands as the scalars' does
    rng = random.Random(7)
    a = [complex(rng.uniform(-9, 9), rng.uniform(-9, 9)) for _ in range(2000)]
    b = [complex(rng.uniform(-9, 9), rng.uniform(-9, 9)) for _ in range(2000)]
    A = G.Complex([z.real for z in a], [z.imag for z in a], numpy=False)
    B = G.Complex([z.real for z in b], [z.imag for z in b], numpy=False)
    py = A / B
    assert not py.numpy
    assert [complex(r, i) for r, i in zip(py.re, py.im)] == [x / y for x, y in zip(a, b)]
    An, Bn = G.Complex(A.re, A.im, numpy=True), G.Complex(B.re, B.im, numpy=True)
    nq = An / Bn
    want = [np.complex128(x) / np.complex128(y) for x, y in zip(a, b)]
    assert [complex(r, i) for r, i in zip(nq.re, nq.im)] == [complex(w) for w in want]
    differ = sum(x / y != complex(w) for x, y, w in zip(a, b, want))
    assert differ > 0  # the two rules really differ on some of these values
    # float64 * complex is NumPy's; complex * float64 and float * complex are CPython's
    x = G.Real(np.linspace(0.5, 2.0, 5))
    assert (x * 1j).numpy and not (1j * x).numpy and not (2.0 * G.Complex(1.0, 1.0, False)).numpy
    assert (G.Complex(1.0, 1.0, False) - np.complex128(1j)).numpy
    # a real ** int is the C library's pow, value by value
    assert list((x**2).v) == [v**2 for v in np.linspace(0.5, 2.0, 5)]


def test_cases_the_arrays_cannot_reproduce_are_refused_and_fall_back():
    one = G.Complex([1.0, 2.0], [0.0, 1.0], numpy=False)
    with pytest.raises(G.Unsupported, match="division by zero"):
        one / G.Complex([1.0, 0.0], [1.0, 0.0], numpy=False)
    with pytest.raises(G.Unsupported, match="division by zero"):
        G.Real([1.0, 2.0]) / G.Real([1.0, 0.0])
    with pytest.raises(G.Unsupported, match="non-finite"):
        abs(G.Complex([math.inf], [0.0]))
    with pytest.raises(G.Unsupported):
        one**2
    assert one.__add__("text") is NotImplemented
    # an inductance of 0 at standstill makes a zero divisor: the map is then built point by
    # point and is exactly that
    c = (0.1, 0.0, 0.0, 0.2, 100.0)
    with np.errstate(all="ignore"):
        try:
            point = build_tts_map_pointwise(*c)
        except ZeroDivisionError:
            with pytest.raises(ZeroDivisionError):
                build_tts_map(*c)
        else:
            np.testing.assert_array_equal(_bits(build_tts_map(*c)), _bits(point))
