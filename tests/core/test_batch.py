"""Batched stepping equals independent models bit for bit; timed loops change nothing; the
simplified servo kernel."""

import math

import numpy as np
import pytest

from ironbird.core import layout as L
from ironbird.core.drivers import run as K
from ironbird.core.drivers import timed as T
from ironbird.core.physics import servo as SV
from ironbird.rt.batch import ModelBatch, ServoBank, servo_params_row
from ironbird.sim.levels import LEVELS
from ironbird.sim.model import Model


def _models():
    models = []
    for i, name in enumerate(LEVELS):  # every level, whatever the lead adds
        m = Model(level=name, rod_position_m=0.001 * (i % 3))
        m.inputs["position_cmd_m"] = 0.002 * ((i % 4) - 1.5)
        m.inputs["hinge_moment_nm"] = 40.0 * (i % 5) - 60.0
        models.append(m)
    return models


def _compare_batch_with_models():
    """Names of the levels whose batch row differs from its independent model (empty: equal)."""
    models = _models()
    batch = ModelBatch.from_models(models)
    for frame in range(40):
        if frame == 20:  # change inputs mid-run, both sides
            for a, m in enumerate(models):
                m.inputs["position_cmd_m"] = -m.inputs["position_cmd_m"]
                batch.U[a] = m.u
        batch.step_n(24)
        for m in models:
            m.step_n(24)
    return [
        m.level.name
        for a, m in enumerate(models)
        if not (
            np.array_equal(batch.X[a], m.x)
            and np.array_equal(batch.KS[a], m.ks)
            and np.array_equal(batch.Y[a], m.y)
        )
    ]


def test_batch_equals_independent_models_bit_for_bit():
    # both sides run cached kernels that embed the step: their caches follow every core source
    # (ironbird.core.jit), so no stale generation of the step can make them differ
    assert _compare_batch_with_models() == []


def test_timed_run_gives_the_same_trajectory_and_positive_cycles():
    from ironbird.scenarios import load_scenario

    sc = load_scenario("position_loop")
    a = Model(level="full")
    b = Model(level="full")
    inp = sc.inputs(a.step_rate_hz)[:2400]
    K.run_silent(a.x, a.ks, inp, a.coefficients, a.flags, a.y)
    cyc = np.zeros(inp.shape[0], dtype=np.int64)
    T.timed_run(b.x, b.ks, inp, b.coefficients, b.flags, b.y, cyc)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.y, b.y)
    assert np.all(cyc > 0)


def test_timed_batch_matches_untimed_stepping():
    models = _models()[:4]
    b1 = ModelBatch.from_models(models)
    b2 = ModelBatch.from_models(models)
    cyc = np.zeros((4, 24), dtype=np.int64)
    for _ in range(10):
        total = T.timed_batch_step_n(b1.X, b1.KS, b1.U, b1.C, b1.FL, b1.Y, 24, cyc)
        b2.step_n(24)
    assert np.array_equal(b1.X, b2.X) and np.array_equal(b1.KS, b2.KS)
    assert np.all(cyc > 0) and total >= cyc.sum()


def test_timed_batch_frames_runs_every_actuator_every_frame():
    from ironbird.scenarios import load_scenario

    m = Model(level="full")
    trace = load_scenario("tet_sequence").inputs(m.step_rate_hz)
    b = ModelBatch.replicate(m, 5)
    cyc = np.zeros(7, dtype=np.int64)
    T.timed_batch_frames(b.X, b.KS, trace, np.arange(5, dtype=np.int64) * 1000, b.C, b.FL, b.Y, 24, cyc)
    assert np.all(b.KS[:, L.K_STEP] == 7 * 24) and np.all(cyc > 0)
    assert not np.array_equal(b.X[0], b.X[4])  # phase-shifted inputs


def _servo(order=2, rate=0.05):
    row = servo_params_row(order, 4.0, 0.7, rate, -0.03, 0.03, 0.7, 10.0, 1 / 12000, 1e4)
    return ServoBank([row], [0.0], ["s"])


@pytest.mark.parametrize("order", [1, 2])
def test_servo_tracks_rate_limited_and_draws_power(order):
    bank = _servo(order)
    bank.U[0, SV.SU_CMD] = 0.02
    bank.U[0, SV.SU_LOAD] = 2000.0  # opposes extension
    bank.step_n(120)  # 10 ms
    assert abs(bank.Y[0, SV.SY_VEL]) <= 0.05 + 1e-12
    assert bank.KS[0, SV.SK_RATE] > 0
    assert bank.Y[0, SV.SY_POWER] == pytest.approx(10.0 + 2000.0 * bank.Y[0, SV.SY_VEL] / 0.7)
    bank.step_n(12000)
    assert bank.Y[0, SV.SY_POS] == pytest.approx(0.02, abs=2e-4)
    assert bank.S[:, SV.SV_ENERGY].sum() > 10.0 * 1.0  # idle draw over > 1 s


def test_servo_holds_nonfinite_and_clamps_out_of_stroke_inputs():
    bank = _servo()
    bank.U[0, SV.SU_CMD] = 0.01
    bank.step_n(2400)
    bank.U[0, SV.SU_CMD] = math.nan
    bank.U[0, SV.SU_LOAD] = math.inf
    bank.step_n(10)
    assert bank.KS[0, SV.SK_NONFINITE] == 20
    assert bank.S[0, SV.SV_CMD] == 0.01
    bank.U[0, SV.SU_CMD] = 5.0
    bank.U[0, SV.SU_LOAD] = 0.0
    bank.step_n(24000)
    assert bank.KS[0, SV.SK_CLAMPED] >= 24000
    assert bank.Y[0, SV.SY_POS] <= 0.03
