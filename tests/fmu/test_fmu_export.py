"""The exported FMU's contents: FMPy validation, modelDescription (names, units, structure,
start values), metadata, and the exporter's errors."""

import json
import zipfile
from xml.etree import ElementTree

import pytest

from ironbird.core import layout as L
from ironbird.errors import InputError
from ironbird.fmu import build, exporter
from ironbird.fmu.exporter import parse_faults, si_exponents, steps_per_call, variable_names
from ironbird.sim.levels import get_level


@pytest.mark.parametrize(
    "level, faults",
    [
        ("full", ()),
        pytest.param("reference", (), marks=pytest.mark.slow),
        pytest.param("V22", (), marks=pytest.mark.slow),
        pytest.param("full", ("EMSE=0.3", "REBCKL=1"), marks=pytest.mark.slow),
    ],
)
def test_fmpy_validation_finds_no_problem(level, faults, export):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(export(level, faults=faults))) == []


def _md(path):
    with zipfile.ZipFile(path) as zf:
        return ElementTree.fromstring(zf.read("modelDescription.xml")), zf.namelist()


def test_model_description_names_units_structure(export):
    root, names = _md(export("full"))
    assert set(names) == {
        "modelDescription.xml",
        "binaries/linux64/ironbird_ema.so",
        "resources/parameters.toml",
        "resources/ironbird.json",
    }
    variables = root.find("ModelVariables").findall("ScalarVariable")
    by_causality = {}
    for v in variables:
        by_causality.setdefault(v.get("causality"), []).append(v)
    inputs, outputs = by_causality["input"], by_causality["output"]
    assert [v.get("name") for v in inputs] == list(L.INPUT_NAMES)
    assert [v.get("name") for v in outputs] == list(variable_names()[1])
    # the catalogue's names, unique across inputs and outputs
    assert variable_names() == (L.INPUT_NAMES, L.OUTPUT_NAMES)
    assert len({v.get("name") for v in variables}) == len(variables)
    assert [v.find("Real").get("unit") for v in inputs] == list(L.INPUT_UNITS)
    assert [v.find("Real").get("unit") for v in outputs] == list(L.OUTPUT_UNITS)
    defined = {u.get("name") for u in root.find("UnitDefinitions")}
    assert {v.find("Real").get("unit") for v in variables} <= defined
    # value references: inputs 0.., outputs 1000.., the supply voltage 2000
    assert [int(v.get("valueReference")) for v in inputs] == list(range(L.N_INPUTS))
    assert [int(v.get("valueReference")) for v in outputs] == list(range(1000, 1000 + L.N_OUTPUTS))
    (param,) = by_causality["parameter"]
    assert (param.get("name"), param.get("valueReference"), param.get("variability")) == (
        "supply_voltage_v",
        "2000",
        "fixed",
    )
    # start values of every input: the model's defaults (brake released)
    start = {v.get("name"): float(v.find("Real").get("start")) for v in inputs}
    assert start["brake_release"] == 1.0 and start["mode"] == 0.0
    assert {v.get("variability") for v in inputs} == {"continuous", "discrete"}
    # ModelStructure: every output, no direct feedthrough
    index = {i + 1: v for i, v in enumerate(variables)}
    ms = root.find("ModelStructure")
    for section in ("Outputs", "InitialUnknowns"):
        unknowns = ms.find(section).findall("Unknown")
        assert [index[int(u.get("index"))].get("causality") for u in unknowns] == ["output"] * L.N_OUTPUTS
        assert all(u.get("dependencies") == "" for u in unknowns)
    cs = root.find("CoSimulation")
    assert cs.get("modelIdentifier") == "ironbird_ema"
    assert root.find("DefaultExperiment").get("stepSize") == "0.002"


def test_units_are_si_base_exponents():
    assert si_exponents("N*m") == {"kg": 1, "m": 2, "s": -2}
    assert si_exponents("rad/s") == {"rad": 1, "s": -1}
    assert si_exponents("W/(A*V)") == {}
    assert si_exponents("W/A^2") == {"kg": 1, "m": 2, "s": -3, "A": -2}
    assert si_exponents("1") == {}
    with pytest.raises(InputError, match="furlong"):
        si_exponents("furlong/s")


def test_metadata_records_level_faults_parameters_and_native_build(export, tmp_path):
    from ironbird.params import load_params

    path = export("V16", faults=("MTBCKL=1",))
    with zipfile.ZipFile(path) as zf:
        meta = json.loads(zf.read("resources/ironbird.json"))
        toml = zf.read("resources/parameters.toml").decode()
    assert (meta["level"], meta["version"]) == ("V16", "V16")
    assert meta["faults"] == {"backlash_fault": 1.0}
    assert meta["start_values"]["eccentricity"] == 0.3  # the level's fault
    assert meta["steps_per_communication_step"] == 24 and meta["communication_step_s"] == 0.002
    assert meta["ironbird_version"]
    (tmp_path / "p.toml").write_text(toml)
    assert load_params(tmp_path / "p.toml") == load_params()
    native = meta["native"]
    assert native["target_cpu"] == "x86-64" and native["target_features"] == ""
    assert "NRT_decref" in native["removed_as_unreachable"]
    assert all(n.startswith("llvm.") or n in build.ALLOWED_EXTERNALS for n in native["external_functions"])
    assert not any(n.startswith(("NRT_", "Py", "numba_")) for n in native["external_functions"])


@pytest.mark.slow
def test_exports_are_reproducible(export, fmu_dir):
    from ironbird.fmu import export_fmu

    again = export_fmu(None, "full", (), 0.002, fmu_dir / "again.fmu", windows=False)
    assert again.read_bytes() == export("full").read_bytes()


def test_communication_step_must_be_a_whole_multiple():
    assert steps_per_call(0.002, 12000.0) == 24
    assert steps_per_call(1 / 12000, 12000.0) == 1
    assert steps_per_call(0.01, 12000.0) == 120
    for bad in (0.0021, 0.0, -0.002, float("nan"), 61.0):
        with pytest.raises(InputError) as err:
            steps_per_call(bad, 12000.0)
        text = str(err.value)
        assert repr(bad) in text and " s" in text and "1/12000" in text and "k/12000" in text
    with pytest.raises(InputError) as err:
        steps_per_call(0.0021, 12000.0)
    assert "0.00208333333 (25 steps), 0.00216666667 (26 steps)" in str(err.value)


def test_fault_names_and_codes():
    full = get_level("full")
    assert parse_faults(["eccentricity=0.3"], full) == {"eccentricity": 0.3}
    assert parse_faults(["EMSE=0.3", "emdmd=0.1"], full) == {"eccentricity": 0.3, "magnet_degradation": 0.1}
    assert parse_faults(["REBCKL=1"], full) == {"backlash_fault": 2.0}
    assert parse_faults(["MTBCKL=1"], full) == {"backlash_fault": 1.0}
    assert parse_faults(["MBDO=4", "EMTTS=1"], full) == {"switch_open": 4.0, "tts_onset": 1.0}
    assert parse_faults({"efficiency_loss": 0.2}, full) == {"efficiency_loss": 0.2}
    cases = [
        (["EMSX=0.3"], "did you mean 'EMSE'"),
        (["eccentricity=0.95"], "[0, 0.9]"),
        (["eccentricity"], "NAME=SEVERITY"),
        (["EMSE=lots"], "not a number"),
        (["MBDO=1.5"], "whole values"),
        (["REBCKL=2"], "0 or 1"),
        (["REBCKL=1", "MTBCKL=1"], "already set by REBCKL"),
    ]
    for items, message in cases:
        with pytest.raises(InputError, match=message.replace("[", r"\[").replace("]", r"\]")):
            parse_faults(items, full)
    with pytest.raises(InputError, match=r"no effect at level V9.*from level full"):
        parse_faults(["EMSE=0.3"], get_level("V9"))
    assert parse_faults(["EMDMD=0.2"], get_level("reference")) == {"magnet_degradation": 0.2}


def test_no_c_compiler_is_a_clear_error(monkeypatch, tmp_path):
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setattr(build.shutil, "which", lambda name: None)
    with pytest.raises(InputError, match=r"no C compiler found.*'cc', 'gcc'.*apt-get install gcc"):
        exporter.export_fmu(out_path=tmp_path / "x.fmu")
    assert not (tmp_path / "x.fmu").exists()


def test_initial_rod_position_outside_the_linkage_is_an_input_error(tmp_path):
    with pytest.raises(InputError, match=r"--rod-position.*got 0.5 m"):
        exporter.export_fmu(out_path=tmp_path / "x.fmu", rod_position_m=0.5)


def test_output_name_must_end_in_fmu(tmp_path):
    with pytest.raises(InputError, match=r"\.fmu"):
        exporter.export_fmu(out_path=tmp_path / "x.zip")


_ENTRY_IR = """
declare i32 @{callee}(i8*)
define i32 @entry(i8** %r, {{ i8*, i32, i8*, i8*, i32 }}** %e, double* %x, i64* %ks, double* %u,
                  double* %c, i64* %fl, double* %y, i64 %n) {{
  %v = call i32 @{callee}(i8* null)
  ret i32 %v
}}
"""


@pytest.mark.parametrize("callee", ["numba_gil_ensure", "PyErr_SetString", "NRT_MemInfo_alloc"])
def test_a_kernel_that_calls_python_or_the_runtime_is_refused(callee):
    with pytest.raises(InputError, match=f"cannot be exported.*{callee}"):
        build.object_from_ir(_ENTRY_IR.format(callee=callee), "entry")


def test_a_kernel_with_another_signature_is_refused():
    ir = "define i32 @entry(double* %x) {\n  ret i32 0\n}\n"
    with pytest.raises(InputError, match="expected native signature"):
        build.object_from_ir(ir, "entry")


def test_an_unreachable_runtime_helper_is_removed():
    ir = (
        _ENTRY_IR.format(callee="helper").replace("declare i32 @helper(i8*)\n", "")
        + """
declare void @NRT_MemInfo_call_dtor(i8*)
define linkonce_odr void @NRT_decref(i8* %p) {
  call void @NRT_MemInfo_call_dtor(i8* %p)
  ret void
}
define linkonce_odr i32 @helper(i8* %p) {
  ret i32 0
}
"""
    )
    obj, report = build.object_from_ir(ir, "entry")
    assert report["removed_as_unreachable"] == ["NRT_MemInfo_call_dtor", "NRT_decref"]
    assert report["external_functions"] == []
    assert b"NRT_" not in obj and b"ironbird_kernel_step_n" in obj
