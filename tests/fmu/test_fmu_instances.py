"""FMI behaviour in one process: independent instances, reset, rejected calls."""

import numpy as np
import pytest

from ironbird.core import layout as L


def test_two_instances_in_one_process_stay_independent(export, slave, held, reference):
    path = export("full")
    ua, _ = held("position_loop")
    ub, _ = held("tet_sequence")
    n = min(ua.shape[0], ub.shape[0])
    a = slave(path, "a")
    b = slave(path, "b")  # same shared library, same process
    ya, yb = [], []
    for k in range(n):  # interleaved, each with its own inputs
        yb.append(b.step(ub[k]))
        ya.append(a.step(ua[k]))
    np.testing.assert_array_equal(np.array(ya), reference(ua[:n], "full"))
    np.testing.assert_array_equal(np.array(yb), reference(ub[:n], "full"))
    assert not np.array_equal(np.array(ya), np.array(yb))


def test_reset_returns_to_the_state_after_instantiate(export, slave, held, reference):
    u, _ = held("speed_loop")
    path = export("full")
    s = slave(path, "r")
    first = np.array([s.step(row) for row in u[:50]])
    s.fmu.reset()
    s.start()
    again = np.array([s.step(row) for row in u[:50]])
    np.testing.assert_array_equal(first, again)
    # other whole multiples of the model step are accepted: 2 x 12 steps = one 24-step frame
    s.fmu.reset()
    s.start()
    s.step(u[0], h=12 / 12000.0)
    y = s.step(u[0], h=12 / 12000.0)
    np.testing.assert_array_equal(y, first[0])


def test_unsupported_and_invalid_calls_are_errors(export, slave):
    from fmpy.fmi1 import FMICallException

    s = slave(export("full"), "e")
    with pytest.raises(FMICallException):
        s.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.0021)
    for h in (1e300, float("nan"), -0.002, 0.0):
        with pytest.raises(FMICallException):
            s.fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=h)
    with pytest.raises(FMICallException):
        s.fmu.getBoolean([0])
    with pytest.raises(FMICallException):
        s.fmu.getReal([999])
    with pytest.raises(FMICallException):
        s.fmu.setReal([2000], [300.0])  # the supply voltage is fixed after initialization
    with pytest.raises(FMICallException):
        s.fmu.getFMUstate()
    assert s.fmu.getBoolean([]) == []
    # the instance still works after rejected calls
    u = np.zeros(L.N_INPUTS)
    u[L.IN_BRAKE_RELEASE] = 1.0
    assert np.all(np.isfinite(s.step(u)))


def test_parameter_range_is_checked_and_guid_must_match(export, extracted):
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import FMU2Slave

    md, unzipdir = extracted(export("full"))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="ironbird_ema", instanceName="p")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    with pytest.raises(FMICallException):
        fmu.setReal([2000], [5.0])  # below 12 V
    assert fmu.getReal([2000]) == [270.0]
    fmu.exitInitializationMode()
    fmu.terminate()
    fmu.freeInstance()
    wrong = FMU2Slave(
        guid="{00000000-0000-0000-0000-000000000000}",
        unzipDirectory=unzipdir,
        modelIdentifier="ironbird_ema",
        instanceName="g",
    )
    with pytest.raises(Exception, match="Failed to instantiate"):
        wrong.instantiate()
