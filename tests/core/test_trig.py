"""The inline sincos used by the step agrees with libm."""

import math

import numpy as np

from ironbird.core.trig import sincos


def test_sincos_matches_libm_over_the_angles_a_rotor_reaches():
    rng = np.random.default_rng(7)
    angles = np.concatenate(
        [
            np.linspace(-20.0, 20.0, 40001),
            rng.uniform(-1e6, 1e6, 20000),
            [0.0, math.pi / 4, math.pi / 2, math.pi, -math.pi / 2],
        ]
    )
    err = max(
        max(abs(s - math.sin(a)), abs(c - math.cos(a))) for a, (s, c) in ((a, sincos(a)) for a in angles)
    )
    assert err < 5e-15


def test_sincos_quadrants_exact_points():
    for k in range(-8, 9):
        s, c = sincos(k * math.pi / 2)
        assert abs(s - math.sin(k * math.pi / 2)) < 1e-15
        assert abs(c - math.cos(k * math.pi / 2)) < 1e-15
