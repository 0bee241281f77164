"""The step's form of the averaged dead-time and device-drop errors (core.physics.inverter).

``leg_error_third`` is ``-v_err smooth_sign(i / i_band) / 3`` with the band and the sign folded
into the fraction's coefficients (sim.coefficients) and the current clamped at the point where
the fraction reaches 1 instead of clamping the result; ``dead_time_dq`` is the Park transform of
the three errors and the zero-sequence-free phase errors, without a division.  Both must equal
the reference forms (``device_errors`` and ``park``) to rounding, for every band the schema
allows."""

import math

import numpy as np
import pytest

from ironbird.core import layout as L
from ironbird.core.physics.inverter import (
    ONE_THIRD,
    TANH_DEN,
    TANH_NUM,
    TANH_SAT_X,
    dead_time_dq,
    device_errors,
    leg_error_third,
    smooth_sign,
)
from ironbird.core.physics.motor import inverse_park, park
from ironbird.params import load_params
from ironbird.sim.coefficients import build_coefficients
from ironbird.sim.levels import get_level

V_ERR = 1.08


def _coeffs(band):
    ps = load_params().with_overrides([f"inverter.sign_smoothing_current_a={band!r}"])
    c = build_coefficients(ps, get_level("full"))
    return tuple(c[L.C_DT_N0 + k] for k in range(10))


def test_the_saturation_point_is_where_the_fraction_reaches_one():
    x = TANH_SAT_X
    n = x * (TANH_NUM[0] + x * x * (TANH_NUM[1] + x * x * (TANH_NUM[2] + x * x * TANH_NUM[3])))
    d = TANH_DEN[0] + x * x * (TANH_DEN[1] + x * x * (TANH_DEN[2] + x * x * TANH_DEN[3]))
    assert n / d == pytest.approx(1.0, abs=1e-15)
    assert smooth_sign(x * (1 - 1e-9)) < 1.0 and smooth_sign(x * (1 + 1e-9)) == 1.0


@pytest.mark.parametrize("band", [1e-4, 0.05, 0.75, 3.0, 100.0])
def test_leg_error_third_is_the_smoothed_sign_error_over_three(band):
    k = _coeffs(band)
    v3 = V_ERR * ONE_THIRD
    for x in np.concatenate([np.linspace(-8.0, 8.0, 4001), [-TANH_SAT_X, TANH_SAT_X, 0.0, 1e-300]]):
        i = float(x) * band
        e = leg_error_third(i, *k, v3)
        ref = -V_ERR * smooth_sign(i / band) / 3.0
        assert e == pytest.approx(ref, rel=1e-13, abs=1e-15)
        assert abs(e) <= v3 * (1.0 + 1e-15)
        assert leg_error_third(-i, *k, v3) == pytest.approx(-e, rel=1e-15, abs=0.0)
    assert leg_error_third(1e9 * band, *k, v3) == pytest.approx(-v3, rel=1e-15)
    assert leg_error_third(-1e9 * band, *k, v3) == pytest.approx(v3, rel=1e-15)


def test_dead_time_dq_is_the_park_transform_of_the_errors():
    rng = np.random.default_rng(3)
    k = _coeffs(0.75)
    for _ in range(500):
        th = rng.uniform(0, 2 * math.pi)
        c, s = math.cos(th), math.sin(th)
        ia, ib, ic = (x + rng.uniform(-0.5, 0.5) for x in inverse_park(*rng.uniform(-6, 6, 2), c, s))
        dva, dvb, dvc = device_errors(ia, ib, ic, V_ERR, 1 / 0.75)
        ref_d, ref_q, ref_0 = park(dva, dvb, dvc, c, s)
        thirds = [leg_error_third(i, *k, V_ERR * ONE_THIRD) for i in (ia, ib, ic)]
        d, q, da, db, dc = dead_time_dq(*thirds, c, s)
        assert (d, q) == pytest.approx((ref_d, ref_q), abs=1e-12)
        assert (da, db, dc) == pytest.approx((dva - ref_0, dvb - ref_0, dvc - ref_0), abs=1e-12)
        assert sum(thirds) == pytest.approx(ref_0, abs=1e-12)  # the zero sequence of the errors
