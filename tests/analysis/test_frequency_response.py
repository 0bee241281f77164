"""Frequency response and dynamic stiffness (``analysis.frequency_response``, ``analysis.linearise``):
hand-derived limits, the three-way agreement at small amplitude, amplitude dependence with
backlash, saturation onset, bad input."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from ironbird.analysis import frequency_response as fr
from ironbird.analysis.linearise import dead_time_resistance, lever_arm, linearise, quasi_linear_command
from ironbird.cli import main
from ironbird.errors import InputError
from ironbird.params import load_params

SHORT = fr.Dwell(settle_s=0.2, settle_periods=1, measure_s=0.0, measure_periods=3)


@pytest.fixture(scope="module")
def params():
    return load_params()


def _db(h):
    return 20.0 * math.log10(abs(h))


def _deg(h):
    return math.degrees(np.angle(h))


# ---- the signal processing -----------------------------------------------------------------------------
def test_phasor_fit_and_coherence_of_a_known_sine():
    f = 3.0
    t = np.arange(0, 2.0, 1 / 12000)
    y = 0.5 + 0.1 * t + 2.0 * np.cos(2 * np.pi * f * t - 0.7)  # offset, drift, phasor 2 e^(-0.7j)
    ph, share = fr.phasor_fit(t, y, f)
    assert abs(ph - 2.0 * np.exp(-0.7j)) < 1e-9
    assert share == pytest.approx(1.0, abs=1e-9)
    u = np.sin(2 * np.pi * f * t)
    assert fr.coherence(t, u, y, f, 6) == pytest.approx(1.0, abs=1e-12)
    # a response that changes from period to period is less coherent; a harmonic lowers the share
    y2 = y * np.where(t < 1.0, 1.0, -1.0)
    assert fr.coherence(t, u, y2, f, 6) < 0.5
    _, share3 = fr.phasor_fit(t, y + 2.0 * np.cos(2 * np.pi * 3 * f * t), f)
    assert share3 == pytest.approx(0.5, abs=1e-4)  # the drift term leaks a little of the harmonic


# ---- hand-derived limits -------------------------------------------------------------------------------
def test_first_order_position_loop_is_3db_and_45deg_at_its_corner():
    """Continuous loops (V1) with a slow position gain k_x = 3 /s against the ~40 Hz speed loop:
    x_r / x_cmd = 1 / (1 + s / k_x), so at f = k_x / 2 pi: -3.01 dB, -45 deg (the speed loop adds
    about w / w_speed = 3 / 250 rad = 0.7 deg)."""
    p = load_params(None, ["controller.position_gain_per_s=3"])
    s = fr.Setup(p, level="reference", dwell=fr.Dwell(0.5, 1, 0.0, 2))
    fc = 3.0 / (2.0 * math.pi)
    la = fr.lever_arm_at(s)
    pt = fr.measure(s, "command", "closed", fc, 2e-3)
    h = fr.command_ratio(pt, la)
    assert _db(h) == pytest.approx(20 * math.log10(1 / math.sqrt(2)), abs=0.05)
    assert _deg(h) == pytest.approx(-45.0, abs=1.0)
    # and the linear model of the same level agrees with the real-time model
    hl = linearise(p, "reference").response("closed", "x_cmd", "x_r", [fc])[0]
    assert abs(_db(hl) - _db(h)) < 0.05 and abs(_deg(hl) - _deg(h)) < 0.5


def test_stiffness_with_the_brake_engaged_is_the_spring_mass_of_the_linkage(params):
    """Brake engaged: the rotor is held, the surface J_s sits on the rod and screw compliance in
    series, seen through the lever arm: K = k_r l_a^2 - J_s w^2 (damping aside), with
    k_r = 1 / (1/k_t + 1/k_a) at the full level."""
    g = params.__getitem__
    k_r = 1.0 / (1.0 / g("kinematics.stiffness_n_per_m") + 1.0 / g("hifi.screw_stiffness_n_per_m"))
    la = lever_arm(params, 0.0)
    s = fr.Setup(params, dwell=SHORT)
    for f in (2.0, 20.0):
        pt = fr.measure(s, "stiffness", "brake", f, 100.0)
        k = fr.stiffness_of(pt, la)["surface_nm_per_rad"]
        expect = k_r * la * la - g("surface.inertia_kg_m2") * (2 * math.pi * f) ** 2
        assert abs(k) == pytest.approx(expect, rel=0.005)
        assert abs(_deg(k)) < 3.0  # the damping's share
        assert pt.coherence["surface_angle_rad"] > 0.999


def test_saturation_amplitude_matches_the_current_limit_extrapolated_from_below(params):
    """At 5 Hz the drive's current limit (20 A) comes before the rate limit: the bisection's
    amplitude is where the peak q current of a run below it, scaled linearly, reaches 20 A."""
    s = fr.Setup(params, dwell=SHORT, keep_record=True)
    pt = fr.measure(s, "command", "closed", 5.0, 2e-3)
    win = pt.record["t_s"] >= pt.t_measure_s[0]
    peak = float(np.max(np.abs(pt.record["i_q_a"][win])))
    assert not pt.saturated
    expect = params["controller.current_limit_a"] / (peak / 2e-3)
    sat = fr.saturation_amplitude(fr.Setup(params, dwell=SHORT), 5.0, 0.015, iterations=6)
    assert sat["limit"] == "current"
    assert sat["below_m"] < sat["amplitude_m"]
    assert sat["amplitude_m"] == pytest.approx(expect, rel=0.05)
    # the rate demand at the onset is well below the rate limit
    on = fr.measure(s, "command", "closed", 5.0, sat["amplitude_m"])
    assert on.current_saturated_samples > 0 and on.rate_demand_ratio < 1.0


# ---- three-way agreement ---------------------------------------------------------------------------------
def test_dead_time_resistance_is_its_slope_at_zero_and_its_describing_function_above():
    v, band = 1.08, 0.75
    assert dead_time_resistance(v, band) == pytest.approx(v / band)
    assert dead_time_resistance(v, band, 1e-4) == pytest.approx(v / band, rel=1e-6)
    # a square wave v sign(i) on a sine of amplitude I >> band: fundamental 4 v / pi
    assert dead_time_resistance(v, band, 200.0) == pytest.approx(4 * v / (math.pi * 200.0), rel=1e-3)


def test_real_time_model_agrees_with_the_linear_model_at_small_amplitude(params):
    """0.1 mm command: within 1 dB and 5 deg up to 20 Hz (the stated tolerance), against the
    linear model with the dead time's describing function at the run's current amplitude (the
    q current reaches 6 A at 20 Hz, far past the 0.75 A band where the slope holds)."""
    s = fr.Setup(params, dwell=SHORT)
    la = fr.lever_arm_at(s)
    freqs = [0.5, 2.0, 5.0, 10.0, 20.0]
    pts = fr.sweep(s, "command", "closed", freqs, [1e-4])
    lm = linearise(params)
    hl = quasi_linear_command(params, "full", 0.0, 1e-4, freqs)
    for pt, h in zip(pts, hl):
        hr = fr.command_ratio(pt, la)
        assert abs(_db(hr) - _db(h)) <= fr.TOL_MAG_DB, pt.frequency_hz
        assert abs(_deg(hr / h)) <= fr.TOL_PHASE_DEG, pt.frequency_hz
        assert pt.coherence["rod_position_m"] > 0.999
    # the surface over the rod: the lever arm and the structural mode (rod and screw compliance
    # under the surface inertia, ~100 Hz), +0.38 dB at 20 Hz, as the linear model has it
    for pt in pts:
        ratio = fr.command_ratio(pt, la, "surface_angle_rad") / fr.command_ratio(pt, la)
        f = [pt.frequency_hz]
        lin = lm.response("closed", "x_cmd", "beta", f)[0] * la / lm.response("closed", "x_cmd", "x_r", f)[0]
        assert abs(_db(ratio) - _db(lin)) < 0.02 and abs(_deg(ratio / lin)) < 0.3
    m = lm.margins()
    assert m["closed_loop_max_real_pole_per_s"] < 0
    assert 6.0 < m["gain_margin_db"] < 30.0 and 45.0 < m["phase_margin_deg"] < 90.0


@pytest.mark.parametrize("level", ["reference", "V8", "V9", "lean", "full", "V20"])
def test_every_level_agrees_with_its_own_linear_model(params, level):
    """1 mm at 2 and 10 Hz: continuous loops (V1-V8, no delays) and sampled ones (V9+, the
    half-sample delays and filters), each against the linear model of its level (measured:
    within 0.02 dB, 0.2 deg continuous; 0.15 dB, 2.8 deg sampled)."""
    s = fr.Setup(params, level, dwell=SHORT)
    la = fr.lever_arm_at(s)
    for f in (2.0, 10.0):
        h = fr.command_ratio(fr.measure(s, "command", "closed", f, 1e-3), la)
        hl = quasi_linear_command(params, level, 0.0, 1e-3, [f])[0]
        assert abs(_db(h) - _db(hl)) <= fr.TOL_MAG_DB
        assert abs(_deg(h / hl)) <= fr.TOL_PHASE_DEG
    assert linearise(params, level).margins()["closed_loop_max_real_pole_per_s"] < 0


@pytest.mark.slow
def test_hifi_agrees_with_real_time_and_linear_models_at_small_amplitude(params):
    """One 10 Hz dwell of the high-fidelity model (0.3 s simulated), 0.1 mm."""
    s = fr.Setup(params, dwell=fr.Dwell(0.1, 1, 0.0, 2))
    la = fr.lever_arm_at(s)
    hh = fr.command_ratio(fr.measure(s, "command", "closed", 10.0, 1e-4, "hifi"), la)
    hr = fr.command_ratio(fr.measure(s, "command", "closed", 10.0, 1e-4, "rt"), la)
    hl = quasi_linear_command(params, "full", 0.0, 1e-4, [10.0])[0]
    for other in (hr, hl):
        assert abs(_db(hh) - _db(other)) <= fr.TOL_MAG_DB
        assert abs(_deg(hh / other)) <= fr.TOL_PHASE_DEG


# ---- amplitude dependence --------------------------------------------------------------------------------
def test_backlash_lowers_the_dynamic_stiffness_most_at_small_amplitude():
    """A 0.2 mm rod-end gap: the small moment swings the surface through the gap against its
    inertia alone; the large one spends less of the cycle in it.  Healthy, the stiffness changes
    little with the moment."""
    healthy = fr.Setup(load_params(), dwell=SHORT)
    worn = fr.Setup(load_params(None, ["kinematics.rod_end_backlash_m=2e-4"]), level="V21", dwell=SHORT)
    la = fr.lever_arm_at(healthy)

    def k(setup, m):
        return abs(
            fr.stiffness_of(fr.measure(setup, "stiffness", "closed", 2.0, m), la)["surface_nm_per_rad"]
        )

    k_h20, k_h400 = k(healthy, 20.0), k(healthy, 400.0)
    k_w20, k_w400 = k(worn, 20.0), k(worn, 400.0)
    assert abs(k_h20 / k_h400 - 1.0) < 0.2
    assert k_w20 < 0.2 * k_h20 and k_w400 < 0.6 * k_h400
    assert k_w20 < 0.25 * k_w400


# ---- bad input ---------------------------------------------------------------------------------------------
def test_bad_frequencies_amplitudes_and_units_are_refused(params):
    with pytest.raises(InputError, match=r"frequency out of range.*Nyquist.*150.*Hz.*\[0.001, 100\)"):
        fr.check_frequencies([1.0, 150.0], "command", params)
    with pytest.raises(InputError, match="Nyquist"):  # a 100 Hz sine sampled at 200 Hz: zero at every sample
        fr.check_frequencies([100.0], "command", params)
    assert fr.command_grid([10.0, 50.0, 100.0], params).tolist() == [10.0, 50.0, 90.0]
    with pytest.raises(InputError, match="frequency out of range"):
        fr.check_frequencies([-1.0], "stiffness", params)
    with pytest.raises(InputError, match=r"not a unit of length.*allowed: m, mm, um"):
        fr.parse_quantity("5deg", "--amplitudes", "m")
    with pytest.raises(InputError, match="not a unit of moment"):
        fr.parse_quantity("3mm", "--moments", "N*m")
    assert fr.parse_quantity("250um", "--amplitudes", "m") == pytest.approx(2.5e-4)
    assert fr.parse_quantity("1.5kN*m", "--moments", "N*m") == pytest.approx(1500.0)
    with pytest.raises(InputError, match=r"rod endstop.*0.03 m.*allowed: \(0, 0.018\)"):
        fr.check_amplitudes([0.03], "command", params, 0.0)
    with pytest.raises(InputError, match="must be positive"):
        fr.check_amplitudes([0.0], "stiffness", params, 0.0)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--range", "10:1"], "--range: 10:1: expected 0 < LO < HI"),
        (["--frequencies", "0.5,abc"], "--frequencies: abc: not a number"),
        (["--test", "command", "--frequencies", "200"], "frequency out of range"),
        (["--amplitudes", "2furlong"], "unit 'furlong' is not a unit of length"),
        (
            ["--conditions", "brakes"],
            "unknown condition; got 'brakes'; allowed: closed, brake, unpowered; did you mean 'brake'",
        ),
        (["--fault", "MTBCKL=3"], "--fault: MTBCKL: selects a backlash_fault variant"),
        (["--out", "x.mat"], "--out"),
    ],
)
def test_cli_bad_input_exits_2_with_the_reason(argv, message, capsys):
    assert main(["frequency-response", *argv]) == 2
    assert message in capsys.readouterr().err


def test_cli_json_plots_and_raw_data(tmp_path, capsys):
    out = tmp_path / "raw.csv"
    argv = [
        "frequency-response", "--frequencies", "2,5", "--amplitudes", "0.5mm", "--moments", "100",
        "--conditions", "closed", "--saturation", "none", "--settle", "0.1", "--measure", "0",
        "--json", "--plots", str(tmp_path / "plots"), "--out", str(out),
    ]  # fmt: skip
    assert main(argv) == 0
    rep = json.loads(capsys.readouterr().out)
    assert {"command", "stiffness", "linear", "level", "ironbird_version"} <= set(rep)
    rows = rep["command"]["rt"][0]["points"]
    assert [r["frequency_hz"] for r in rows] == [2.0, 5.0]
    assert rep["command"]["rt"][0]["rod_position"]["phase_lag_deg"]["2"] > 0
    assert rep["linear"]["margins"]["phase_margin_deg"] > 0
    for name in ("bode.png", "stiffness.png", "nyquist.png"):
        assert (tmp_path / "plots" / name).stat().st_size > 10_000
    import pandas as pd

    df = pd.read_csv(out)
    assert "rod_position_m [m]" in df.columns and "frequency_hz [Hz]" in df.columns
    assert sorted(df["test_code [1]"].unique()) == [0, 1]
    meta = json.loads((tmp_path / "raw.csv.json").read_text())
    assert "frequency_response" in meta["metadata"]


def test_cli_fault_is_held_during_the_dwells(capsys):
    """MTEL (screw efficiency loss) through --fault as export-fmu takes it: the unpowered actuator
    back-drives through more friction, so it is stiffer (measured at 5 Hz, 100 N*m: 1.56e4 healthy,
    2.59e4 N*m/rad at severity 0.5)."""
    base = [
        "frequency-response", "--test", "stiffness", "--conditions", "unpowered", "--frequencies", "5",
        "--moments", "100", "--saturation", "none", "--settle", "0.2", "--measure", "0", "--json",
    ]  # fmt: skip
    k = {}
    for name, extra in (("healthy", []), ("mtel", ["--fault", "MTEL=0.5"])):
        assert main(base + extra) == 0
        rep = json.loads(capsys.readouterr().out)
        k[name] = rep["stiffness"]["conditions"]["unpowered"]["rt"][0]["points"][0]["magnitude_nm_per_rad"]
        assert rep["faults"] == ({"efficiency_loss": 0.5} if extra else {})
    assert k["mtel"] > 1.4 * k["healthy"]


def test_unpowered_dwells_that_would_run_into_a_stop_are_skipped_with_the_reason(params):
    """A preload above what the back-driving friction holds at the hinge (0.12 N*m / lead_k * l_a
    = 8.65 N*m) back-drives the unpowered actuator into its stop; a large moment at a low
    frequency swings the free surface past a quarter of its travel."""
    plan = fr.Plan(("stiffness",), (), (0.2, 5.0), (), (100.0,), ("unpowered",), (), ())
    rep = fr.frequency_response(fr.Setup(params, preload_nm=20.0, dwell=SHORT), plan)
    assert not rep["_points"]
    assert {x["reason"] for x in rep["stiffness"]["skipped"]} == {
        "the preload exceeds the 8.65 N*m the back-driving friction holds"
    }
    rep = fr.frequency_response(fr.Setup(params, dwell=SHORT), plan)
    assert [x["frequency_hz"] for x in rep["stiffness"]["skipped"]] == [0.2]
    assert [p.frequency_hz for p in rep["_points"]] == [5.0]
