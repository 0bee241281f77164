"""The friction stage: the calibration's own friction_4q scenario, the aliasing of the pivot Coulomb
torque with the screw's constant torques, and the goals on hifi records.

* Coverage (hand-derived): each 30 ms hinge-moment block of a speed plateau puts the screw in the
  Table 3 branch that the downstream torque t_ds = (M + T_pivot) lead / (2 pi l_a) gives: with
  s = sign(omega) and tau = s t_ds, opposing for tau > 0, aiding for tau < -T_NDB, the transition
  between.  Four quadrants (both directions of rotation, driving and driven), three speed levels.
* Aliasing: the pivot Coulomb torque T_c acts at the screw as T_c lead / (2 pi l_a), a constant
  torque opposing the motion like T_NLD (driving quadrant, through 1/eta_d) and T_NDB (driven
  quadrant): the data see T_NLD + T_c lead / (2 pi l_a eta_d) and T_NDB + T_c lead / (2 pi l_a).
  The identifiability table must say so and name those weights.
* Goals on hifi records (PRBS noise, dead time on), from the mechanical parameters 30 % off:
  measured on friction_4q + speed_loop: J_e -0.05 %, eta_d -0.09 %, eta_i +0.11 %, T_NLD
  -8.3 %, T_NDB -6.5 %, pivot viscous +12.6 % (a miss, the strict xfail below), T_c kept (aliased),
  the combinations -2.5 % and -3.2 %.
"""

import math

import numpy as np
import pytest

from ironbird.analysis.calibration import STAGES, fit_stage, format_calibration, scenario_file
from ironbird.analysis.calibration.fit import Problem, identifiability, sensitivity
from ironbird.core.physics.friction import MODE_AIDING, MODE_OPPOSING, MODE_TRANSITION
from ironbird.params import load_params
from ironbird.scenarios import load_scenario
from ironbird.sim.simulate import simulate

TRUE = load_params(None, ["sensors.noise_enabled=true", "sensors.noise_seed=1234567891", "hifi.rtol=1e-5"])
TC = "surface.pivot_coulomb_nm"
NLD = "screw.no_load_driving_torque_nm"
NDB = "screw.no_drive_backdriving_torque_nm"
#: (plateau start [s], commanded speed [rad/s]); three hinge-moment blocks of 30 ms each
PLATEAUS = ((0.045, 40.0), (0.175, 120.0), (0.355, -80.0), (0.470, -120.0))
MOMENTS = (6.0, 120.0, -40.0)


@pytest.fixture(scope="module")
def rt_record():
    return simulate(load_scenario(scenario_file("friction_4q")), TRUE)


def expected_mode(ps, w_m, moment, lever):
    """Table 3 branch of a steady plateau, by hand: the pivot torque b_p w_s + T_c sign(w_s)
    joins the hinge moment at the rod, t_ds = (M + T_pivot) lead / (2 pi l_a)."""
    k = ps["screw.lead_m"] / (2 * math.pi * lever)
    s = math.copysign(1.0, w_m)
    w_s = w_m * k
    t_piv = ps["surface.pivot_viscous_nm_s_per_rad"] * w_s + ps[TC] * s
    tau = s * (moment + t_piv) * k
    if tau > 0:
        return MODE_OPPOSING
    return MODE_AIDING if tau < -ps[NDB] else MODE_TRANSITION


def test_friction_4q_covers_four_quadrants_at_three_speeds(rt_record):
    r = rt_record
    t = np.asarray(r.time_s)
    seen = set()
    for t0, w_cmd in PLATEAUS:
        for b, moment in enumerate(MOMENTS):
            sel = (t >= t0 + 0.03 * b + 0.015) & (t < t0 + 0.03 * (b + 1))  # the second half of a block
            w = np.asarray(r["rotor_speed_rad_s"])[sel]
            assert np.mean(w) == pytest.approx(w_cmd, rel=0.1)
            # the loading actuator (30 Hz, damping ratio 0.7) overshoots a step by exp(-pi z/sqrt(1-z^2)),
            # 4.6 % of the 160 N*m step from +120 to -40 N*m, in the second half of a block
            m_app = np.asarray(r["hinge_moment_applied_nm"])[sel].mean()
            assert m_app == pytest.approx(moment, abs=0.05 * 160)
            lever = float(np.mean(r["lever_arm_m"][sel]))
            mode = expected_mode(TRUE, w_cmd, moment, lever)
            modes = np.asarray(r["friction_mode"])[sel].astype(int)
            assert np.mean(modes == mode) >= 0.75, (t0, moment, np.bincount(modes, minlength=4), mode)
            seen.add((int(math.copysign(1, w_cmd)), mode, abs(w_cmd)))
    quadrants = {(s, m) for s, m, _ in seen}
    # both directions, each driving (opposing load) and driven (aiding load beyond T_NDB)
    assert {(1, MODE_OPPOSING), (1, MODE_AIDING), (-1, MODE_OPPOSING), (-1, MODE_AIDING)} <= quadrants
    assert (-1, MODE_TRANSITION) in quadrants  # +6 N*m retracting at 80 rad/s: between T_NLD and T_NDB
    # three speed levels in the driving quadrant, so a viscous term separates from the constant ones
    assert {v for s, m, v in seen if m == MODE_OPPOSING} == {40.0, 80.0, 120.0}
    # the rod stays in its stroke and the current off its limit (no saturated step)
    assert -0.018 < np.min(r["rod_position_m"]) and np.max(r["rod_position_m"]) < 0.0202
    assert np.max(np.abs(r["i_q_a"])) < TRUE["controller.current_limit_a"]
    assert "friction_4q" in STAGES["mechanical"].scenarios


def test_pivot_coulomb_is_aliased_with_the_constant_screw_torques(rt_record):
    names = list(STAGES["mechanical"].parameters(TRUE))
    prob = Problem([("friction_4q", rt_record)], TRUE, names, STAGES["mechanical"].signals)
    ident = identifiability(prob, sensitivity(prob, prob.x0()))
    rows = {r["name"]: r for r in ident["parameters"]}
    assert rows[TC]["verdict"] == "not"
    assert rows[TC]["signature"] < 0.1  # a 30 % change, compensated, leaves < 0.1 x noise
    combo = ident["combinations"][TC]
    assert {NLD, NDB} <= set(combo)
    # the weights are the reflection through the lever arm, and 1/eta_d on the driving side
    lever = np.asarray(rt_record["lever_arm_m"])
    k_lo = TRUE["screw.lead_m"] / (2 * math.pi * lever.max())
    k_hi = TRUE["screw.lead_m"] / (2 * math.pi * lever.min())
    assert 0.95 * k_lo < combo[NDB] < k_hi, combo
    assert combo[NLD] / combo[NDB] == pytest.approx(1.0 / TRUE["screw.direct_efficiency"], rel=0.03)
    for n in names:
        if n != TC:
            assert rows[n]["verdict"] == "identifiable", rows[n]
            assert rows[n]["signature"] > 0.1


@pytest.fixture(scope="module")
def hifi_fit():
    from ironbird.hifi import simulate_hifi

    records = [
        ("friction_4q", simulate_hifi(load_scenario(scenario_file("friction_4q")), TRUE)),
        ("speed_loop", simulate_hifi("speed_loop", TRUE)),
    ]
    names = list(STAGES["mechanical"].parameters(TRUE))
    # the worked example's start: the signs alternate over the electrical and mechanical names
    every = list(STAGES["electrical"].parameters(TRUE)) + names
    start = TRUE.with_overrides(
        [
            f"{n}={min(TRUE[n] * (1.3 if k % 2 == 0 else 0.7), TRUE.spec(n).max)!r}"
            for k, n in enumerate(every)
            if n in names
        ]
    )
    rep, got = fit_stage("mechanical", records, start, n_boot=0, n_noise=0)
    print(format_calibration({"stages": [rep]}))
    return start, rep, got


def err(got, n):
    return got[n] / TRUE[n] - 1.0


@pytest.mark.slow
def test_friction_goals_on_hifi_records_from_30_percent_off(hifi_fit):
    start, rep, got = hifi_fit
    rows = {p["name"]: p for p in rep["parameters"]}
    assert abs(err(got, "motor.ema_inertia_kg_m2")) <= 0.05
    for n in ("screw.direct_efficiency", "screw.indirect_efficiency", NLD, NDB):
        assert rows[n]["verdict"] == "identifiable"
        assert abs(err(got, n)) <= 0.10, (n, err(got, n))
    # the pivot Coulomb torque is aliased: kept at its start, not made up
    assert rows[TC]["verdict"] == "not" and not rows[TC]["fitted"]
    assert got[TC] == start[TC]
    # its combinations with the screw's constant torques are recovered although T_c is 30 % off
    combo = rep["identifiability"]["combinations"][TC]
    for a in (NLD, NDB):
        truth = TRUE[a] + combo[a] * TRUE[TC]
        assert (got[a] + combo[a] * got[TC]) / truth - 1.0 == pytest.approx(0.0, abs=0.10)
    text = format_calibration({"stages": [rep]})
    assert f"{NLD} + " in text and "are identifiable" in text


@pytest.mark.slow
@pytest.mark.xfail(
    strict=True,
    raises=AssertionError,
    reason="pivot viscous +12.6 % on hifi friction_4q + speed_loop (model error; docs/calibration.md)",
)
def test_pivot_viscous_within_10_percent_on_hifi_records(hifi_fit):
    _, _rep, got = hifi_fit
    assert abs(err(got, "surface.pivot_viscous_nm_s_per_rad")) <= 0.10
