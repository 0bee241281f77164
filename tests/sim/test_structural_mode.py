"""The structural mode (rod and screw compliance between the drive and the surface) of the real-time
and the high-fidelity model, each against its hand-derived formula, and against each other (issue
"Credible physics", 3.3).

Free vibration: the rotor held by the test rig (``rotor_condition = imposed``), turned at 20 rad/s for
1 ms at 10 ms (16 um at the rod) and held again, rings the surface on the compliance; the rod force
from 30 ms after the pulse on (the hifi nut mode at 287 Hz gone) is fitted with a decaying cosine.
Rod masses at the surface angle beta: surface m_s = J_s / l_a(beta)^2, nut m_n = (1 - share) J_e / lead_k^2.

* real-time (full): one spring-damper k_r, b_r (rod k_t, b_t in series with the screw's axial
  k_a, c_a; ``sim.coefficients.series``) between the blocked rotor and the surface:
  omega_d = omega_n sqrt(1 - zeta^2), omega_n^2 = k_r / m_s, zeta = b_r / (2 sqrt(k_r m_s));
* high-fidelity: blocked rotor -k_a, c_a- nut m_n -[k_c in series with (k_s || b_s)]- surface:
  the lower complex eigenvalue of that chain (undamped: omega^2 the smaller root of
  m_n m_s w^4 - (m_s (k_a + k_t) + m_n k_t) w^2 + k_a k_t = 0).

The two models differ by the nut inertia only (the real-time step lumps it with the rotor): the
hand formulas put the real-time mode 1.1 % above the hifi one at beta = 0 (blocked rotor), 0.7 %
with a free rotor; the tolerance on the measured pair is that bound plus the 0.3 % of the fits.
Before the fix (rod compliance alone in the real-time model) the gap was 10.8 %.
"""

import math

import numpy as np
import pytest
from scipy.optimize import curve_fit

from ironbird.params import load_params
from ironbird.scenarios.scenario import parse_scenario
from ironbird.sim.coefficients import drivetrain
from ironbird.sim.levels import LEVELS
from ironbird.sim.simulate import simulate

# frictionless screw and pivot: the hifi screw friction acts on the nut (Coulomb ~12 % of the ringing
# force), where it grips the nut and bypasses part of the screw compliance (97.6 Hz measured with
# it, 95.0 Hz without); the hand formulas are those of the linear chain
PS = load_params(
    overrides=[
        "screw.direct_efficiency=1.0",
        "screw.indirect_efficiency=1.0",
        "screw.no_load_driving_torque_nm=1e-6",
        "screw.no_drive_backdriving_torque_nm=1e-6",
        "surface.pivot_coulomb_nm=0",
        "surface.pivot_viscous_nm_s_per_rad=0",
    ]
)
T_STEP = 0.01


def ring():
    return parse_scenario(
        {
            "scenario": {"name": "ring", "duration_s": 0.2},
            "inputs": {
                "mode": {"kind": "constant", "value": "current"},
                "current_cmd_a": {"kind": "constant", "value": 0.0},
                "rotor_condition": {"kind": "constant", "value": "imposed"},
                "imposed_speed_rad_s": {
                    "kind": "step",
                    "time_s": T_STEP,
                    "end_time_s": T_STEP + 1e-3,
                    "final": 20.0,
                },
            },
        },
        "test",
    )


def lever_arm0():
    e, r, b0 = (
        PS[f"kinematics.{k}"] for k in ("hinge_to_airframe_m", "hinge_to_rod_end_m", "neutral_angle_rad")
    )
    return e * r * math.sin(b0) / math.sqrt(e * e + r * r - 2 * e * r * math.cos(b0))


def masses():
    lead_k = PS["screw.lead_m"] / (2 * math.pi)
    m_s = PS["surface.inertia_kg_m2"] / lever_arm0() ** 2
    je, share = PS["motor.ema_inertia_kg_m2"], PS["hifi.rotor_inertia_share"]
    return m_s, share * je / lead_k**2, (1 - share) * je / lead_k**2


def hand_rt(discrete=True):
    """Damped frequency [Hz] of the surface on k_r, b_r against the held rotor: continuous
    omega_n sqrt(1 - zeta^2), or (``discrete``) that of the step's own map, semi-implicit Euler
    with the spring and the damper at the start of the step,
        v1 = v + dt (-omega_n^2 x - 2 zeta omega_n v),  x1 = x + dt v1,
    whose eigenvalue lambda gives omega = |Im ln(lambda)| / dt (+0.19 % here)."""
    d = drivetrain(PS, LEVELS["full"])
    m_s, _, _ = masses()
    wn = math.sqrt(d.k_rod / m_s)
    zeta = d.b_rod / (2 * math.sqrt(d.k_rod * m_s))
    if not discrete:
        return wn * math.sqrt(1 - zeta**2) / (2 * math.pi)
    h = 1.0 / PS["controller.step_rate_hz"]
    c = 1 - 2 * zeta * wn * h
    lam = np.linalg.eigvals(np.array([[1 - (wn * h) ** 2, h * c], [-wn * wn * h, c]]))
    return float(abs(np.log(lam[0]).imag)) / h / (2 * math.pi)


def hand_hifi(blocked=True):
    """Lower damped eigenfrequency [Hz] of the hifi chain, from its own parameters."""
    m_s, m_r, m_n = masses()
    k_a, k_t, k_c = (
        PS["hifi.screw_stiffness_n_per_m"],
        PS["kinematics.stiffness_n_per_m"],
        PS["hifi.backlash_contact_stiffness_n_per_m"],
    )
    c_a = 2 * PS["hifi.screw_damping_ratio"] * math.sqrt(k_a * m_r * m_n / (m_r + m_n))
    k_s = 1 / (1 / k_t - 1 / k_c)
    b_s = PS["kinematics.damping_n_s_per_m"] * (k_s / k_t) ** 2
    # states x_r, x_n, x_s, v_r, v_n, v_s, d_s (the structure's deflection, massless pin node)
    a = np.zeros((7, 7))
    a[0, 3] = a[1, 4] = a[2, 5] = 1.0
    if not blocked:
        a[3, [0, 1, 3, 4]] = np.array([-k_a, k_a, -c_a, c_a]) / m_r
    a[4, [0, 1, 2, 6, 3, 4]] = np.array([k_a, -k_a - k_c, k_c, k_c, c_a, -c_a]) / m_n
    a[5, [1, 2, 6]] = np.array([k_c, -k_c, -k_c]) / m_s
    a[6, [1, 2, 6]] = np.array([k_c, -k_c, -(k_c + k_s)]) / b_s
    if blocked:
        a[0, 3] = 0.0
    ev = np.linalg.eigvals(a)
    return float(np.min(ev.imag[ev.imag > 1.0])) / (2 * math.pi)


def undamped_hifi_closed_form():
    m_s, _, m_n = masses()
    k_a, k_t = PS["hifi.screw_stiffness_n_per_m"], PS["kinematics.stiffness_n_per_m"]
    b = m_s * (k_a + k_t) + m_n * k_t
    w2 = (b - math.sqrt(b * b - 4 * m_n * m_s * k_a * k_t)) / (2 * m_n * m_s)
    return math.sqrt(w2) / (2 * math.pi)


def measured_frequency(res):
    t = res.time_s
    f = res["rod_force_n"]
    keep = t > T_STEP + 0.03  # the hifi nut mode (287 Hz, zeta 0.09) has decayed to < 1 %
    t, f = t[keep] - t[keep][0], f[keep] - np.mean(f[-200:])

    def model(t, a, s, w, p, c):
        return a * np.exp(-s * t) * np.cos(w * t + p) + c

    spec = np.abs(np.fft.rfft(f * np.hanning(len(f))))
    w0 = 2 * np.pi * np.fft.rfftfreq(len(f), t[1] - t[0])[np.argmax(spec)]
    popt, _ = curve_fit(model, t, f, p0=(np.max(np.abs(f)), 30.0, w0, 0.0, 0.0), maxfev=20000)
    resid = f - model(t, *popt)
    assert np.sqrt(np.mean(resid**2)) < 0.02 * np.max(np.abs(f))  # one mode explains the ringing
    return abs(popt[2]) / (2 * math.pi)


@pytest.fixture(scope="module")
def rung():
    from ironbird.hifi import simulate_hifi

    return simulate(ring(), PS, level="full"), simulate_hifi(ring(), PS)


def test_hifi_hand_formula_closed_form_and_eigenvalues_agree():
    assert hand_hifi() == pytest.approx(undamped_hifi_closed_form(), rel=0.005)  # damping: ~0.2 %


def test_real_time_mode_matches_its_hand_formula(rung):
    rt, _ = rung
    assert measured_frequency(rt) == pytest.approx(hand_rt(), rel=5e-4)
    assert hand_rt() / hand_rt(discrete=False) - 1.0 == pytest.approx(0.0019, abs=3e-4)


def test_hifi_mode_matches_its_hand_formula(rung):
    _, hifi = rung
    assert measured_frequency(hifi) == pytest.approx(hand_hifi(), rel=5e-4)


def test_the_two_models_ring_at_the_same_frequency(rung):
    rt, hifi = rung
    # the hand formulas differ by the nut inertia the real-time step lumps with the rotor (1.1 %)
    # and by its integrator (0.19 %): that is the tolerance, plus 0.05 % for the two fits
    bound = abs(hand_rt() / hand_hifi() - 1.0)
    assert bound < 0.014
    f_rt, f_hifi = measured_frequency(rt), measured_frequency(hifi)
    assert f_rt == pytest.approx(f_hifi, rel=bound + 5e-4)
    assert f_rt > f_hifi  # the lumped nut makes the real-time chain stiffer-looking, never softer


def test_the_paper_levels_keep_the_rod_compliance_alone():
    """Below full the structural mode is k_t's alone (the paper's model): 10 % above the hifi."""
    d = drivetrain(PS, LEVELS["lean"])
    m_s, _, _ = masses()
    f = math.sqrt(d.k_rod / m_s) / (2 * math.pi)
    assert f / hand_hifi() - 1.0 > 0.09
