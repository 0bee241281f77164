"""The stator-frame zero-order hold of the phase voltages (core.physics.inverter.stator_hold):
against the mean of exp(-j w_e t) over the step computed by quadrature, its limits, and its effect
on the d axis against the high-fidelity model, which holds the phase voltages itself."""

import math

import numpy as np
import pytest

from ironbird.core.physics.inverter import HOLD_SERIES_MAX, stator_hold
from ironbird.core.physics.motor import inverse_park, park


def _mean_by_quadrature(psi):
    """(Re, -Im) of the mean of exp(-j psi t) over t in [0, 1], by adaptive quadrature."""
    from scipy.integrate import quad

    re = quad(lambda t: math.cos(psi * t), 0.0, 1.0, epsabs=1e-13)[0]
    im = quad(lambda t: -math.sin(psi * t), 0.0, 1.0, epsabs=1e-13)[0]
    return re, -im


@pytest.mark.parametrize("psi", [0.0, 1e-6, 0.026, -0.3, 0.49999, 0.5, -0.5, 1.25, -3.0, 10.0])
def test_matches_the_mean_of_the_turning_vector(psi):
    a, b = stator_hold(psi)
    if psi == 0.0:
        assert (a, b) == (1.0, 0.0)
        return
    qa, qb = _mean_by_quadrature(psi)
    assert a == pytest.approx(qa, abs=1e-9)
    assert b == pytest.approx(qb, abs=1e-9)
    # closed form [1]
    assert a == pytest.approx(math.sin(psi) / psi, abs=1e-10)
    assert b == pytest.approx((1.0 - math.cos(psi)) / psi, abs=1e-10)


def test_continuous_where_the_series_hands_over_and_zero_over_a_revolution():
    lo = stator_hold(np.nextafter(HOLD_SERIES_MAX, 0.0))
    hi = stator_hold(HOLD_SERIES_MAX)
    assert lo == pytest.approx(hi, abs=1e-10)
    a, b = stator_hold(2.0 * math.pi)  # a full electrical turn within the step: the mean is zero
    assert abs(a) < 1e-12 and abs(b) < 1e-12
    a, b = stator_hold(0.026)  # a lag of psi/2 and the gain sinc(psi/2)
    assert math.atan2(-b, a) == pytest.approx(-0.013, rel=1e-9)
    assert math.hypot(a, b) == pytest.approx(math.sin(0.013) / 0.013, rel=1e-9)


def test_same_as_holding_the_phase_voltages_and_turning_the_park_transform():
    """Hold (v_a, v_b, v_c) from the inverse Park at angle th0 and average their Park transform
    over the rotor's turn th0 .. th0 + psi: the dq mean is (a v_d + b v_q, a v_q - b v_d)."""
    v_d, v_q, th0, psi = -2.0, 50.0, 0.7, 0.4
    va, vb, vc = inverse_park(v_d, v_q, math.cos(th0), math.sin(th0))
    ths = th0 + psi * (np.arange(40000) + 0.5) / 40000
    dq = np.array([park(va, vb, vc, math.cos(t), math.sin(t))[:2] for t in ths]).mean(axis=0)
    a, b = stator_hold(psi)
    assert dq == pytest.approx((a * v_d + b * v_q, a * v_q - b * v_d), abs=1e-6)


@pytest.mark.slow
def test_d_axis_follows_the_hifi_model_after_a_speed_step():
    """current_loop (1000 rpm imposed at 5 ms, psi = 0.026 per step): with the hold the real-time
    i_d follows the hifi within 0.025 A rms (5 % of its 0.57 A span; 0.058 A without the hold) and
    v_d within 0.15 V rms (0.48 V without: the d axis then misses the -b v_q of the hold)."""
    from ironbird.analysis.calibration.fit import run_model
    from ironbird.hifi import simulate_hifi
    from ironbird.params import load_params
    from ironbird.scenarios.scenario import load_scenario

    ps = load_params(None, ["sensors.noise_enabled=false", "hifi.rtol=1e-5"])
    h = simulate_hifi("current_loop", ps)
    r = run_model(load_scenario("current_loop"), ps)
    for name, bound in (("i_d_a", 0.025), ("v_d_v", 0.15)):
        err = np.interp(h.time_s, r.time_s, r[name]) - np.asarray(h[name])
        assert math.sqrt(np.mean(err**2)) < bound, name
