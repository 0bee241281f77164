"""Fixtures of the FMU tests: FMUs exported once per session, FMPy drivers, in-process references.

The kernel object is compiled once per process (``ironbird.fmu.build.kernel_object`` is cached);
each further export only bakes data and links (about a second).
"""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from ironbird.core import layout as L
from ironbird.sim.levels import get_level
from ironbird.sim.model import Model

fmpy = pytest.importorskip("fmpy")

if not (shutil.which("cc") or shutil.which("gcc")):
    pytest.skip("no C compiler: the FMU export links with cc/gcc", allow_module_level=True)

N_SUB = 24


def value_references(md, causality, names):
    """Value references of the exported FMU's variables of ``causality`` in the order of the
    layout's ``names``, read from its modelDescription.xml (by name)."""
    found = {v.name: v.valueReference for v in md.modelVariables if v.causality == causality}
    assert len(found) == len(names), f"{len(found)} {causality}s in modelDescription.xml"
    vrs = []
    for n in names:
        vr = found.get(n)
        assert vr is not None, f"{causality} {n!r} missing from modelDescription.xml"
        vrs.append(vr)
    assert len(set(vrs)) == len(vrs)
    return vrs


@pytest.fixture(scope="session")
def fmu_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("fmu")


@pytest.fixture(scope="session")
def export(fmu_dir):
    """export(level="full", faults=(), rod_position_m=0.0, fmi=2, windows=False, scheduled=False)
    -> Path, each FMU built once (``windows``: with the Windows DLL, which needs MinGW-w64;
    ``scheduled``: FMI 3.0 with Scheduled Execution)."""
    from ironbird.fmu import export_fmu

    built = {}

    def get(level="full", faults=(), rod_position_m=0.0, fmi=2, windows=False, scheduled=False):
        key = (level, tuple(faults), float(rod_position_m), fmi, windows, scheduled)
        if key not in built:
            name = f"ema_{len(built)}_{level}_fmi{fmi}.fmu"
            built[key] = export_fmu(
                None,
                level,
                list(faults),
                0.002,
                fmu_dir / name,
                rod_position_m=rod_position_m,
                fmi_version=fmi,
                windows=windows,
                scheduled=scheduled,
            )
        return built[key]

    return get


@pytest.fixture(scope="session")
def extracted():
    """extracted(fmu_path) -> (model_description, unzip directory), each FMU extracted once."""
    from fmpy import extract, read_model_description

    done = {}

    def get(path):
        if path not in done:
            done[path] = (read_model_description(str(path)), extract(str(path)))
        return done[path]

    return get


class Slave:
    """One FMU instance driven frame by frame through FMPy's low-level FMU2Slave API."""

    def __init__(self, md, unzipdir, name="instance", parameters=None):
        from fmpy.fmi2 import FMU2Slave

        self.fmu = FMU2Slave(
            guid=md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate()
        self.vr_in = value_references(md, "input", L.INPUT_NAMES)
        self.vr_out = value_references(md, "output", L.OUTPUT_NAMES)
        self.start(parameters)

    def start(self, parameters=None):
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        for vr, value in (parameters or {}).items():
            self.fmu.setReal([vr], [value])
        self.fmu.exitInitializationMode()
        self.frame = 0

    def step(self, u_row, h=N_SUB / 12000.0):
        self.fmu.setReal(self.vr_in, list(map(float, u_row)))
        self.fmu.doStep(currentCommunicationPoint=self.frame * h, communicationStepSize=h)
        self.frame += 1
        return np.array(self.fmu.getReal(self.vr_out))

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.fixture
def slave(extracted):
    opened = []

    def make(path, name="instance", parameters=None):
        md, unzipdir = extracted(path)
        s = Slave(md, unzipdir, name, parameters)
        opened.append(s)
        return s

    yield make
    for s in opened:
        s.close()


def held_inputs(scenario_name, level="full"):
    """(frames, N_INPUTS): the scenario's inputs at the first step of each 24-step frame, with a
    fault level's inputs held as ``simulate`` does; and the scenario's initial rod position."""
    from ironbird.scenarios import load_scenario

    sc = load_scenario(scenario_name)
    u = sc.inputs(12000.0)
    for name, value in get_level(level).fault_inputs:
        u[:, L.INPUT_NAMES.index(name)] = value
    frames = u.shape[0] // N_SUB
    return u[: frames * N_SUB : N_SUB].copy(), float(sc.initial.get("rod_position_m", 0.0))


def reference_frames(u_frames, level="full", rod_position_m=0.0, params=None, start=None):
    """In-process outputs after each frame: Model.step_n(24) with the frame's inputs held."""
    m = Model(params, level, rod_position_m=rod_position_m)
    for name, value in (start or {}).items():
        m.u[L.INPUT_NAMES.index(name)] = value
    m.x[L.S_U0 : L.S_U0 + L.N_INPUTS] = m.u
    out = np.empty((u_frames.shape[0], L.N_OUTPUTS))
    for k, row in enumerate(u_frames):
        m.u[:] = row
        m.step_n(N_SUB)
        out[k] = m.y
    return out


@pytest.fixture(scope="session")
def held():
    return held_inputs


@pytest.fixture(scope="session")
def reference():
    return reference_frames
