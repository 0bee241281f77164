"""The campaign recorders' anti-alias filter starts in steady state at the first sample, and the
fault-state truths are sampled, so a constant records as constant from the first record and a
label right after a step onset reads the true state (issue 20, "fixes the data needs first")."""

import numpy as np
import pytest
from scipy.signal import butter, sosfilt, sosfilt_zi

from ironbird.core import layout as L
from ironbird.core.drivers.record import sos_filter, sos_steady
from ironbird.params import load_params
from ironbird.sim.batch import TRUTHS, Instance, simulate_batch
from ironbird.sim.recording import anti_alias_sos, steady_state

PS = load_params()


@pytest.mark.parametrize("order", [1, 2, 4, 7])
def test_steady_start_is_scipys_sosfilt_zi_and_filters_like_sosfilt(order):
    """Third-party cross-check: the state equals scipy's sosfilt_zi x value and the kernel's
    output equals scipy.signal.sosfilt started from it, sample by sample."""
    full = butter(order, 400.0, fs=12000.0, output="sos")
    sos = anti_alias_sos(order, 1000.0, 12000.0)
    v0 = 293.15
    assert np.allclose(steady_state(sos, v0), sosfilt_zi(full) * v0, rtol=1e-12, atol=1e-12)
    rng = np.random.default_rng(3)
    x = v0 + np.cumsum(rng.normal(size=600))
    z = np.zeros((1, sos.shape[0], 2))
    sos_steady(x[0], sos, z, 0)
    ours = np.array([sos_filter(v, sos, z, 0) for v in x])
    ref, _ = sosfilt(full, x, zi=sosfilt_zi(full) * x[0])
    assert np.allclose(ours, ref, rtol=1e-12, atol=1e-9)


def _at_rest(n_frames):
    u = np.zeros((n_frames, L.N_INPUTS))
    u[:, L.INPUT_NAMES.index("brake_release")] = 0.0  # brake engaged: the actuator stays put
    return u


@pytest.mark.parametrize("kernel", ["single", "batch"])
def test_a_constant_signal_records_constant_from_the_first_record(kernel):
    """At rest with the brake on, the temperatures and the healthy backlash stay at their initial
    values: the first record is that value (a zero-state filter read ~0 there and ramped
    up over ~2 ms: 4th-order Butterworth at 400 Hz)."""
    sig = ["winding_temperature_k", "housing_temperature_k", "backlash_m"]
    (res,) = simulate_batch([Instance(PS, "full", _at_rest(10))], sig, 1000.0, 4, kernel=kernel)
    assert res.status_counts["nonfinite_resets"] == 0
    t_amb = PS["thermal.ambient_temperature_k"]
    for s in ("winding_temperature_k", "housing_temperature_k"):
        y = res.signals[s]
        assert y[0] == pytest.approx(t_amb, rel=1e-12)
        assert np.ptp(y) < 1e-9 * t_amb, (s, y[:5])
    b = res.signals["backlash_m"]
    assert np.all(b == PS["kinematics.rod_end_backlash_m"])


def test_fault_truths_are_sampled_so_a_label_reads_the_true_state_right_after_onset():
    """EMTTS switched on at frame 10 (20 ms) with an initial shorted fraction 0.1: the record of
    the first step after the onset reads 0.1 (+ its growth over one record), not the filter's
    rise (a 400 Hz 4th-order filter reads ~0.0 one step after a step input)."""
    assert set(TRUTHS) == {"tts_fraction", "backlash_m"}
    ps = load_params(overrides=["faults.tts_initial_fraction=0.1"])
    u = _at_rest(30)
    u[10:, L.INPUT_NAMES.index("tts_onset")] = 1.0
    (res,) = simulate_batch([Instance(ps, "full", u)], ["tts_fraction", "i_a_a"], 1000.0, 4)
    w = res.signals["tts_fraction"]
    t = res.t_s
    after = np.nonzero(t >= 0.020)[0]
    assert np.all(w[t < 0.020] == 0.0)
    assert w[after[0]] == pytest.approx(0.1, rel=1e-3)
    assert np.all(np.diff(w[after]) >= 0.0)  # the Arrhenius growth only grows
