"""The lane kernel (core.soa) records exactly what the single-instance kernel records.

Every case runs the same instances through ``simulate_batch(kernel="single")`` (one
``core.drivers.record.record_run`` call per instance, i.e. ``core.step.step``) and ``kernel="batch"``
(``core.soa``, several lanes per block, several blocks) and demands bit-identical records,
counters and final states.
"""

import numpy as np
import pytest

import ironbird.sim.batch as B
from ironbird.core import layout as L
from ironbird.params import load_params
from ironbird.scenarios import load_scenario
from ironbird.sim.batch import RECORDABLE, Instance, simulate_batch

FAULTS = (
    ("magnet_degradation", 0.3),
    ("eccentricity", 0.4),
    ("tts_onset", 1.0),
    ("switch_open", 1.0),
    ("switch_open", 4.0),
    ("backlash_fault", 1.0),
    ("efficiency_loss", 0.3),
    ("backlash_fault", 2.0),
)


def _frames(name, duration_s):
    sc = load_scenario(name)
    n = int(round(duration_s * 500))
    return sc.inputs_at(np.arange(n) / 500.0)


def _run(instances, kernel):
    """simulate_batch, and the final (states, counters, outputs) of every instance's model (both
    kernels leave the instance's model in its final state)."""
    made = []

    class Capture(B.Prepared):
        def __init__(self, inst):
            super().__init__(inst)
            made.append(self)

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(B, "Prepared", Capture)
        res = simulate_batch(instances, RECORDABLE, 1000.0, kernel=kernel)
    assert len(made) == len(instances)
    return res, [
        (
            p.model.x.copy(),
            p.model.ks.copy(),
            p.model.y.copy(),
            p.frames.shape[0] * int(round(p.step_rate_hz / B.FRAME_RATE_HZ)),
        )
        for p in made
    ]


def _compare(instances, lanes=None, monkeypatch=None):
    if lanes is not None:
        import ironbird.sim.lanes as S

        monkeypatch.setattr(S, "lanes_for", lambda n, threads: lanes)
    a, fa = _run(instances, "single")
    b, fb = _run(instances, "batch")
    bad = []
    for i, (ra, rb) in enumerate(zip(a, b)):
        if ra.status_counts != rb.status_counts:
            bad.append((i, "status"))
        for s in RECORDABLE:
            if ra.signals[s].tobytes() != rb.signals[s].tobytes():
                bad.append((i, s))
                break
        # the final states: every state, counter and output bit for bit, and the energy balance
        for what, xa, xb in zip(("states", "counters", "outputs"), fa[i][:3], fb[i][:3]):
            if xa.tobytes() != xb.tobytes():
                bad.append((i, f"final {what}"))
        if np.float64(ra.energy_balance).tobytes() != np.float64(rb.energy_balance).tobytes():
            bad.append((i, "energy balance"))
        # and they are the states after the run: every step of every frame was counted
        if not (fa[i][1][L.K_STEP] == fb[i][1][L.K_STEP] == fa[i][3] > 0):
            bad.append((i, "step counter"))
    return a, b, bad


def test_full_level_with_every_fault_and_dispersed_parameters(monkeypatch):
    base = load_params()
    frames = _frames("flight_profile", 0.4)
    insts = []
    for i in range(11):
        ps = base.with_overrides([f"motor.resistance_ohm={1.0 * (1 + 0.03 * i)}"])
        f = frames.copy()
        if i < len(FAULTS):
            name, sev = FAULTS[i]
            f[len(f) // 3 :, L.INPUT_NAMES.index(name)] = sev  # onset mid-run
        f[:, L.IN_HINGE_MOMENT] += 25.0 * i
        insts.append(Instance(ps, "full", f))
    a, _b, bad = _compare(insts, lanes=4, monkeypatch=monkeypatch)  # 3 blocks, last partial
    assert bad == []
    assert all(r.status_counts["nonfinite_resets"] == 0 for r in a)
    # the faults did something: the EMTTS run's shorted fraction and the MTBCKL gap grew
    assert a[2].signals["tts_fraction"][-1] > 0.0
    assert a[5].signals["backlash_m"][-1] > a[8 % 11].signals["backlash_m"][0]


@pytest.mark.parametrize("level", ["reference", "V8", "V9", "lean", "V22"])
def test_other_levels(level):
    insts = [Instance(load_params(), level, _frames(sc, 0.25)) for sc in ("position_loop", "position_loop")]
    insts[1].frame_inputs[:, L.IN_POSITION_CMD] *= -0.5
    _, _, bad = _compare(insts)
    assert bad == []


def test_noise_bad_inputs_and_imposed_rotor():
    ps = load_params(overrides=["sensors.noise_enabled=true"])
    f = _frames("speed_loop", 0.2)
    g = f.copy()
    g[10:20, L.IN_POSITION_CMD] = np.nan  # rejected: the last valid value is held
    g[30:40, L.IN_SPEED_CMD] = 1e9  # clamped
    g[50:, L.IN_ROTOR_CONDITION] = 2.0  # speed-imposing rig
    g[50:, L.IN_IMPOSED_SPEED] = 50.0
    h = f.copy()
    h[:, L.IN_ROTOR_CONDITION] = 1.0  # blocked rotor
    h[:, L.IN_BRAKE_RELEASE] = 0.0  # and the brake engaged
    a, _, bad = _compare([Instance(ps, "full", f), Instance(ps, "full", g), Instance(ps, "full", h)])
    assert bad == []
    assert a[1].status_counts["nonfinite_inputs"] > 0 and a[1].status_counts["clamped_inputs"] > 0


def test_fault_maps_left_out_change_nothing_while_the_faults_are_off():
    """batchsim builds a fault map only for runs whose input turns that fault on."""
    from ironbird.sim.model import Model

    inputs = load_scenario("flight_profile").inputs(12000.0)[:3000]
    a = Model(level="full").run(inputs)
    b = Model(level="full", fault_maps=()).run(inputs)
    assert a.tobytes() == b.tobytes()
    assert Model(level="full", fault_maps=()).coefficients[L.C_TTS_MAP :].any() == False  # noqa: E712


def test_elastic_endstop_impacts_at_the_full_level():
    """Both rod stops and the surface stop in contact (elastic at full): still bit for bit."""
    from ironbird.scenarios.scenario import parse_scenario

    sc = parse_scenario(
        {
            "scenario": {"name": "impacts", "duration_s": 0.4},
            "inputs": {
                "mode": {"kind": "constant", "value": "position"},
                "position_cmd_m": {
                    "kind": "table",
                    "interpolation": "previous",
                    "times_s": [0.0, 0.01, 0.2],
                    "values": [0.0, 0.0215, -0.0195],
                },
                "hinge_moment_nm": {"kind": "step", "time_s": 0.3, "final": -300.0},
            },
        },
        "test",
    )
    f = sc.inputs_at(np.arange(200) / 500.0)
    ps = load_params()
    soft = ps.with_overrides(["hifi.endstop_stiffness_n_per_m=1e8", "hifi.endstop_damping_n_s_per_m=1e4"])
    insts = [Instance(ps, "full", f), Instance(soft, "full", f.copy()), Instance(ps, "V22", f.copy())]
    a, _b, bad = _compare(insts)
    assert bad == []
    for r in a:
        assert r.status_counts["endstop_steps"] > 0
        st = r.signals["status"].astype(int)
        assert (st & L.ST_ROD_STOP).any() and (st & L.ST_SURF_STOP).any()


def test_thermal_feedback_on_and_hot_with_the_electrical_faults(monkeypatch):
    # R(T_w), psi(T_m), nu(T_s) on (ironbird.analysis.thermal_drift.FEEDBACK_ON) at a 80 degC
    # start; EMSE, EMTTS and MBDO read the temperature-scaled flux and resistance
    from ironbird.analysis.thermal_drift import FEEDBACK_ON

    ps = load_params(overrides=[*FEEDBACK_ON, "thermal.ambient_temperature_k=353.15"])
    frames = _frames("flight_profile", 0.4)
    insts = []
    faults = (("eccentricity", 0.4), ("tts_onset", 1.0), ("switch_open", 1.0), ("", 0))
    for i, (name, sev) in enumerate(faults):
        f = frames.copy()
        if name:
            f[len(f) // 3 :, L.INPUT_NAMES.index(name)] = sev
        f[:, L.IN_HINGE_MOMENT] += 40.0 * i
        insts.append(Instance(ps, "full", f))
    a, _b, bad = _compare(insts, lanes=3, monkeypatch=monkeypatch)
    assert bad == []
    assert all(r.status_counts["nonfinite_resets"] == 0 for r in a)


def test_one_noisy_or_hot_lane_in_a_quiet_block(monkeypatch):
    """``soa_step`` takes its fast path (no noise draws, thermal factors 1) only when no lane of
    the block has sensor noise or thermal feedback on; one such lane among quiet ones sends the
    whole block down the general path, and every lane still gives the single step's bits: the
    quiet lanes draw no noise, the noisy lane's PRBS advances, the hot lane's resistance moves."""
    from ironbird.analysis.thermal_drift import FEEDBACK_ON

    quiet = load_params()
    noisy = load_params(overrides=["sensors.noise_enabled=true"])
    hot = load_params(overrides=[*FEEDBACK_ON, "thermal.ambient_temperature_k=353.15"])
    frames = _frames("flight_profile", 0.2)
    # blocks of 3 lanes: (quiet, noisy, quiet), (quiet, hot, quiet), (quiet, quiet): fast path
    sets = (quiet, noisy, quiet, quiet, hot, quiet, quiet, quiet)
    insts = [Instance(ps, "full", frames.copy()) for ps in sets]
    _a, b, bad = _compare(insts, lanes=3, monkeypatch=monkeypatch)
    assert bad == []
    sig = {s: [r.signals[s].tobytes() for r in b] for s in ("rotor_speed_measured_rad_s", "i_q_a")}
    # the noise shows in the noisy lane only; the quiet lanes of its block equal the fast block's
    w = sig["rotor_speed_measured_rad_s"]
    assert w[0] == w[2] == w[3] == w[5] == w[6] == w[7] != w[1]
    # the hot lane's feedback acted (R and psi at temperature): its current differs
    assert sig["i_q_a"][4] != sig["i_q_a"][3] == sig["i_q_a"][6]


def test_field_weakening_and_the_current_limit_lane_by_lane(monkeypatch):
    """``_control`` tests field weakening and the hard current limit in its vector loops and
    computes their roots lane by lane only where they act: lanes that weaken the field and lanes
    over the limit, in one block with lanes that do neither, give the single step's bits.  At
    half the voltage share the speed_loop run weakens the field (i_d < 0) for about a third of
    its steps and hits the current limit in about a quarter (measured with core.soa's T_FW and
    T_LIM rows: 1522 and 1154 of 4800 steps)."""
    weak = load_params(overrides=["controller.field_weakening_voltage_share=0.5"])
    base = load_params()
    f = _frames("speed_loop", 0.3)
    g = _frames("flight_profile", 0.3)
    insts = [Instance(weak, "full", f), Instance(base, "full", g), Instance(base, "full", f.copy())]
    insts += [Instance(weak, "full", f.copy()), Instance(base, "full", g.copy())]
    a, _b, bad = _compare(insts, lanes=5, monkeypatch=monkeypatch)
    assert bad == []
    assert a[0].signals["i_d_a"].min() < -1.0  # the field weakened
    assert a[1].signals["i_d_a"].min() > -1.0  # not in the flight profile at full voltage
    assert any(int(s) & L.ST_ISAT for s in a[2].signals["status"])  # the current limited


def test_fast_rotor_past_the_hold_series(monkeypatch):
    """``_plant`` takes the stator-frame hold's series in its vector loop and the exact form
    (sine and divisions) lane by lane where |p w dt| >= 0.1: a rig imposing 600 rad/s (p w dt =
    0.15 at 12 kHz, p = 3) and one ramping through 0.1 share a block with a lane at rest."""
    ps = load_params()
    f = _frames("position_loop", 0.2)
    fast = f.copy()
    fast[20:, L.IN_ROTOR_CONDITION] = 2.0  # speed-imposing rig
    fast[20:, L.IN_IMPOSED_SPEED] = 600.0
    ramp = f.copy()
    ramp[:, L.IN_ROTOR_CONDITION] = 2.0
    ramp[:, L.IN_IMPOSED_SPEED] = np.linspace(0.0, -800.0, len(f))  # |p w dt| 0 .. 0.2
    a, _b, bad = _compare([Instance(ps, "full", f), Instance(ps, "full", fast), Instance(ps, "full", ramp)])
    assert bad == []
    assert abs(a[1].signals["rotor_speed_rad_s"][-1] - 600.0) < 1e-9
    # the hold's lag at that speed shows: the phase voltages differ from a lane at rest
    assert np.abs(a[1].signals["v_a_v"]).max() > np.abs(a[0].signals["v_a_v"]).max()
