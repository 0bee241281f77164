"""Component kernels against hand-derived expectations: transforms, inverter limits, PI, endstops,
loading actuator, sensors, compliance."""

import math

import numpy as np
import pytest

from ironbird.core.physics.controller import biquad, pi_step
from ironbird.core.physics.endstops import limit_acceleration, saturate_motion
from ironbird.core.physics.inverter import dc_power, limit_circle
from ironbird.core.physics.kinematics import compliance_force, lever_arm_exact, rod_length
from ironbird.core.physics.motor import cogging, dq_derivatives, inverse_park, park, torque
from ironbird.core.physics.sensors import prbs_next, quantize


def test_park_inverts_inverse_park_and_has_no_homopolar_part():
    for th in np.linspace(-7, 7, 29):
        c, s = math.cos(th), math.sin(th)
        a, b, cc = inverse_park(0.3, -1.7, c, s)
        assert a + b + cc == pytest.approx(0.0, abs=1e-14)
        d, q, z = park(a, b, cc, c, s)
        assert (d, q, z) == pytest.approx((0.3, -1.7, 0.0), abs=1e-13)


def test_amplitude_invariant_phase_currents():
    a, b, c = inverse_park(0.0, 2.0, 1.0, 0.0)  # q current at angle 0: i_a = -... sin
    assert max(abs(a), abs(b), abs(c)) <= 2.0 + 1e-12
    amps = [
        max(abs(v) for v in inverse_park(0.0, 2.0, math.cos(t), math.sin(t)))
        for t in np.linspace(0, 2 * math.pi, 3601)
    ]
    assert max(amps) == pytest.approx(2.0, rel=1e-6)


def test_torque_and_back_emf_follow_the_dq_equations():
    p, psi, ld, lq = 3, 0.154, 2e-3, 3e-3
    assert torque(0.0, 10.0, ld, ld, psi, 0.0, 0.0, 0.0, p) == pytest.approx(1.5 * p * psi * 10.0)
    assert torque(-2.0, 10.0, ld, lq, psi, 0.0, 0.0, 0.0, p) == pytest.approx(
        1.5 * p * (psi * 10 + (ld - lq) * -20)
    )
    # at zero current and v = 0 the q current is driven by the back-EMF p*omega*psi
    did, diq = dq_derivatives(0.0, 0.0, 0.0, 0.0, 100.0, 1.0, ld, lq, psi, 0.0, 0.0, 0.0, p, 1 / ld, 1 / lq)
    assert did == 0.0 and diq == pytest.approx(-p * 100.0 * psi / lq)


def test_torque_is_the_back_emf_power_over_speed_with_a_perturbed_magnet_flux():
    # with an angle-dependent magnet flux (eccentricity) the torque must equal the power the
    # back-EMF terms of the voltage equations take from the windings, divided by the speed
    p, ld, lq, w = 3, 2e-3, 3e-3, 50.0
    psi_d, psi_q, dpsi_d, dpsi_q = 0.16, 0.01, -0.004, 0.02
    i_d, i_q = 1.5, 7.0
    did0, diq0 = dq_derivatives(
        0.0, 0.0, i_d, i_q, 0.0, 1.0, ld, lq, psi_d, psi_q, dpsi_d, dpsi_q, p, 1 / ld, 1 / lq
    )
    did, diq = dq_derivatives(
        0.0, 0.0, i_d, i_q, w, 1.0, ld, lq, psi_d, psi_q, dpsi_d, dpsi_q, p, 1 / ld, 1 / lq
    )
    emf_d, emf_q = -(did - did0) * ld, -(diq - diq0) * lq  # speed-dependent voltage terms
    p_emf = 1.5 * (emf_d * i_d + emf_q * i_q)
    t = torque(i_d, i_q, ld, lq, psi_d, psi_q, dpsi_d, dpsi_q, p)
    assert t * w == pytest.approx(p_emf, rel=1e-12)


def test_cogging_torque_is_minus_gradient_of_its_potential():
    t_c, n = 0.02, 36
    th, h = 0.123, 1e-6
    t, _ = cogging(th, t_c, n)
    _, u1 = cogging(th + h, t_c, n)
    _, u0 = cogging(th - h, t_c, n)
    assert t == pytest.approx(-(u1 - u0) / (2 * h), rel=1e-6)


def test_circle_limit_scales_along_the_vector():
    vd, vq, sat = limit_circle(30.0, 40.0, 25.0)
    assert sat and math.hypot(vd, vq) == pytest.approx(25.0) and vd / vq == pytest.approx(0.75)
    assert limit_circle(3.0, 4.0, 25.0) == (3.0, 4.0, False)


def test_circle_limit_stays_inside_the_modulator_hexagon_and_reaches_the_same_magnitude_at_every_angle():
    # the abc levels limit the dq vector to the circle m V_dc / sqrt(3) before the inverse Park
    # transform: its phase voltages with min-max injection span sqrt(3) |v| = m V_dc at every
    # angle (the modulator's hexagon, span <= V_dc, is never the binding limit for m <= 1)
    vdc, m = 270.0, 0.95
    v_max = m * vdc / math.sqrt(3)
    for th in np.linspace(0.0, 2 * math.pi, 73):
        vd, vq, sat = limit_circle(400.0 * math.cos(th), 400.0 * math.sin(th), v_max)
        assert sat and math.hypot(vd, vq) == pytest.approx(v_max, rel=1e-12)
        a, b, c = inverse_park(vd, vq, math.cos(0.3 * th), math.sin(0.3 * th))
        span = max(a, b, c) - min(a, b, c)
        assert m * vdc * math.sqrt(3) / 2 - 1e-9 <= span <= m * vdc + 1e-9


def test_dc_power_is_terminal_power_plus_iron_losses():
    p, fe = dc_power(10.0, 100.0, -1.0, 5.0, 270.0, 0.01)
    assert fe == pytest.approx(270 * 0.01 * math.hypot(1.0, 5.0))
    assert p == pytest.approx(1.5 * (-10.0 + 500.0) + fe)


def test_pi_anti_windup_freezes_the_integrator_in_saturation():
    u, integ, sat = pi_step(10.0, 0.9, 1.0, 100.0, 1e-3, 1.0)
    assert sat and u == 1.0 and integ == 0.9  # frozen, error pushes further
    u, integ, sat = pi_step(-0.5, 0.9, 1.0, 100.0, 1e-3, 1.0)
    assert not sat and integ == pytest.approx(0.9 - 0.05)
    u, integ, sat = pi_step(0.1, 0.0, 2.0, 10.0, 0.01, 5.0)
    assert u == pytest.approx(0.2) and integ == pytest.approx(0.01)


def test_biquad_matches_scipy_lfilter():
    from scipy import signal

    b, a = signal.butter(2, 300.0, fs=12000.0)
    x = np.random.default_rng(3).normal(size=500)
    ref = signal.lfilter(b, a, x)
    z1 = z2 = 0.0
    out = []
    for v in x:
        yv, z1, z2 = biquad(v, z1, z2, b[0], b[1], b[2], a[1], a[2])
        out.append(yv)
    assert np.allclose(out, ref, atol=1e-12)


@pytest.mark.parametrize(
    "pos,acc,expected",
    [
        (1.0, 5.0, (0.0, 1)),
        (1.0, -5.0, (-5.0, 1)),  # Table 4, positive endstop
        (-1.0, 5.0, (5.0, -1)),
        (-1.0, -5.0, (0.0, -1)),  # negative endstop
        (0.0, 5.0, (5.0, 0)),
        (0.0, -5.0, (-5.0, 0)),  # free
    ],
)
def test_endstop_acceleration_logic_table_4(pos, acc, expected):
    assert limit_acceleration(pos, acc, -1.0, 1.0) == expected


def test_endstop_saturating_integrator_resets_speed_into_the_stop_only():
    assert saturate_motion(1.2, 3.0, -1.0, 1.0) == (1.0, 0.0)
    assert saturate_motion(1.2, -3.0, -1.0, 1.0) == (1.0, -3.0)
    assert saturate_motion(-1.2, -3.0, -1.0, 1.0) == (-1.0, 0.0)
    assert saturate_motion(0.5, 3.0, -1.0, 1.0) == (0.5, 3.0)


def test_compliance_dead_band_and_contact():
    k, b = 1e6, 100.0
    assert compliance_force(0.0004, 1.0, 0.0005, k, b) == (0.0, 0.0, 0.0)
    f, e, fd = compliance_force(0.0015, 0.01, 0.0005, k, b)
    assert e == pytest.approx(0.001) and f == pytest.approx(k * 0.001 + b * 0.01) and fd == pytest.approx(1.0)
    f, e, _ = compliance_force(-0.0015, 0.0, 0.0005, k, b)
    assert e == pytest.approx(-0.001) and f == pytest.approx(-1000.0)


def test_exact_lever_arm_is_the_derivative_of_rod_length():
    es, rs, b0 = 0.30, 0.06, 1.08
    for beta in np.linspace(-0.35, 0.35, 15):
        h = 1e-6
        dl = (rod_length(beta + h, es, rs, b0) - rod_length(beta - h, es, rs, b0)) / (2 * h)
        assert lever_arm_exact(beta, es, rs, b0) == pytest.approx(dl, rel=1e-7)
    # perpendicular case: angle at B is 90 degrees when cos(ACB) = rs/es -> l_a = rs
    beta_perp = math.acos(rs / es) - b0
    assert lever_arm_exact(beta_perp, es, rs, b0) == pytest.approx(rs, rel=1e-9)


def test_quantize_and_prbs():
    assert quantize(0.26, 0.1) == pytest.approx(0.3)
    assert quantize(-0.24, 0.1) == pytest.approx(-0.2)
    reg, bits = 12345, []
    for _ in range(2000):
        reg, b = prbs_next(reg)
        bits.append(b)
    assert set(bits) == {-1.0, 1.0}
    assert abs(np.mean(bits)) < 0.1  # balanced sequence
    assert 0 < reg < 2**31
