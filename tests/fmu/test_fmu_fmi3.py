"""The FMI 3.0 export (``export-fmu --fmi 3``): typed variables with the FMI 2.0 export's names and
value references, validated by FMPy, driven through FMPy's FMI 3 path, bit for bit equal to the
in-process model and to the FMI 2.0 FMU; the C host (fmi3_host.c) with valgrind."""

import json
import re
import shutil
import subprocess
import zipfile
from xml.etree import ElementTree

import numpy as np
import pytest

from ironbird.core import catalog as C
from ironbird.core import layout as L
from ironbird.fmu import build
from ironbird.fmu.exporter import FMI3_TYPES, fmi3_type, fmi3_types

N_SUB = 24
H = N_SUB / 12000.0
#: the FMI 3 type of every signal that is not Float64, written out by hand from the catalogue's
#: meanings (two-valued switches are Boolean; modes, selectors, the friction mode, the status word
#: Int32)
TYPED = {
    "mode": "Int32",
    "brake_release": "Boolean",
    "rotor_condition": "Int32",
    "tts_onset": "Boolean",
    "switch_open": "Int32",
    "backlash_fault": "Int32",
    "friction_mode": "Int32",
    "status": "Int32",
}


class Slave3:
    """One FMI 3.0 instance driven frame by frame through FMPy's FMU3Slave, each variable set and
    read with the getter/setter of its type."""

    def __init__(self, md, unzipdir, name="instance", parameters=None):
        from fmpy.fmi3 import FMU3Slave

        self.fmu = FMU3Slave(
            guid=md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.fmu.instantiate()
        by_name = {v.name: v for v in md.modelVariables}
        self.inputs = [(i, by_name[n].valueReference, by_name[n].type) for i, n in enumerate(L.INPUT_NAMES)]
        outs = [(i, by_name[n].valueReference, by_name[n].type) for i, n in enumerate(L.OUTPUT_NAMES)]
        self.out_f = [(i, vr) for i, vr, t in outs if t == "Float64"]
        self.out_i = [(i, vr) for i, vr, t in outs if t == "Int32"]
        assert len(self.out_f) + len(self.out_i) == L.N_OUTPUTS
        self.start(parameters)

    def start(self, parameters=None):
        self.fmu.enterInitializationMode(startTime=0.0)
        for vr, value in (parameters or {}).items():
            self.fmu.setFloat64([vr], [value])
        self.fmu.exitInitializationMode()
        self.frame = 0

    def set_inputs(self, u_row):
        f = [(vr, float(u_row[i])) for i, vr, t in self.inputs if t == "Float64"]
        n = [(vr, int(u_row[i])) for i, vr, t in self.inputs if t == "Int32"]
        b = [(vr, bool(u_row[i])) for i, vr, t in self.inputs if t == "Boolean"]
        for setter, pairs in ((self.fmu.setFloat64, f), (self.fmu.setInt32, n), (self.fmu.setBoolean, b)):
            setter([vr for vr, _ in pairs], [v for _, v in pairs])

    def outputs(self):
        y = np.empty(L.N_OUTPUTS)
        y[[i for i, _ in self.out_f]] = self.fmu.getFloat64([vr for _, vr in self.out_f])
        ints = self.fmu.getInt32([vr for _, vr in self.out_i])
        assert all(isinstance(v, int) for v in ints)
        y[[i for i, _ in self.out_i]] = ints
        return y

    def step(self, u_row, h=H):
        self.set_inputs(u_row)
        event, terminate, early, last = self.fmu.doStep(self.frame * h, h)
        assert not (event or terminate or early) and last == self.frame * h + h
        self.frame += 1
        return self.outputs()

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()


@pytest.fixture
def slave3(extracted):
    opened = []

    def make(path, name="instance", parameters=None):
        md, unzipdir = extracted(path)
        s = Slave3(md, unzipdir, name, parameters)
        opened.append(s)
        return s

    yield make
    for s in opened:
        s.close()


def _run(make, path, u_frames, **kw):
    s = make(path, **kw)
    return np.array([s.step(row) for row in u_frames])


def _md(path):
    with zipfile.ZipFile(path) as zf:
        return ElementTree.fromstring(zf.read("modelDescription.xml")), zf.namelist()


# ---- the model description ----------------------------------------------------------------------------
@pytest.mark.parametrize("level, faults", [("full", ()), ("V22", ()), ("full", ("EMSE=0.3", "MBDO=2"))])
def test_fmpy_validation_finds_no_problem(level, faults, export):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(export(level, faults=faults, fmi=3))) == []


def test_types_follow_the_catalogue_and_names_and_value_references_are_the_fmi2_ones(export):
    assert {s.name: fmi3_type(s, True) for s in C.INPUTS if fmi3_type(s, True) != "Float64"} | {
        s.name: fmi3_type(s, False) for s in C.OUTPUTS if fmi3_type(s, False) != "Float64"
    } == TYPED
    ins, outs = fmi3_types()
    assert [FMI3_TYPES[k] for k in ins + outs] == [
        TYPED.get(n, "Float64") for n in L.INPUT_NAMES + L.OUTPUT_NAMES
    ]
    root3, files = _md(export("full", fmi=3))
    root2, _ = _md(export("full"))
    assert root3.get("fmiVersion") == "3.0" and root2.get("fmiVersion") == "2.0"
    assert set(files) == {
        "modelDescription.xml",
        "binaries/x86_64-linux/ironbird_ema.so",
        "resources/parameters.toml",
        "resources/ironbird.json",
    }
    v3 = list(root3.find("ModelVariables"))
    v2 = root2.find("ModelVariables").findall("ScalarVariable")
    # FMI 3 adds its independent variable, time, with a value reference of its own
    assert (v3[0].tag, v3[0].get("name"), v3[0].get("causality"), v3[0].get("valueReference")) == (
        "Float64",
        "time",
        "independent",
        "3000",
    )
    v3 = v3[1:]
    key = ("name", "valueReference", "causality")
    assert [tuple(v.get(k) for k in key) for v in v3] == [tuple(v.get(k) for k in key) for v in v2]
    for a, b in zip(v3, v2):
        real = b.find("Real")
        assert a.tag == TYPED.get(a.get("name"), "Float64"), a.get("name")
        if a.tag == "Float64":
            assert a.get("variability") == b.get("variability")
            for attr in ("unit", "min", "max", "start"):
                assert a.get(attr) == real.get(attr), (a.get("name"), attr)
        else:
            # whole values: discrete, no unit; the range and start as integers / booleans
            assert a.get("variability") == "discrete" and a.get("unit") is None
            if a.get("causality") == "input":
                if a.tag == "Boolean":
                    assert (real.get("min"), real.get("max")) == ("0.0", "1.0")
                    assert a.get("start") == {"0.0": "false", "1.0": "true"}[real.get("start")]
                else:
                    assert float(a.get("min")) == float(real.get("min"))
                    assert float(a.get("max")) == float(real.get("max"))
                    assert float(a.get("start")) == float(real.get("start"))
    assert root3.find("ModelVariables/Boolean[@name='brake_release']").get("start") == "true"
    structure = root3.find("ModelStructure")
    out_vrs = [str(1000 + i) for i in range(L.N_OUTPUTS)]
    assert [e.get("valueReference") for e in structure.findall("Output")] == out_vrs
    assert [e.get("valueReference") for e in structure.findall("InitialUnknown")] == out_vrs
    assert all(e.get("dependencies") == "" for e in structure)
    cs = root3.find("CoSimulation")
    assert cs.get("hasEventMode") == "false" and float(cs.get("fixedInternalStepSize")) == 1 / 12000


def test_metadata_and_token(export):
    from ironbird.fmu import fmu_metadata

    path3, path2 = export("full", fmi=3), export("full")
    meta = fmu_metadata(path3)
    assert meta["fmi_version"] == "3.0" and fmu_metadata(path2)["fmi_version"] == "2.0"
    assert meta["fmi3_types"] == TYPED
    assert meta["value_references"] == {"inputs": 0, "outputs": 1000, "parameters": 2000, "time": 3000}
    root3, _ = _md(path3)
    # the token covers the FMI version: the two exports of one model are told apart
    assert root3.get("instantiationToken") == meta["guid"] != fmu_metadata(path2)["guid"]


# ---- results through FMPy's FMI 3 path ------------------------------------------------------------
@pytest.mark.parametrize("scenario", ["position_loop", "flight_profile", "tet_sequence"])
def test_fmi3_equals_model_step_n_and_the_fmi2_fmu_bit_for_bit(
    scenario, export, slave, slave3, held, reference
):
    u_frames, x0 = held(scenario)
    y3 = _run(slave3, export("full", rod_position_m=x0, fmi=3), u_frames)
    np.testing.assert_array_equal(y3, reference(u_frames, "full", x0))
    s2 = slave(export("full", rod_position_m=x0))
    y2 = np.array([s2.step(row) for row in u_frames])
    assert y3.tobytes() == y2.tobytes()
    assert np.ptp(y3[:, L.Y_XR]) > 0


def test_fault_level_and_fault_start_values(export, slave3, held, reference):
    u_frames, x0 = held("tet_sequence", "V22")
    np.testing.assert_array_equal(
        _run(slave3, export("V22", rod_position_m=x0, fmi=3), u_frames), reference(u_frames, "V22", x0)
    )
    # the fault start values reach the typed inputs: switch_open is Int32 1, tts_onset Boolean
    path = export("full", faults=("MBDO=1", "EMSE=0.3"), fmi=3)
    s = slave3(path, name="fresh")
    assert s.fmu.getInt32([L.IN_SWITCH_OPEN]) == [1]
    assert s.fmu.getFloat64([L.IN_ECCENTRICITY]) == [0.3]
    assert s.fmu.getBoolean([L.IN_BRAKE_RELEASE, L.IN_TTS_ONSET]) == [True, False]
    u, _ = held("position_loop")
    u[:, L.IN_SWITCH_OPEN], u[:, L.IN_ECCENTRICITY] = 1.0, 0.3
    start = {"eccentricity": 0.3, "switch_open": 1.0}
    np.testing.assert_array_equal(_run(slave3, path, u), reference(u, "full", 0.0, start=start))


def test_supply_voltage_parameter(export, slave3, held, reference):
    from ironbird.params import load_params

    u_frames, _ = held("position_loop")
    y = _run(slave3, export("full", fmi=3), u_frames, parameters={2000: 200.0})
    ps = load_params(None, ["supply.voltage_v=200"])
    np.testing.assert_array_equal(y, reference(u_frames, "full", 0.0, params=ps))


def test_fmpy_simulate_fmu_fmi3(export, held, reference):
    from fmpy import simulate_fmu

    u_frames, _ = held("position_loop")
    frames = u_frames.shape[0]
    t = np.repeat(np.arange(frames + 1) * H, 2)[1:-1]
    rows = np.repeat(u_frames, 2, axis=0)
    # the Float64 inputs as a staircase signal; the typed ones keep their start values (constant
    # in this scenario: position mode, brake released, no fault)
    names = [n for n in L.INPUT_NAMES if n not in TYPED]
    for n in set(L.INPUT_NAMES) - set(names):
        assert np.ptp(u_frames[:, L.INPUT_NAMES.index(n)]) == 0, n
    signal = np.zeros(t.size, dtype=[("time", float)] + [(n, float) for n in names])
    signal["time"] = t
    for n in names:
        signal[n] = rows[:, L.INPUT_NAMES.index(n)]
    outputs = ["rod_position_m", "i_q_a", "rod_force_n", "status", "friction_mode", "energy_dc_j"]
    res = simulate_fmu(
        str(export("full", fmi=3)),
        stop_time=frames * H,
        step_size=H,
        output_interval=H,
        input=signal,
        output=outputs,
        validate=True,
    )
    ref = reference(u_frames, "full")
    assert res.size == frames + 1
    for name in outputs:
        np.testing.assert_allclose(
            res[name][1:], ref[:, L.OUTPUT_NAMES.index(name)], rtol=1e-12, atol=0.0, err_msg=name
        )
    assert res["status"].dtype.kind == "i" and np.any(res["status"] != 0)


def test_typed_access_is_checked_and_the_instance_stays_usable(export, slave3, extracted):
    from fmpy.fmi1 import FMICallException

    s = slave3(export("full", fmi=3), "e")
    status = 1000 + L.Y_STATUS
    for bad in (
        lambda: s.fmu.getFloat64([status]),  # an Int32 output
        lambda: s.fmu.getInt32([1000 + L.Y_XR]),  # a Float64 output
        lambda: s.fmu.setFloat64([L.IN_MODE], [1.0]),  # an Int32 input
        lambda: s.fmu.setInt32([L.IN_BRAKE_RELEASE], [1]),  # a Boolean input
        lambda: s.fmu.setBoolean([L.IN_MODE], [True]),
        lambda: s.fmu.setFloat64([3000], [1.0]),  # time is read-only
        lambda: s.fmu.setFloat64([2000], [300.0]),  # the supply voltage is fixed after initialization
        lambda: s.fmu.getFloat64([999]),
        lambda: s.fmu.getUInt8([0]),
        lambda: s.fmu.doStep(0.0, 0.0021),  # not a whole number of model steps
        lambda: s.fmu.enterEventMode(),
        lambda: s.fmu.getFMUState(),
    ):
        with pytest.raises(FMICallException):
            bad()
    assert s.fmu.getUInt8([]) == []
    u = np.zeros(L.N_INPUTS)
    u[L.IN_BRAKE_RELEASE] = 1.0
    u[L.IN_POSITION_CMD] = 0.001
    y = s.step(u)
    assert np.all(np.isfinite(y)) and s.fmu.getFloat64([3000]) == [H]
    # the instantiation token must match, and only co-simulation is offered
    from fmpy.fmi3 import FMU3Model, FMU3Slave

    md, unzipdir = extracted(export("full", fmi=3))
    wrong = FMU3Slave(guid="{0}", unzipDirectory=unzipdir, modelIdentifier="ironbird_ema", instanceName="g")
    with pytest.raises(Exception, match=r"[Ff]ailed to instantiate"):
        wrong.instantiate()
    me = FMU3Model(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="ironbird_ema", instanceName="m")
    with pytest.raises(Exception, match=r"[Ff]ailed to instantiate"):
        me.instantiate()


# ---- Scheduled Execution ----------------------------------------------------------------------------
def test_scheduled_execution_500_hz_frame_clock_equals_co_simulation(export, extracted, held, reference):
    """``--scheduled``: the periodic input clock frame_clock (2 ms, 500 Hz) whose partition runs
    the frame's 24 kernel steps; driven through FMPy's FMU3ScheduledExecution, activation by
    activation, it equals Model.step_n(24) per frame (and so the co-simulation) bit for bit."""
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi3 import FMU3ScheduledExecution
    from fmpy.validation import validate_fmu

    path = export("full", fmi=3, scheduled=True)
    assert validate_fmu(str(path)) == []
    root, _ = _md(path)
    assert root.find("ScheduledExecution").get("modelIdentifier") == "ironbird_ema"
    assert root.find("CoSimulation") is not None
    clock = root.find("ModelVariables/Clock")
    assert (clock.get("name"), clock.get("valueReference"), clock.get("causality")) == (
        "frame_clock",
        "4000",
        "input",
    )
    assert clock.get("intervalVariability") == "constant" and float(clock.get("intervalDecimal")) == 0.002
    # the plain FMI 3 export offers no Scheduled Execution and no clock
    plain, _ = _md(export("full", fmi=3))
    assert plain.find("ScheduledExecution") is None and plain.find("ModelVariables/Clock") is None

    md, unzipdir = extracted(path)
    fmu = FMU3ScheduledExecution(
        guid=md.guid, unzipDirectory=unzipdir, modelIdentifier="ironbird_ema", instanceName="se"
    )
    fmu.instantiate()
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    u_frames, _ = held("position_loop")
    floats = [i for i, n in enumerate(L.INPUT_NAMES) if n not in TYPED]
    ints_out = [i for i, n in enumerate(L.OUTPUT_NAMES) if n in TYPED]
    floats_out = [i for i in range(L.N_OUTPUTS) if i not in ints_out]
    y = np.empty((u_frames.shape[0], L.N_OUTPUTS))
    for k, row in enumerate(u_frames):
        fmu.setFloat64(floats, [float(row[i]) for i in floats])
        fmu.activateModelPartition(4000, k * 0.002)
        y[k, floats_out] = fmu.getFloat64([1000 + i for i in floats_out])
        y[k, ints_out] = fmu.getInt32([1000 + i for i in ints_out])
    for i in set(range(L.N_INPUTS)) - set(floats):  # the typed inputs keep their start values
        assert np.ptp(u_frames[:, i]) == 0
    np.testing.assert_array_equal(y, reference(u_frames, "full"))
    assert fmu.getFloat64([3000]) == [u_frames.shape[0] * 0.002]
    # another clock, doStep on a scheduled instance, co-simulation calls: errors, instance usable
    with pytest.raises(FMICallException):
        fmu.activateModelPartition(4001, 0.0)
    with pytest.raises(FMICallException):
        fmu.fmi3DoStep(fmu.component, 0.0, 0.002, True, None, None, None, None)
    fmu.activateModelPartition(4000, u_frames.shape[0] * 0.002)
    fmu.terminate()
    fmu.freeInstance()
    # a co-simulation-only FMU refuses Scheduled Execution
    md3, unzip3 = extracted(export("full", fmi=3))
    refused = FMU3ScheduledExecution(
        guid=md3.guid, unzipDirectory=unzip3, modelIdentifier="ironbird_ema", instanceName="no"
    )
    with pytest.raises(Exception, match=r"[Ff]ailed to instantiate"):
        refused.instantiate()


# ---- the C host -----------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def native3(export, tmp_path_factory):
    """(fmi3 host, fmi3 .so, token, resource path, fmi2 host, fmi2 .so, guid, fmi2 URI)."""
    from fmpy import read_model_description

    root = tmp_path_factory.mktemp("native3")
    out = []
    for v in (3, 2):
        path = export("full", fmi=v)
        with zipfile.ZipFile(path) as zf:
            zf.extractall(root / f"fmu{v}")
        res = root / f"fmu{v}/resources"
        out += [
            build.compile_host(root / f"fmi{v}_host", v),
            root / f"fmu{v}/binaries/{build.TARGETS['linux'][v]}/ironbird_ema.so",
            read_model_description(str(path)).guid,
            str(res) if v == 3 else res.as_uri(),
        ]
    return out


def _run_proc(cmd, timeout=300):
    return subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=timeout)


def test_c_host_10000_steps_two_instances_and_trace_equal_to_fmi2(native3, tmp_path):
    host3, so3, token, res, host2, so2, guid, uri = native3
    proc = _run_proc([host3, so3, token, res, 10000, 0.002])
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["a_repeat_identical"] is True
    assert abs(out["a_rod_position_m"] - 0.0015) < 2e-5 and abs(out["b_rod_position_m"] + 0.002) < 2e-5
    # the same 10,000 doSteps through both FMI versions (every output after every doStep)
    for host, so, tok, r, name in ((host3, so3, token, res, "t3"), (host2, so2, guid, uri, "t2")):
        proc = _run_proc([host, so, tok, r, 10000, 0.002, "trace", tmp_path / name])
        assert proc.returncode == 0, proc.stderr
    t3, t2 = (np.fromfile(tmp_path / n).reshape(-1, L.N_OUTPUTS) for n in ("t3", "t2"))
    assert t3.shape == (10000, L.N_OUTPUTS) and t3.tobytes() == t2.tobytes()
    assert len(np.unique(t3[:, L.Y_STATUS])) > 1  # the Int32 status word changes along the run


def test_the_fmi3_library_exports_exactly_the_fmi3_functions(native3):
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("no nm")
    _, so, *_ = native3
    defined = set(_run_proc([nm, "-D", "--defined-only", so]).stdout.split())
    exported = {s for s in defined if re.match(r"^[A-Za-z_]\w*$", s) and s not in ("T",)}
    header = (build.fmi_headers(3) / "fmi3Functions.h").read_text()
    declared = set(re.findall(r"FMI3_Export\s+\w+TYPE\s+(fmi3\w+);", header))
    assert len(declared) > 60
    assert {s for s in exported if s.startswith("fmi3")} == declared
    assert not {s for s in exported if s.startswith(("fmi2", "ironbird", "NRT", "Py", "numba", "ib_"))}


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind not installed")
@pytest.mark.slow
def test_valgrind_memcheck_fmi3(native3):
    host, so, token, res, *_ = native3
    heap = []
    for steps in (10, 10000):
        proc = _run_proc(
            [
                "valgrind",
                "--tool=memcheck",
                "--error-exitcode=1",
                "--leak-check=full",
                "--errors-for-leak-kinds=definite,indirect",
                host,
                so,
                token,
                res,
                steps,
                1.0 / 12000.0,
            ]
        )
        assert proc.returncode == 0, proc.stderr[-3000:]
        assert "ERROR SUMMARY: 0 errors" in proc.stderr
        heap.append(re.search(r"total heap usage: (.*)", proc.stderr).group(1))
        assert json.loads(proc.stdout)["a_repeat_identical"] is True
    assert heap[0] == heap[1], heap


def test_scheduled_execution_needs_fmi3_and_the_fmi_version_is_checked(tmp_path):
    from ironbird.errors import InputError
    from ironbird.fmu import export_fmu

    with pytest.raises(InputError, match=r"--scheduled.*FMI 3\.0 interface.*--fmi 2"):
        export_fmu(None, "full", (), 0.002, tmp_path / "x.fmu", scheduled=True, windows=False)
    with pytest.raises(InputError, match=r"--fmi.*got 4.*2 or 3"):
        export_fmu(None, "full", (), 0.002, tmp_path / "x.fmu", fmi_version=4)
    assert not (tmp_path / "x.fmu").exists()
