"""The FMU reproduces the in-process model bit for bit: every built-in scenario, several levels,
fault start values, the supply-voltage parameter, and FMPy's simulate_fmu."""

import numpy as np
import pytest

from ironbird.core import layout as L
from ironbird.scenarios import builtin_names
from ironbird.sim.model import Model

N_SUB = 24
ENERGY = [L.Y_EDC, L.Y_ELOSS, L.Y_ESTORED, L.Y_ELOAD]
SIGNALS = [i for i in range(L.N_OUTPUTS) if i not in ENERGY]


def _run_fmu(slave, path, u_frames, **kw):
    s = slave(path, **kw)
    return np.array([s.step(row) for row in u_frames])


@pytest.mark.parametrize("scenario", builtin_names())
def test_every_builtin_scenario_matches_model_step_n_and_run(scenario, export, slave, held, reference):
    u_frames, x0 = held(scenario)
    y_fmu = _run_fmu(slave, export("full", rod_position_m=x0), u_frames)
    # Model.step_n(24) per frame: the same semantics, bit for bit
    y_ref = reference(u_frames, "full", x0)
    np.testing.assert_array_equal(y_fmu, y_ref)
    # Model.run on the inputs held per 24-step frame, at the frame instants: the signals of a
    # frame's last step; the energies after it are those run records at the next frame's start
    out = Model(None, "full", rod_position_m=x0).run(np.repeat(u_frames, N_SUB, axis=0))
    last = np.arange(u_frames.shape[0]) * N_SUB + N_SUB - 1
    np.testing.assert_array_equal(y_fmu[:, SIGNALS], out[last][:, SIGNALS])
    np.testing.assert_array_equal(y_fmu[:-1, ENERGY], out[last[:-1] + 1][:, ENERGY])
    assert np.ptp(y_fmu[:, L.Y_XR]) > 0 or np.ptp(y_fmu[:, L.Y_IQ]) > 0  # something happened


@pytest.mark.parametrize(
    "level, scenario", [("reference", "position_loop"), ("V9", "tet_sequence"), ("V22", "tet_sequence")]
)
def test_other_levels_match(level, scenario, export, slave, held, reference):
    u_frames, x0 = held(scenario, level)
    path = export(level, rod_position_m=x0)
    np.testing.assert_array_equal(_run_fmu(slave, path, u_frames), reference(u_frames, level, x0))


def test_fault_start_values_drive_the_fault(export, slave, held, reference):
    # --fault EMSE=0.3 --fault MBDO=1: start values of the inputs; a host that never writes
    # them keeps them (here the frames carry the start values, as a host that sets every input)
    path = export("full", faults=("EMSE=0.3", "MBDO=1"))
    u_frames, _ = held("position_loop")
    u_frames[:, L.IN_ECCENTRICITY] = 0.3
    u_frames[:, L.IN_SWITCH_OPEN] = 1.0
    start = {"eccentricity": 0.3, "switch_open": 1.0}
    y = _run_fmu(slave, path, u_frames)
    np.testing.assert_array_equal(y, reference(u_frames, "full", 0.0, start=start))
    healthy = reference(held("position_loop")[0], "full")
    assert not np.array_equal(y[:, L.Y_IA], healthy[:, L.Y_IA])
    # the start values as the FMU reports them before anything is set
    s = slave(path, name="fresh")
    got = s.fmu.getReal([L.IN_ECCENTRICITY, L.IN_SWITCH_OPEN, L.IN_BRAKE_RELEASE])
    assert got == [0.3, 1.0, 1.0]


def test_supply_voltage_parameter_equals_the_parameter_set_with_that_voltage(export, slave, held, reference):
    from ironbird.params import load_params

    u_frames, _ = held("position_loop")
    y = _run_fmu(slave, export("full"), u_frames, parameters={2000: 200.0})
    ps = load_params(None, ["supply.voltage_v=200"])
    np.testing.assert_array_equal(y, reference(u_frames, "full", 0.0, params=ps))
    assert not np.array_equal(y, reference(u_frames, "full"))


def test_fmpy_simulate_fmu_with_the_scenario_as_input_signal(export, held, reference):
    from fmpy import simulate_fmu

    u_frames, _ = held("position_loop")
    frames, h = u_frames.shape[0], N_SUB / 12000.0
    # a staircase: each frame's value on [t_k, t_k+1), so that FMPy's interpolation holds it
    t = np.repeat(np.arange(frames + 1) * h, 2)[1:-1]
    rows = np.repeat(u_frames, 2, axis=0)
    signal = np.zeros(t.size, dtype=[("time", float)] + [(n, float) for n in L.INPUT_NAMES])
    signal["time"] = t
    for i, n in enumerate(L.INPUT_NAMES):
        signal[n] = rows[:, i]
    outputs = ["rod_position_m", "i_q_a", "rod_force_n", "dc_power_w", "energy_dc_j"]
    res = simulate_fmu(
        str(export("full")),
        stop_time=frames * h,
        step_size=h,
        output_interval=h,
        input=signal,
        output=outputs,
        validate=True,
    )
    ref = reference(u_frames, "full")
    assert res.size == frames + 1  # t = 0 and after every frame
    np.testing.assert_allclose(res["time"][1:], np.arange(1, frames + 1) * h, rtol=1e-12)
    for name in outputs:
        np.testing.assert_allclose(
            res[name][1:], ref[:, L.OUTPUT_NAMES.index(name)], rtol=1e-12, atol=0.0, err_msg=name
        )
