"""EMSE's zero-sequence magnet flux: the EMF an eccentric rotor drives through a connected node.

An eccentric rotor scales the phase flux linkages unequally (s_a != s_b = s_c), so
psi_0 = (psi_a + psi_b + psi_c)/3 = (psi/3)(s_a - s_b) cos(theta_e) [Wb] is not zero.  The dq map
(Park) drops it; with the EMTTS common node connected its EMF e_0 = p w d psi_0/d theta_e [V]
drives the zero-sequence circuit L_0 di_0/dt = v_0 - R_tot i_0 - e_0.  Checked against the
closed-form coil-span mean of 1/g (the hifi model's form, not the map's quadrature) and against
the circuit's steady state at an imposed speed.
"""

import math

import numpy as np
import pytest

from ironbird.core import layout as L
from ironbird.faults.eccentricity_map import (
    E_MAX,
    N_SEVERITY,
    eccentricity_zero_sequence_for,
    zero_sequence_flux,
)
from ironbird.params import load_params
from ironbird.scenarios.scenario import parse_scenario
from ironbird.sim.model import Model

PS = load_params()
PSI = PS["motor.flux_linkage_wb"]
GAIN = PS["faults.eccentricity_harmonic_gain"]


def span_mean_closed_form(e, centre, span=2.0 * math.pi / 3.0):
    """<1/(1 - e cos a)> over [centre - span/2, centre + span/2]: the antiderivative
    2/sqrt(1 - e^2) atan(sqrt((1 + e)/(1 - e)) tan(a/2)), taken on branches that avoid a = pi."""

    def prim(a):  # continuous on (-pi, pi)
        return 2.0 / math.sqrt(1 - e * e) * math.atan(math.sqrt((1 + e) / (1 - e)) * math.tan(a / 2))

    lo, hi = centre - span / 2, centre + span / 2
    if hi <= math.pi:
        return (prim(hi) - prim(lo)) / span
    # the span crosses pi: split it there, the upper part shifted by -2 pi
    full = 2.0 * math.pi / math.sqrt(1 - e * e)
    return (full / 2 - prim(lo) + prim(hi - 2 * math.pi) + full / 2) / span


def test_zero_sequence_flux_matches_the_closed_form_span_means():
    rows = eccentricity_zero_sequence_for(PS)
    assert rows.shape == (N_SEVERITY, 2)
    assert rows[0, 0] == 0.0 and rows[0, 1] == 0.0  # healthy: no zero sequence
    for e, (zc, zs) in zip(np.linspace(0.0, E_MAX, N_SEVERITY), rows):
        s_a = (1 - GAIN) + GAIN * span_mean_closed_form(e, 0.0)
        s_b = (1 - GAIN) + GAIN * span_mean_closed_form(e, 2 * math.pi / 3)
        s_c = (1 - GAIN) + GAIN * span_mean_closed_form(e, 4 * math.pi / 3)
        assert s_b == pytest.approx(s_c, rel=1e-12)  # symmetric about the narrowest gap
        expect = PSI / 3.0 * (s_a - s_b)
        assert zc == pytest.approx(expect, rel=2e-3, abs=1e-9)  # 512-point quadrature
        assert abs(zs) < 1e-9 * PSI  # sum_k (s_k - 1) sin(phi_k) = (sqrt3/2)(s_b - s_c)
    # first order in e: <cos a>_span = sin(pi/3)/(pi/3); s_a - s_b = 1.5 k e <cos>
    e = 1e-4
    first = PSI / 3.0 * 1.5 * GAIN * e * math.sin(math.pi / 3) / (math.pi / 3)
    assert zero_sequence_flux(e, GAIN, PSI)[0] == pytest.approx(first, rel=1e-3)


def test_zero_sequence_current_reaches_the_circuits_steady_state_at_an_imposed_speed():
    """Ideal inverter (no dead time, no device drop: v_0 = 0), common node connected, eccentricity
    0.3, rotor imposed at w: |i_0| -> p w |z| / sqrt(R_tot^2 + (p w L_q)^2) (|z| the zero-sequence
    flux amplitude), lagging the EMF by atan(p w L_q / R_tot)."""
    ps = PS.with_overrides(["inverter.dead_time_s=0", "inverter.device_drop_v=0"])
    m = Model(ps, "full")
    w = 150.0
    sc = parse_scenario(
        {
            "scenario": {"name": "ecc_zero_sequence", "duration_s": 0.04},
            "inputs": {
                "mode": {"kind": "constant", "value": "current"},
                "rotor_condition": {"kind": "constant", "value": "imposed"},
                "imposed_speed_rad_s": {"kind": "constant", "value": w},
                "eccentricity": 0.3,
                "tts_onset": 1.0,
            },
        },
        "test",
    )
    rate = m.step_rate_hz
    u = sc.inputs(rate)
    n = len(u)
    iz = np.empty(n)
    th = np.empty(n)
    for k in range(n):
        th[k] = m.x[L.S_THETA_M]
        m.run(u[k : k + 1])
        iz[k] = m.x[L.S_I0Z]
    zc, _ = eccentricity_zero_sequence_for(PS)[3]  # e = 0.3 is grid row 3
    p = PS["motor.pole_pairs"]
    r = PS["motor.resistance_ohm"] + PS["inverter.conduction_resistance_ohm"]
    xl = p * w * PS["motor.q_inductance_h"]
    amp = p * w * abs(zc) / math.hypot(r, xl)
    last = slice(n // 2, n)  # after ~10 L/R
    th_e = p * th[last] + p * w / rate  # the state after the step: its angle at the step's end
    # i_0 = Re{I e^(j theta_e)},  I = -j p w z_c / (R + j X)  (e_0 = -p w z_c sin theta_e)
    phasor = -1j * p * w * zc / (r + 1j * xl)
    expect = np.real(phasor * np.exp(1j * th_e))
    assert float(np.max(np.abs(iz[last]))) == pytest.approx(amp, rel=0.02)
    assert float(np.sqrt(np.mean((iz[last] - expect) ** 2))) < 0.03 * amp
