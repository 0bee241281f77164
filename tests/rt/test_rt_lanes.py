"""The executive's lane kernel (``core.drivers.rig.lanes_frame``) gives the bits of the one-by-one
path (``rows_frame``): same rig, both kernels, every state, counter, output and coefficient equal
after every frame -- with several blocks, mixed levels, faults switched on and off through the
inputs, inputs written from outside (as the link does) and bad inputs."""

import numpy as np
import pytest

from ironbird.core import layout as L
from ironbird.core import soa as SOA
from ironbird.rt import Executive, parse_rig
from ironbird.rt.rig import RIGS_DIR, fleet_text, load_rig
from ironbird.rt.timebase import VirtualClock


def _doc(levels):
    return {
        "rig": {"name": "lanes"},
        "actuator": [
            {
                "name": f"ema_{i}",
                "level": lvl,
                "rod_position_m": 0.001 * (i % 5),
                "command_amplitude_m": 0.004,
            }
            for i, lvl in enumerate(levels)
        ],
        "servo": [{"name": "servo_0"}],
    }


def _pair(levels):
    rig = parse_rig(_doc(levels), "<test>")
    return rig.build("rows"), rig.build("lanes")


def _equal(a, b):
    for nm in ("X", "KS", "Y", "U", "C"):
        xa, xb = getattr(a.batch, nm), getattr(b.batch, nm)
        if xa.tobytes() != xb.tobytes():
            rows = np.nonzero(~np.all((xa == xb) | (np.isnan(xa) & np.isnan(xb)), axis=1))[0]
            return f"{nm} differs in rows {rows[:5]}"
    if a.servos.S.tobytes() != b.servos.S.tobytes():
        return "servos differ"
    return None


def test_blocks_are_runs_of_one_level_of_at_most_w_lanes():
    levels = ["full"] * (SOA.W + 2) + ["lean"] * 2 + ["full"] * 2
    _, lanes = _pair(levels)
    assert lanes.A0.tolist() == [0, SOA.W, SOA.W + 2, SOA.W + 4]
    assert lanes.NL.tolist() == [SOA.W, 2, 2, 2]
    assert lanes.cyc.shape[0] >= 4


def test_lanes_equal_rows_bit_for_bit_with_faults_and_outside_inputs():
    levels = ["full"] * (SOA.W + 3) + ["lean", "lean", "reference", "V9", "full", "full"]
    rows, lanes = _pair(levels)
    n = len(levels)
    faults = [
        (L.IN_MAGNET_DEGRADATION, 0.3),
        (L.IN_ECCENTRICITY, 0.4),
        (L.IN_TTS_ONSET, 1.0),
        (L.IN_SWITCH_OPEN, 1.0),
        (L.IN_BACKLASH_FAULT, 1.0),
        (L.IN_EFFICIENCY_LOSS, 0.3),
    ]
    for k in range(240):
        t = k * 0.002
        if k == 60:  # faults on a few actuators of several blocks (inputs, as a fault injector writes)
            for rt in (rows, lanes):
                for j, (col, v) in enumerate(faults):
                    rt.batch.U[(7 * j + 3) % n, col] = v
        if k == 120:  # the link takes over: commands from outside, one of them not finite
            for rt in (rows, lanes):
                rt.drive = False
                rt.batch.U[:, L.IN_POSITION_CMD] = 0.003 * np.sin(np.arange(n))
                rt.batch.U[5, L.IN_HINGE_MOMENT] = np.nan
                rt.batch.U[SOA.W + 1, L.IN_POSITION_CMD] = 10.0  # out of range: clamped
        if k == 180:
            for rt in (rows, lanes):
                rt.batch.U[:, L.IN_ECCENTRICITY] = 0.0
                rt.batch.U[:, L.IN_SWITCH_OPEN] = 0.0
        rows.frame(t)
        lanes.frame(t)
        bad = _equal(rows, lanes)
        assert bad is None, f"frame {k}: {bad}"
    # the faults and the bad inputs did act
    assert rows.batch.KS[:, L.K_NONFINITE].sum() > 0 and rows.batch.KS[:, L.K_CLAMPED].sum() > 0
    moved = np.abs(rows.batch.Y[:, L.Y_XR]) > 1e-4
    assert moved.sum() > n // 2
    assert rows.input_counts() == lanes.input_counts()


def test_a_reset_after_a_non_finite_state_is_the_same_on_both_paths():
    rows, lanes = _pair(["full"] * 3)
    for rt in (rows, lanes):
        rt.frame(0.0)
        rt.batch.X[1, L.S_OMEGA_M] = np.nan  # a state corrupted from outside
    lanes.load_lanes()
    for k in range(1, 6):
        rows.frame(k * 0.002)
        lanes.frame(k * 0.002)
        assert _equal(rows, lanes) is None
    assert rows.batch.KS[1, L.K_RESET] == 1 and rows.batch.KS[[0, 2], L.K_RESET].sum() == 0


def test_executive_runs_the_lanes_on_the_virtual_clock():
    rig = parse_rig(_doc(["full"] * 5), "<test>")
    rep = Executive(rig.build("lanes"), realtime=False, clock=VirtualClock(read_ns=1000)).run(0.2)
    assert rep.frames == rep.frames_total == 100 and rep.overruns == 0
    # one TET per block step (the block's time per lane): 100 frames x 24 steps x 1 block
    assert rep.tet_step_us["count"] == 100 * 24
    assert rep.tet_step_us["mean"] > 0.0


def test_shipped_fleet_rig_is_the_generator_output_and_loads():
    assert (RIGS_DIR / "fleet_1000.toml").read_text() == fleet_text(1000)
    rig = load_rig("fleet_1000")
    assert len(rig.actuators) == 1000 and len({a.name for a in rig.actuators}) == 1000
    assert {a.level for a in rig.actuators} == {"full"}


@pytest.mark.parametrize("bad", [0, -3, 2.5, True])
def test_fleet_rejects_a_bad_count(bad):
    with pytest.raises(Exception, match="n_actuators"):
        fleet_text(bad)
